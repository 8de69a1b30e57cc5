"""Every registered fixed-step integrator against closed-form solutions."""

import numpy as np
import pytest

from comparisons.convergence import fit_order
from lagrangian.integrators import INTEGRATORS, integrate, output_times, steps_per_interval


def _solve(scheme, dt: float, jacobian: float = -1.0) -> float:
    """y' = -y + cos t, y(0) = 1, to t = 2: y = (cos t + sin t)/2 + e^{-t}/2.

    ``jacobian`` is the W of the linearly implicit schemes (exact: -1).
    """
    final = {}
    integrate(lambda t, y: -y + np.cos(t), np.array([1.0]), np.array([0.0, 2.0]), dt, scheme,
              jacobian=np.array([[jacobian]]), on_output=lambda t, y: final.update(y=y[0]))
    return abs(final["y"] - ((np.cos(2.0) + np.sin(2.0)) / 2 + np.exp(-2.0) / 2))


@pytest.mark.parametrize("name", list(INTEGRATORS))
def test_fitted_order_matches_design_order(name):
    scheme = INTEGRATORS[name]
    dts = np.array([0.1, 0.05, 0.025, 0.0125])
    errors = np.array([_solve(scheme, dt) for dt in dts])
    # ±0.15: the asymptotic constant is not reached exactly on the coarsest step.
    assert abs(fit_order(dts, errors) - scheme.order) < 0.15
    # Ceiling: the finest error must be small in absolute terms too, not just decreasing.
    assert errors[-1] < 10.0 * 0.0125**scheme.order


@pytest.mark.parametrize("name", list(INTEGRATORS))
def test_linear_system_is_integrated_componentwise(name):
    """A state of any shape works: the (n, 2) arrays of the particle method."""
    y0 = np.arange(6.0).reshape(3, 2)
    final = {}
    integrate(lambda t, y: -2.0 * y, y0, np.array([0.0, 0.5]), 1e-3, INTEGRATORS[name],
              jacobian=-2.0 * np.eye(6), on_output=lambda t, y: final.update(y=y))
    # Tolerance: forward Euler's relative error is about t λ² dt / 2 = 1e-3 here; the others are far below.
    np.testing.assert_allclose(final["y"], y0 * np.exp(-1.0), rtol=2e-3)


@pytest.mark.parametrize("name", [n for n, s in INTEGRATORS.items() if s.needs_jacobian])
@pytest.mark.parametrize("jacobian", [0.0, -0.5, -3.0])
def test_linearly_implicit_schemes_keep_their_order_with_a_wrong_jacobian(name, jacobian):
    """The W-method property the particle method relies on: W is frozen at rest."""
    scheme = INTEGRATORS[name]
    # Steps 5x finer than above: a W that is 3x too stiff delays the asymptotic regime
    # until γ dt |W| << 1 (0.5 at dt = 0.1 for ros2, whose ratios there are 2.9, 3.3, 3.6).
    dts = np.array([0.02, 0.01, 0.005, 0.0025])
    errors = np.array([_solve(scheme, dt, jacobian) for dt in dts])
    # ±0.2: what is left of the pre-asymptotic drift on these steps.
    assert abs(fit_order(dts, errors) - scheme.order) < 0.2


@pytest.mark.parametrize("name", [n for n, s in INTEGRATORS.items() if s.needs_jacobian])
def test_linearly_implicit_schemes_are_stable_far_beyond_the_explicit_limit(name):
    """y' = -1e4 y with dt = 0.1: |1 + z| = 999 for Euler; an L-stable scheme damps it."""
    final = {}
    integrate(lambda t, y: -1e4 * y, np.array([1.0]), np.array([0.0, 1.0]), 0.1, INTEGRATORS[name],
              jacobian=np.array([[-1e4]]), on_output=lambda t, y: final.update(y=y[0]))
    # Bound: |R(-1000)| < 1e-2 for both schemes, so ten steps leave < 1e-20.
    assert abs(final["y"]) < 1e-20


def test_a_linearly_implicit_scheme_without_a_jacobian_is_refused():
    with pytest.raises(ValueError, match="needs a Jacobian"):
        integrate(lambda t, y: -y, np.array([1.0]), np.array([0.0, 1.0]), 0.1, INTEGRATORS["ros2"])


def test_steps_are_shortened_to_hit_every_output_time():
    seen = []
    n_steps = integrate(lambda t, y: np.ones_like(y), np.zeros(1), np.array([0.0, 0.3, 1.0]), 0.25,
                        INTEGRATORS["euler"], on_output=lambda t, y: seen.append((t, y[0])))
    # y' = 1 is integrated exactly by every scheme, so y equals t at each output.
    assert [t for t, _ in seen] == [0.0, 0.3, 1.0]
    np.testing.assert_allclose([y for _, y in seen], [0.0, 0.3, 1.0], rtol=1e-14)
    assert n_steps == steps_per_interval(0.3, 0.25) + steps_per_interval(0.7, 0.25) == 2 + 3


def test_exact_multiples_do_not_round_up_to_an_extra_step():
    assert steps_per_interval(0.01, 1e-4) == 100
    assert steps_per_interval(2.2, 0.1) == 22


def test_output_times_include_both_ends():
    np.testing.assert_allclose(output_times(5.0, 0.01), np.linspace(0, 5, 501), atol=1e-12)
    t = output_times(1.05, 0.1)
    assert t[0] == 0.0 and t[-1] == 1.05 and len(t) == 12


def test_check_stops_at_the_failing_step():
    def check(t, y):
        if y[0] > 0.5:
            raise RuntimeError(f"t={t}")

    with pytest.raises(RuntimeError, match="t=0.6"):
        integrate(lambda t, y: np.ones_like(y), np.zeros(1), np.array([0.0, 1.0]), 0.1,
                  INTEGRATORS["euler"], check=check)


def test_the_stage_routine_gives_each_schemes_stability_function():
    # On y' = λy one step multiplies y by the scheme's R(z), z = λ dt: a polynomial for the explicit
    # tableaux, 1/(1 - z) for linearly implicit Euler with the exact W, and for ROS2 (exact W)
    # the rational function of Verwer et al. (1999), computed here from its two stages by hand.
    lam, dt = -3.0, 0.1
    z = lam * dt
    expected = {"euler": 1 + z, "midpoint": 1 + z + z**2 / 2, "rk4": 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24,
                "rosenbrock-euler": 1 / (1 - z)}
    g = INTEGRATORS["ros2"].gamma
    k1 = lam / (1 - g * z)
    k2 = (lam * (1 + dt * k1) - 2 * k1) / (1 - g * z)
    expected["ros2"] = 1 + dt * (1.5 * k1 + 0.5 * k2)
    assert set(expected) == set(INTEGRATORS)  # a new scheme gets its R(z) here
    for name, scheme in INTEGRATORS.items():
        step = scheme.stepper(lambda t, y: lam * y, dt, np.array([[lam]]))
        assert step(0.0, np.array([1.0]))[0] == pytest.approx(expected[name], rel=1e-14), name


def test_fixed_and_adaptive_schemes_share_one_stage_loop():
    # The ros2 of this module and the measured ros2 candidate of lagrangian.adaptive have the same
    # tableau: served by the same stage routine their steps agree bit for bit, as do rk4's
    # stages computed with and without the first one handed in (the adaptive driver's f0).
    from lagrangian.adaptive import CANDIDATES
    from lagrangian.integrators import stages

    def rhs(t, y):
        return np.array([-50.0 * y[0] + np.sin(y[1]), -y[1] + np.cos(t)])

    y, dt, W = np.array([1.0, 0.5]), 0.02, np.array([[-50.0, 0.0], [0.0, -1.0]])
    fixed = INTEGRATORS["ros2"].stepper(rhs, dt, W)(0.3, y)
    adaptive, *_ = CANDIDATES["ros2"].attempt(rhs, 0.3, y, rhs(0.3, y), dt, W)
    assert np.array_equal(fixed, adaptive)
    rk4 = INTEGRATORS["rk4"]
    assert all(np.array_equal(p, q) for p, q in zip(stages(rhs, 0.3, y, dt, rk4.a, rk4.c),
                                                    stages(rhs, 0.3, y, dt, rk4.a, rk4.c, f0=rhs(0.3, y))))
