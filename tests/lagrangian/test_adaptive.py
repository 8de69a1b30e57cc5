"""Adaptive time stepping: tableaus, error control, output times, statistics, failures, stiffness."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

from comparisons.convergence import fit_order
from lagrangian.adaptive import (
    Crossings,
    ADAPTIVE,
    CANDIDATES,
    DEFAULT_CAUSE,
    AdaptiveStats,
    error_norm,
    integrate_adaptive,
)
from lagrangian.bdf import BDFScheme
from lagrangian.block_lu import BlockSchurLU, SplitJacobian
from lagrangian.diagnostics import NumericalFailure

NATIVE = [name for name, s in ADAPTIVE.items() if not isinstance(s, BDFScheme)]  # the embedded pairs
ROSENBROCK = [name for name in NATIVE if ADAPTIVE[name].needs_jacobian]


def final_state(rhs, y0, t_end, scheme, rtol, **kwargs):
    out = {}
    stats = integrate_adaptive(rhs, y0, np.array([0.0, t_end]), scheme=scheme, rtol=rtol,
                               atol=kwargs.pop("atol", rtol), dt_min=kwargs.pop("dt_min", 1e-14),
                               on_output=lambda t, y: out.update(y=y.copy()), **kwargs)
    return out["y"], stats


# ---------------------------------------------------------------- problems with known solutions


def oscillator(t, y):
    """y'' = -y: y = (cos t, -sin t)."""
    return np.array([y[1], -y[0]])


def spin(t, y):
    """Rotation at rate 1 + t with decay 0.1: y = e^{-t/10} (cos(t + t²/2), sin(t + t²/2))."""
    return (1.0 + t) * np.array([-y[1], y[0]]) - 0.1 * y


EXACT = {
    oscillator: (np.array([1.0, 0.0]), 10.0, lambda t: np.array([np.cos(t), -np.sin(t)])),
    spin: (np.array([1.0, 0.0]), 4.0,
           lambda t: np.exp(-0.1 * t) * np.array([np.cos(t + t * t / 2), np.sin(t + t * t / 2)])),
}


def wall_chain(n=40, c=250.0, r=12000.0, delta=0.05, v=0.1):
    """The cell's stiffness in one dimension: gaps ``y_i`` (µm) of a membrane-like chain to a wall.

    Elastic diffusion of rate ``c`` (spectrum up to ``4c = 1000/s``, the membrane
    modes of the cell), a drive ``v`` toward the wall, and the repulsion of
    Eq. 60 with rate ``r = 12000/s`` (``k_rep Δs`` times a Stokes mobility
    ``1/(2πμ)``) within ``δ_w = 0.05 µm``.  The chain reaches the wall at
    ``t ≈ 2.5 s`` and then rests on it, which limits an explicit scheme to
    ``dt ≲ 3/r``.
    """
    def rhs(t, y):
        return c * (np.roll(y, 1) + np.roll(y, -1) - 2 * y) - v + r * np.maximum(delta - y, 0.0)

    return rhs, 0.3 + 0.2 * np.sin(2 * np.pi * np.arange(n) / n)


# ---------------------------------------------------------------- tableaus


def fixed_step_errors(scheme, problem, n_steps, W_of, t_end=None):
    """Errors at the end of ``n`` fixed steps of the propagated and of the companion solution."""
    y0, default_end, exact = EXACT[problem]
    t_end = default_end if t_end is None else t_end
    errors, errors_hat = [], []
    for n in n_steps:
        dt = t_end / n
        y, y_hat = y0.copy(), y0.copy()
        for i in range(n):
            t = i * dt
            y = scheme.attempt(problem, t, y, problem(t, y), dt, W_of(t, y))[0]
            new, err, _, _ = scheme.attempt(problem, t, y_hat, problem(t, y_hat), dt, W_of(t, y_hat))
            y_hat = new - err
        errors.append(np.abs(y - exact(t_end)).max())
        errors_hat.append(np.abs(y_hat - exact(t_end)).max())
    return t_end / np.asarray(n_steps), np.array(errors), np.array(errors_hat)


@pytest.mark.parametrize("name", NATIVE)
def test_both_solutions_of_each_pair_have_their_design_order(name):
    """Fixed steps of ``attempt`` on the spin problem: y_new has ``order``, y_new - error ``embedded_order``."""
    scheme = ADAPTIVE[name]
    # Steps 0.2 to 0.025: the 5th-order error at the finest (~1e-8) stays far above round-off.
    W_of = (lambda t, y: (1.0 + t) * np.array([[0.0, -1.0], [1.0, 0.0]]) - 0.1 * np.eye(2))
    dts, errors, errors_hat = fixed_step_errors(scheme, spin, [20, 40, 80, 160], W_of)
    # ±0.3: the coarsest steps (0.2 with a turning rate up to 5) are not yet asymptotic;
    # measured 4.28/4.96 (rkf45), 5.22/4.14 (dopri54), 2.95/2.06 (ros34pw2).
    assert abs(fit_order(dts, errors) - scheme.order) < 0.3
    assert abs(fit_order(dts, errors_hat) - scheme.embedded_order) < 0.3


@pytest.mark.parametrize("name", ROSENBROCK)
@pytest.mark.parametrize("W", [np.zeros((2, 2)), 3.0 * np.eye(2), np.array([[-2.0, 1.0], [0.5, -4.0]])])
def test_rosenbrock_w_pairs_keep_their_orders_with_a_wrong_jacobian(name, W):
    """The W-method property: order for any W, so a Jacobian may be frozen for many steps."""
    scheme = ADAPTIVE[name]
    dts, errors, errors_hat = fixed_step_errors(scheme, spin, [40, 80, 160, 320], lambda t, y: W)
    # ±0.3 as above (measured 2.91-3.16 and 1.98-2.14); a wrong W makes the constant
    # larger, not the order lower.
    assert abs(fit_order(dts, errors) - scheme.order) < 0.3
    assert abs(fit_order(dts, errors_hat) - scheme.embedded_order) < 0.3


def test_the_measured_ros2_candidate_has_its_orders():
    """The tableau the measurement rejected is the right one: orders 2 and 1 (any W)."""
    scheme = CANDIDATES["ros2"]
    for W in (np.array([[0.0, 1.0], [-1.0, 0.0]]), np.zeros((2, 2))):
        dts, errors, errors_hat = fixed_step_errors(scheme, oscillator, [20, 40, 80, 160], lambda t, y: W,
                                                    t_end=1.0)
        # ±0.2: over one radian the first-order error (constant ~ γ + 1/2 = 2.2) is still
        # far from saturating at these steps, so the fit is asymptotic.
        assert abs(fit_order(dts, errors) - 2) < 0.2
        assert abs(fit_order(dts, errors_hat) - 1) < 0.2


def test_fehlberg_is_not_dormand_prince():
    """The paper's pair propagates order 4 (Fehlberg); scipy's RK45 is Dormand-Prince 5(4)."""
    assert (ADAPTIVE["rkf45"].order, ADAPTIVE["rkf45"].embedded_order) == (4, 5)
    assert ADAPTIVE["rkf45"].c == (0.0, 1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2)
    assert (ADAPTIVE["dopri54"].order, ADAPTIVE["dopri54"].embedded_order) == (5, 4)


@pytest.mark.parametrize("name", [n for n in NATIVE if not ADAPTIVE[n].needs_jacobian])
def test_explicit_tableau_rows_are_consistent(name):
    scheme = ADAPTIVE[name]
    # Weights sum to one (order >= 1) and c_i = sum_j a_ij; round-off of the fractions only.
    assert sum(scheme.b) == pytest.approx(1.0, abs=1e-14)
    assert sum(scheme.b_hat) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose([sum(row) for row in scheme.a], scheme.c, atol=1e-14)
    assert len(scheme.a) == len(scheme.b) == len(scheme.b_hat) == len(scheme.c)


# ---------------------------------------------------------------- error control


@pytest.mark.parametrize("problem", [oscillator, spin], ids=["oscillator", "spin"])
@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_global_error_scales_with_the_tolerance(name, problem):
    scheme = ADAPTIVE[name]
    y0, t_end, exact = EXACT[problem]
    rtols = np.array([1e-3, 1e-4, 1e-5, 1e-6])
    errors = np.array([np.abs(final_state(problem, y0, t_end, name, rtol)[0] - exact(t_end)).max()
                       for rtol in rtols])
    # Per-step control at tol gives Δt ~ tol^{1/(q+1)} and a global error ~ Δt^p:
    # slope p/(q+1) = 0.8 for rkf45, 1 for dopri54 and ros34pw2.  scipy's variable-order
    # BDF has no single p; it behaves like the 4(5) pair (measured 0.78-0.79), so 0.8.
    # Measured: 0.84-0.87 for rkf45, 0.99-1.06 for the other pairs; ±0.15 covers that
    # with margin while separating 0.8 from 1.
    if isinstance(scheme, BDFScheme):
        expected = 0.8
    else:
        expected = scheme.order / (min(scheme.order, scheme.embedded_order) + 1)
    assert abs(fit_order(rtols, errors) - expected) < 0.15
    # Ceiling: measured err/rtol <= 51 (rkf45 at 1e-6, whose ratio grows as rtol^{-1/5};
    # bdf <= 48), <= 9 for the others, over 1.6 (oscillator) and 1.9 (spin) turns.
    assert np.all(errors < 100.0 * rtols)


def test_error_norm_is_the_rms_of_the_scaled_error():
    y, y_new = np.array([1.0, -4.0]), np.array([2.0, -1.0])
    # Scales: atol + rtol * max(|y|, |y_new|) = 0.1 + 0.1 * (2, 4) = (0.3, 0.5).
    assert error_norm(np.array([0.3, 0.5]), y, y_new, 0.1, 0.1) == pytest.approx(1.0)
    assert error_norm(np.array([0.6, 0.0]), y, y_new, 0.1, 0.1) == pytest.approx(math.sqrt(2.0))
    assert error_norm(np.array([np.nan, 0.0]), y, y_new, 0.1, 0.1) == math.inf


# ---------------------------------------------------------------- outputs and statistics


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_every_output_time_is_hit_exactly(name):
    # Unequal intervals, one far shorter than the step the controller wants.
    t_out = np.array([0.0, 1e-3, 0.7, 0.7000001, 2.0, 3.3])
    seen = []
    integrate_adaptive(oscillator, np.array([0.0, 1.0]), t_out, scheme=name, rtol=1e-6,
                       atol=1e-9, dt_min=1e-14, on_output=lambda t, y: seen.append((t, y[0])))
    # The very same floats: outputs must not drift by round-off of summed steps.
    assert [t for t, _ in seen] == t_out.tolist()
    # y = sin t; the tolerance is the global error of this rtol, 1e-6 with margin.  (A pure
    # quadrature y' = cos t would not do: there the pairs' error estimates vanish, the steps
    # grow to ~1, and the cubic Hermite outputs of the explicit schemes are off by h⁴/384,
    # hermite_interpolant.)
    np.testing.assert_allclose([y for _, y in seen], np.sin(t_out), atol=1e-5)


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_step_statistics_are_consistent(name):
    t_out = np.linspace(0.0, 10.0, 7)
    calls = {"rhs": 0, "check": []}

    def rhs(t, y):
        calls["rhs"] += 1
        return oscillator(t, y)

    stats = integrate_adaptive(rhs, np.array([1.0, 0.0]), t_out, scheme=name, rtol=1e-5, atol=1e-8,
                               dt_min=1e-12, check=lambda t, y: calls["check"].append(t))
    assert isinstance(stats, AdaptiveStats) and stats.scheme == name
    # scipy's BDF does not report its rejections; the native pairs do.
    assert stats.n_rejected == -1 if isinstance(ADAPTIVE[name], BDFScheme) else stats.n_rejected >= 0
    assert stats.n_accepted == len(stats.steps) == len(stats.times) == len(calls["check"])
    np.testing.assert_array_equal(stats.times, calls["check"])  # check runs after every accepted step
    assert stats.dt_min <= stats.dt_mean <= stats.dt_max
    assert np.all(np.diff(stats.times) > 0) and stats.times[-1] == t_out[-1]
    # The steps tile the whole interval (round-off of ~100 additions only).
    assert stats.steps.sum() == pytest.approx(t_out[-1] - t_out[0], rel=1e-12)
    assert stats.n_rhs == calls["rhs"]
    summary = stats.summary()
    assert summary["n_accepted"] == stats.n_accepted and summary["dt_mean"] == stats.dt_mean


def test_a_fixed_sparse_jacobian_is_used_as_given():
    W = sp.csr_matrix(np.array([[0.0, 1.0], [-1.0, 0.0]]))
    y, stats = final_state(oscillator, np.array([1.0, 0.0]), 10.0, "ros34pw2", 1e-5, jacobian=W)
    assert stats.n_jacobian == 0
    # Same ceiling as the error-control test.
    assert np.abs(y - EXACT[oscillator][2](10.0)).max() < 100 * 1e-5


def test_a_callable_jacobian_is_refreshed_every_k_steps():
    calls = []

    def jac(t, y):
        calls.append(t)
        return np.array([[0.0, 1.0], [-1.0, 0.0]])

    _, stats = final_state(oscillator, np.array([1.0, 0.0]), 10.0, "ros34pw2", 1e-5, jacobian=jac,
                           jacobian_every=5)
    assert stats.n_jacobian == len(calls)
    # One per 5 accepted steps, plus at most one per rejection (a rejected step refreshes a stale W).
    assert math.ceil(stats.n_accepted / 5) <= stats.n_jacobian <= math.ceil(stats.n_accepted / 5) + stats.n_rejected


def test_bdf_uses_a_callable_jacobian_when_given():
    calls = []

    def jac(t, y):
        calls.append(t)
        return np.array([[0.0, 1.0], [-1.0, 0.0]])

    y, stats = final_state(oscillator, np.array([1.0, 0.0]), 10.0, "bdf", 1e-5, jacobian=jac)
    assert stats.n_jacobian == len(calls) >= 1
    # Same ceiling as the error-control test.
    assert np.abs(y - EXACT[oscillator][2](10.0)).max() < 100 * 1e-5


def test_a_finite_difference_jacobian_costs_its_rhs_evaluations():
    _, stats = final_state(oscillator, np.array([1.0, 0.0]), 10.0, "ros34pw2", 1e-4)
    # Per accepted step 3 new stages + 1 at the new state, per rejection 3, per Jacobian
    # y.size = 2, plus the first evaluation and the initial-step estimate.
    assert stats.n_rhs == 4 * stats.n_accepted + 3 * stats.n_rejected + 2 * stats.n_jacobian + 2


def test_unknown_scheme_and_bad_times_are_refused():
    with pytest.raises(ValueError, match="unknown adaptive scheme 'rk45'"):
        integrate_adaptive(oscillator, np.ones(2), np.array([0.0, 1.0]), scheme="rk45", rtol=1e-3,
                           atol=1e-6, dt_min=1e-9)
    with pytest.raises(ValueError, match="increasing"):
        integrate_adaptive(oscillator, np.ones(2), np.array([0.0, 1.0, 1.0]), scheme="rkf45", rtol=1e-3,
                           atol=1e-6, dt_min=1e-9)


# ---------------------------------------------------------------- failures


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_a_collapsing_step_stops_the_run_with_time_step_and_cause(name):
    """y' = y², y(0) = 1 blows up at t = 1: the step collapses just before."""
    with pytest.raises(NumericalFailure) as failure:
        integrate_adaptive(lambda t, y: y * y, np.array([1.0]), np.array([0.0, 2.0]), scheme=name,
                           rtol=1e-6, atol=1e-9, dt_min=1e-6)
    message = str(failure.value)
    assert message.startswith("step size collapsed at t = 0.99")
    assert f"{name} " in message and "< dt_min = 1e-06" in message
    assert "likely cause: " + DEFAULT_CAUSE in message


def test_the_callers_cause_is_named():
    with pytest.raises(NumericalFailure, match="likely cause: the membrane hit the wall$"):
        integrate_adaptive(lambda t, y: y * y, np.array([1.0]), np.array([0.0, 2.0]), scheme="rkf45",
                           rtol=1e-6, atol=1e-9, dt_min=1e-6, likely_cause="the membrane hit the wall")


@pytest.mark.parametrize("name", NATIVE)
def test_a_state_that_stays_non_finite_stops_the_run(name):
    """A rate that is NaN beyond t = 0.5: every trial past it is rejected until the step collapses."""
    def rhs(t, y):
        return np.full_like(y, np.nan) if t > 0.5 else -y

    with pytest.raises(NumericalFailure) as failure:
        integrate_adaptive(rhs, np.ones(2), np.array([0.0, 0.5, 1.0]), scheme=name, rtol=1e-3,
                           atol=1e-6, dt_min=1e-9)
    message = str(failure.value)
    assert message.startswith("step size collapsed at t = 0.5: ")
    assert "is not finite, first in component (0,)" in message


def test_a_non_finite_state_stops_bdf_at_the_first_non_finite_rate():
    times = []

    def rhs(t, y):
        times.append(t)
        return np.full_like(y, np.nan) if t > 0.5 else -y

    with pytest.raises(NumericalFailure, match=r"^state not finite at t = \S+: rhs\(t, y\) has NaN or inf and bdf "
                                               r"failed") as caught:
        integrate_adaptive(rhs, np.ones(2), np.array([0.0, 0.5, 1.0]), scheme="bdf", rtol=1e-3,
                           atol=1e-6, dt_min=1e-9)
    first = min(t for t in times if t > 0.5)
    assert f"t = {first:.6g}:" in str(caught.value)


@pytest.mark.parametrize("error", [ValueError("a bug in the rate"), np.linalg.LinAlgError("a bug")])
def test_an_error_of_the_code_inside_a_bdf_step_is_not_a_numerical_failure(error):
    # scipy turns a NaN Newton matrix into a ValueError; a ValueError of a finite state is
    # the code's (or scipy's), and must not be cached as physics.
    def rhs(t, y):
        if t > 0.5:
            raise error
        return -y

    with pytest.raises(type(error), match="a bug"):
        integrate_adaptive(rhs, np.ones(2), np.array([0.0, 1.0]), scheme="bdf", rtol=1e-3, atol=1e-6,
                           dt_min=1e-9)


def test_a_scipy_without_the_bdf_internals_the_step_needs_is_refused(monkeypatch):
    # lagrangian.bdf's step is scipy 1.17's and reads its private helpers: a future scipy that
    # renamed one must be refused with the cause, not fail inside a step.
    from lagrangian import bdf

    monkeypatch.delattr(bdf._scipy_bdf, "change_D")
    J = np.array([[-1.0, 0.0], [0.0, -2.0]])
    with pytest.raises(RuntimeError, match=r"BDF has no change_D: lagrangian.bdf's step"):
        integrate_adaptive(lambda t, y: J @ y, np.ones(2), np.array([0.0, 1.0]), scheme="bdf", rtol=1e-3,
                           atol=1e-6, dt_min=1e-9, jacobian=lambda t, y: J)


def test_a_non_finite_rate_at_an_accepted_state_stops_the_run():
    """The rate is singular exactly at the accepted state (an exactly degenerate triangle, say).

    With ``dt0`` given, rkf45 calls rhs once at t0, 5 times for the first step's stages and
    a 7th time at the state it accepted: that call returns inf.
    """
    calls = []

    def rhs(t, y):
        calls.append(t)
        return np.full_like(y, np.inf) if len(calls) == 7 else -y

    with pytest.raises(NumericalFailure, match=r"^state not finite at t = 0\.01: rhs\(t, y\) has NaN or inf"):
        integrate_adaptive(rhs, np.ones(1), np.array([0.0, 1.0]), scheme="rkf45", rtol=1e-3,
                           atol=1e-6, dt_min=1e-9, dt0=0.01)
    with pytest.raises(NumericalFailure, match="state not finite at the start"):
        integrate_adaptive(lambda t, y: -y, np.array([np.inf]), np.array([0.0, 1.0]), scheme="rkf45",
                           rtol=1e-3, atol=1e-6, dt_min=1e-9)


def test_a_non_finite_trial_step_is_retried_smaller():
    """An overflowing trial (too long a step) is a rejection, not a failure."""
    def rhs(t, y):
        return -y if np.all(np.abs(y) < 1e3) else np.full_like(y, np.inf)

    y, stats = final_state(rhs, np.array([1.0]), 1.0, "rkf45", 1e-6, dt0=50.0)
    assert stats.n_rejected >= 1
    # The global error of rtol 1e-6 on y = e^{-t}, with margin.
    assert y[0] == pytest.approx(math.exp(-1.0), abs=1e-5)


def test_max_steps_stops_the_run():
    with pytest.raises(NumericalFailure, match="rkf45 took 10 steps and reached only t = "):
        integrate_adaptive(oscillator, np.ones(2), np.array([0.0, 100.0]), scheme="rkf45", rtol=1e-8,
                           atol=1e-10, dt_min=1e-12, max_steps=10)


def test_check_stops_the_run_at_the_step_where_it_fails():
    seen = []

    def check(t, y):
        seen.append(t)
        if y[0] < 0:
            raise NumericalFailure(f"crossed at t = {t:.3f}")

    with pytest.raises(NumericalFailure, match="crossed at t = "):
        integrate_adaptive(oscillator, np.array([1.0, 0.0]), np.array([0.0, 10.0]), scheme="rkf45",
                           rtol=1e-6, atol=1e-9, dt_min=1e-12, check=check)
    # y = cos t turns negative at π/2: the run stops at the first accepted step past it.
    assert seen[-2] < np.pi / 2 < seen[-1]


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_the_event_ends_the_run_at_its_root_with_a_last_output(name):
    outputs = []
    stats = integrate_adaptive(oscillator, np.array([1.0, 0.0]), np.array([0.0, 5.0, 10.0]), scheme=name,
                               rtol=1e-6, atol=1e-9, dt_min=1e-12, on_output=lambda t, y: outputs.append(t),
                               event=lambda t, y: -y[0])
    # cos t turns negative at π/2; the root is located on the dense output of the step that
    # crossed it, whose error is of the order of the local error (rtol 1e-6 on |y| ≤ 1, over
    # |dy/dt| = 1 there): ask 1e-5.
    assert outputs[0] == 0.0 and len(outputs) == 2 and outputs[-1] == stats.t_event
    assert abs(stats.t_event - np.pi / 2) < 1e-5
    # The step that crossed it ends past it: the event time is not a step's end.
    assert stats.times[-2] < stats.t_event < stats.times[-1]


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_crossings_come_where_the_level_first_reaches_each_integer_and_change_no_step(name):
    # y = cos t: the level (1 - y[0]) / 0.3 rises from 0 to 2 / 0.3 at t = π and falls back to
    # (1 - cos 5) / 0.3 = 2.4 by t = 5, so it first reaches k = 1..6 at t = arccos(1 - 0.3 k), and
    # k = 3..6 once more on the way back, which must not be reported again.
    def run(crossings):
        return integrate_adaptive(oscillator, np.array([1.0, 0.0]), np.array([0.0, 5.0]), scheme=name,
                                  rtol=1e-8, atol=1e-10, dt_min=1e-12, crossings=crossings)

    seen = []
    stats = run(Crossings(lambda t, y: (1.0 - y[0]) / 0.3, lambda t, y: seen.append((t, y.copy()))))
    k = np.arange(1, 7)
    times = np.array([t for t, _ in seen])
    assert len(seen) == 6 and np.all(np.diff(times) > 0)
    # Each root is located on its step's dense output, whose error is of the order of the local
    # error (rtol 1e-8 on |y| <= 1) over the level's slope sin t / 0.3 >= 1.2 there: ask 1e-6.
    assert np.abs(times - np.arccos(1.0 - 0.3 * k)).max() < 1e-6
    # And the state given there is on the level to the root finder's tolerance.
    assert np.abs(np.array([(1.0 - y[0]) / 0.3 for _, y in seen]) - k).max() < 1e-9
    # The crossings are read off the dense output: the steps are those of a run without them.
    assert np.array_equal(stats.times, run(None).times)


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_the_output_times_do_not_change_the_solution(name):
    # Outputs are sampled from the dense output, so the steps, and the state at the end,
    # are the same for one output time or a hundred: equal to the last bit.
    def run(n_out):
        end = {}
        stats = integrate_adaptive(oscillator, np.array([1.0, 0.0]), np.linspace(0.0, 3.0, n_out),
                                   scheme=name, rtol=1e-6, atol=1e-9, dt_min=1e-12,
                                   on_output=lambda t, y: end.update(y=y.copy()))
        return stats, end["y"]

    few, many = run(2), run(101)
    assert np.array_equal(few[0].times, many[0].times) and np.array_equal(few[1], many[1])


@pytest.mark.parametrize("name", list(ADAPTIVE))
def test_the_dense_outputs_follow_the_solution_between_the_steps(name):
    seen = {}
    stats = integrate_adaptive(oscillator, np.array([1.0, 0.0]), np.linspace(0.0, 3.0, 61), scheme=name,
                               rtol=1e-8, atol=1e-11, dt_min=1e-12,
                               on_output=lambda t, y: seen.update({t: y.copy()}))
    t = np.array(sorted(seen))
    y = np.array([seen[k] for k in t])
    # The interpolants' error is of the order of the local error, and the global error
    # at rtol 1e-8 stays near 1e-7 over 3 time units (measured 1e-8 to 1e-7): ask 1e-6.
    np.testing.assert_allclose(y[:, 0], np.cos(t), atol=1e-6)
    # Most outputs fall between the steps' ends, so the interpolants are what is checked.
    assert np.isin(t, stats.times).sum() < len(t) // 2


# ---------------------------------------------------------------- stiffness


def test_bdf_takes_far_fewer_steps_on_the_cell_like_wall_problem():
    rhs, y0 = wall_chain()
    t_out = np.linspace(0.0, 5.0, 21)  # outputs as a scene writes them
    out = {}
    explicit = integrate_adaptive(rhs, y0, t_out, scheme="rkf45", rtol=1e-3, atol=1e-6, dt_min=1e-14,
                                  on_output=lambda t, y: out.update(explicit=y.copy()))
    stiff = integrate_adaptive(rhs, y0, t_out, scheme="bdf", rtol=1e-3, atol=1e-6, dt_min=1e-14,
                               on_output=lambda t, y: out.update(stiff=y.copy()))
    # Measured: rkf45 7872 accepted + 1145 rejected, bdf 73 accepted (a ratio of ~120 even
    # without bdf's unreported rejections); requiring 20 leaves a factor 6.
    assert explicit.n_accepted + explicit.n_rejected > 20 * stiff.n_accepted
    # RHS evaluations, finite-difference Jacobians included: measured 52959 against 1098 (48x); ask 10x.
    assert explicit.n_rhs > 10 * stiff.n_rhs
    # Both end resting on the wall at the gap δ_w - v/r = 0.05 - 8.3e-6 µm.  The explicit
    # scheme holds it to its tolerance, rtol |y| = 5e-5 per step (measured 1e-5 off);
    # bdf sits on it to round-off (measured), asked here to atol = 1e-6.
    np.testing.assert_allclose(out["explicit"], 0.05 - 0.1 / 12000.0, atol=1e-4)
    np.testing.assert_allclose(out["stiff"], 0.05 - 0.1 / 12000.0, atol=1e-6)


@pytest.mark.parametrize("name", ["bdf", "ros34pw2"])
def test_stiff_schemes_follow_the_exact_solution_of_prothero_robinson(name):
    """y' = λ(y - sin t) + cos t with λ = -1e4: y = sin t; explicit steps are limited to ~3/|λ|."""
    lam = -1e4

    def rhs(t, y):
        return lam * (y - np.sin(t)) + np.cos(t)

    y, stats = final_state(rhs, np.array([0.0]), 5.0, name, 1e-4)
    # Both are far below the tolerance (measured 4e-9, 8e-8); 1e-4 is the tolerance itself.
    assert abs(y[0] - np.sin(5.0)) < 1e-4
    # Measured 138 (bdf) and 25 (ros34pw2) steps; rkf45 takes 16479 + 1660 rejected,
    # and any explicit scheme more than 5 |λ| / 3 ~ 17000.  300 leaves a factor 2 for bdf.
    assert stats.n_accepted < 300


def test_block_schur_lu_solves_a_newton_matrix_with_block_diagonal_trailing_unknowns():

    rng = np.random.default_rng(7)
    n, b, m = 12, 4, 9
    J = rng.standard_normal((n + m * b, n + m * b))
    J[n:, n:] = 0.0
    for k in range(m):  # the trailing unknowns couple only within their block
        s = slice(n + k * b, n + (k + 1) * b)
        J[s, s] = 2.0 * rng.standard_normal((b, b))
    J[n:, :n][rng.random((m * b, n)) < 0.7] = 0.0  # each reference sees a few positions
    c = 0.1
    rhs = rng.standard_normal(len(J))
    schur = BlockSchurLU(n, b)
    x = schur.solve(schur.factor(c, SplitJacobian.of(J, n)), rhs)
    # Exact elimination: round-off of a well-conditioned 48-unknown solve.
    np.testing.assert_allclose(x, np.linalg.solve(np.eye(len(J)) - c * J, rhs), rtol=0, atol=1e-12)
    with pytest.raises(ValueError, match="is not 12 dense unknowns and blocks of 5"):
        BlockSchurLU(n, 5).factor(c, SplitJacobian.of(J, n))


def test_block_schur_lu_drops_only_the_coupling_between_blocks():
    """With entries of A22 outside its blocks (the node-level reference), the elimination solves
    the matrix without them: a Newton matrix off by those entries, not a wrong one."""

    rng = np.random.default_rng(8)
    n, b, m = 10, 2, 15
    J = rng.standard_normal((n + m * b, n + m * b))
    c = 0.05
    rhs = rng.standard_normal(len(J))
    schur = BlockSchurLU(n, b)
    x = schur.solve(schur.factor(c, SplitJacobian.of(J, n)), rhs)
    within = J.copy()
    outside = np.ones((m * b, m * b), dtype=bool)
    for k in range(m):
        outside[k * b:(k + 1) * b, k * b:(k + 1) * b] = False
    within[n:, n:][outside] = 0.0
    np.testing.assert_allclose(x, np.linalg.solve(np.eye(len(J)) - c * within, rhs), rtol=0, atol=1e-12)
    assert np.abs(x - np.linalg.solve(np.eye(len(J)) - c * J, rhs)).max() > 1e-3


def test_bdf_with_newton_blocks_takes_the_steps_of_the_dense_newton_matrix(monkeypatch):
    """The split Jacobian and the elimination change how scipy's Newton matrix is factorised,
    not the steps: on a linear stiff system with block-diagonal trailing unknowns both runs
    take the same steps to round-off, and only the run given the blocks factorises through
    the elimination."""

    # Without this count the test passes when the elimination is switched off: both runs are
    # then the same dense LU and take the same steps trivially.
    factorisations = []
    factor = BlockSchurLU.factor

    def counted(self, c, J):
        factorisations[-1] += 1
        return factor(self, c, J)

    monkeypatch.setattr(BlockSchurLU, "factor", counted)

    rng = np.random.default_rng(9)
    n, b, m = 6, 2, 5
    J = -np.diag(rng.uniform(1.0, 1e3, n + m * b))  # stiff: rates 1 to 1000
    J[:n] += 0.5 * rng.standard_normal((n, n + m * b))
    for k in range(m):
        s = slice(n + k * b, n + (k + 1) * b)
        J[s, :n][:, rng.integers(n)] = 1.0
        J[s, s] -= 0.3 * rng.random((b, b))
    split = SplitJacobian.of(J, n)
    runs = []
    for jacobian, blocks in ((lambda t, y: J, None), (lambda t, y: split, (n, b))):
        final = []
        factorisations.append(0)
        stats = integrate_adaptive(lambda t, y: J @ y, np.ones(len(J)), np.linspace(0.0, 1.0, 3), scheme="bdf",
                                   rtol=1e-6, atol=1e-9, dt_min=1e-12, jacobian=jacobian, newton_blocks=blocks,
                                   on_output=lambda t, y: final.append(y.copy()))
        runs.append((stats, final[-1]))
    (dense, y_dense), (blocks, y_blocks) = runs
    assert blocks.n_accepted == dense.n_accepted > 10 and blocks.n_jacobian == dense.n_jacobian
    # BDF refactorises at every step-size change, so the elimination runs at least once per
    # Jacobian; the dense run never reaches it.
    assert factorisations[0] == 0 and factorisations[1] >= blocks.n_jacobian
    # Round-off of two factorisations of the same matrix, carried over the steps.
    np.testing.assert_allclose(blocks.steps, dense.steps, rtol=1e-8)
    np.testing.assert_allclose(y_blocks, y_dense, rtol=0, atol=1e-10)
