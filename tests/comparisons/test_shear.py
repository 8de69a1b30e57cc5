"""The shear scene: exact solution, acceptance figures, convergence orders, model differences."""

import math
from dataclasses import replace

import numpy as np
import pytest

from comparisons.convergence import fit_order
from comparisons.scenes.shear import ShearParams, exact_A12, exact_stress, run_fem, run_lagrangian
from comparisons.studies.shear import QUICK_STEPS, step_error
from lagrangian.diagnostics import NumericalFailure
from lagrangian.integrators import EXPLICIT

P = ShearParams()


def test_exact_A12_satisfies_eq42_and_starts_undeformed():
    t = np.linspace(0.05, 5, 200)
    h = 1e-5
    a = exact_A12(t, P.gamma, P.omega, P.relaxation_time)
    da = (exact_A12(t + h, P.gamma, P.omega, P.relaxation_time)
          - exact_A12(t - h, P.gamma, P.omega, P.relaxation_time)) / (2 * h)
    residual = P.relaxation_time * (da - P.gamma * np.cos(2 * math.pi * P.omega * t)) + a
    # Central differences at h = 1e-5 on an O(1)-smooth function: truncation ~1e-10, round-off ~1e-11.
    assert np.abs(residual).max() < 1e-8
    assert exact_A12(0.0, P.gamma, P.omega, P.relaxation_time) == pytest.approx(0.0, abs=1e-15)


def test_exact_A12_tends_to_the_elastic_shear_for_infinite_relaxation_time():
    t = np.linspace(0, 5, 50)
    elastic = exact_A12(t, P.gamma, P.omega, math.inf)
    # Eq. 46 at λ_T = 1e6 differs from its limit by O(1/λ_T).
    np.testing.assert_allclose(exact_A12(t, P.gamma, P.omega, 1e6), elastic, atol=1e-6)


@pytest.mark.parametrize("relaxation_time", [P.relaxation_time, math.inf])
def test_exact_stress_is_eq49_of_the_integrated_eqs_41_to_44(relaxation_time):
    """exact_stress against σ = G A Aᵀ (Eqs. 14, 49) of A integrated from Eqs. 41-44, not from Eq. 46."""
    from scipy.integrate import solve_ivp

    p = replace(P, relaxation_time=relaxation_time)
    w, G = 2 * math.pi * p.omega, p.shear_modulus

    def rate(t, a):  # Eq. 22 for the shear: dA/dt = ∇U A + (I - A)/λ_T (Eqs. 40-44)
        A = a.reshape(2, 2)
        grad_u = np.array([[0.0, p.gamma * math.cos(w * t)], [0.0, 0.0]])
        return (grad_u @ A + (np.eye(2) - A) / relaxation_time).ravel()

    t = np.linspace(0.0, p.t_end, 101)
    A = solve_ivp(rate, (0.0, p.t_end), np.eye(2).ravel(), method="DOP853", t_eval=t,
                  rtol=1e-12, atol=1e-14).y.T.reshape(-1, 2, 2)
    sigma = G * A @ A.transpose(0, 2, 1)
    exact = exact_stress(t, p)
    # DOP853 at rtol 1e-12 on O(1) components over 5 time units: error ~1e-11 of G.
    for key, (i, j) in {"sigma11": (0, 0), "sigma12": (0, 1), "sigma22": (1, 1)}.items():
        np.testing.assert_allclose(exact[key], sigma[:, i, j], rtol=0, atol=1e-9 * G, err_msg=key)
    np.testing.assert_allclose(sigma[:, 1, 0], sigma[:, 0, 1], rtol=0, atol=1e-15)  # symmetric
    assert np.ptp(exact["sigma12"]) > 0.1 * G  # the shear stress does oscillate (not a trivial match)


def test_both_methods_give_the_stress_of_eq49():
    """The shear and normal stresses of both methods against Eq. 49 (the paper's model, σ = G A Aᵀ)."""
    p = replace(P, t_end=1.0)
    lagrangian, fem = run_lagrangian(replace(p, dt=1e-2)), run_fem(p)
    np.testing.assert_array_equal(lagrangian.series["t"], fem.series["t"])
    exact = exact_stress(fem.series["t"], p)
    for key in ("sigma11", "sigma12", "sigma22"):
        # RK4 at dt = 1e-2: A12 within 1e-8 relative (test above); DOP853 at rtol 1e-12. Both bands
        # are 1e-8 of G, the scale of every component.
        np.testing.assert_allclose(lagrangian.series[key], exact[key], rtol=0, atol=1e-8 * P.shear_modulus)
        np.testing.assert_allclose(fem.series[key], exact[key], rtol=0, atol=1e-8 * P.shear_modulus)
    assert fem.errors["sigma12_max_rel"] <= 1e-8


def test_forward_euler_meets_the_paper_accuracy_at_dt_1e4():
    run = run_lagrangian(replace(P, integrator="euler", dt=1e-4))
    # Acceptance figure of the project (issue 2): first-order Euler at dt = 1e-4.
    assert run.errors["A12_max_rel"] <= 1.2e-4


def test_rk4_at_dt_1e2_is_accurate_to_1e8():
    run = run_lagrangian(replace(P, integrator="rk4", dt=1e-2))
    assert run.errors["A12_max_rel"] <= 1e-8


@pytest.mark.parametrize("name", list(EXPLICIT))
def test_particle_method_converges_at_each_integrators_design_order(name):
    dts = np.array(QUICK_STEPS[name])
    errors = np.array([step_error(P, name, dt) for dt in dts])
    # ±0.15 around the design order; the step ranges are chosen inside the asymptotic regime.
    assert abs(fit_order(dts, errors) - EXPLICIT[name].order) < 0.15
    # Ceiling on the constant C = error/dt^order (measured 0.86, 0.58, 0.087 for euler, midpoint, rk4).
    assert errors[-1] < 2.0 * dts[-1] ** EXPLICIT[name].order


def test_series_are_homogeneous_and_match_eq49():
    run = run_lagrangian(replace(P, dt=1e-3, t_end=1.0))
    s = run.series
    # A11 = A22 = 1 and A21 = 0 exactly (Eqs. 45, 47, 48) up to round-off in the relaxation.
    np.testing.assert_allclose(s["A11"], 1.0, atol=1e-12)
    np.testing.assert_allclose(s["A22"], 1.0, atol=1e-12)
    np.testing.assert_allclose(s["A21"], 0.0, atol=1e-12)
    G = P.shear_modulus
    # Eq. 49 holds exactly given the computed A12 (σ = G A Aᵀ), so only round-off separates them.
    np.testing.assert_allclose(s["sigma11"], G * (1 + s["A12"] ** 2), rtol=1e-12)
    np.testing.assert_allclose(s["sigma12"], G * s["A12"], rtol=1e-10, atol=1e-15)


def test_fem_linear_maxwell_stress_matches_eq46_to_1e8():
    run = run_fem(replace(P, model="linear-maxwell", gamma=1e-3))
    # Acceptance figure of the project (issue 2).
    assert run.errors["sigma12_max_rel"] <= 1e-8


def test_model_differs_from_linear_maxwell_by_order_gamma_squared():
    peaks = []
    gammas = np.array([1e-1, 1e-2, 1e-3])
    for g in gammas:
        p = replace(P, gamma=g, t_end=2.0)
        model, maxwell = run_fem(p), run_fem(replace(p, model="linear-maxwell"))
        peaks.append(np.max(np.abs(model.series["sigma11"] - maxwell.series["sigma11"])) / P.shear_modulus)
    # Eq. 49 - Eq. 52 = G A12², quadratic in γ: slope 2 (band ±0.05, the relation is exact up to tolerance).
    assert abs(fit_order(gammas, np.array(peaks)) - 2.0) < 0.05
    # The paper's Fig. 4 statement: below γ² at γ = 1e-3.
    assert peaks[-1] < 1e-6


def test_paper_model_and_ucm_differ_only_in_the_first_normal_stress():
    model, ucm = run_fem(replace(P, model="relaxation")), run_fem(replace(P, model="ucm"))
    G = P.shear_modulus
    # Same σ12 and σ22 up to the DOP853 tolerance (rtol 1e-12 on O(G) values).
    assert np.max(np.abs(model.series["sigma12"] - ucm.series["sigma12"])) < 1e-9 * G
    assert np.max(np.abs(model.series["sigma22"] - ucm.series["sigma22"])) < 1e-9 * G
    # σ11 differs by a clearly resolved amount (measured ≈ 3e-3 G).
    assert np.max(np.abs(model.series["sigma11"] - ucm.series["sigma11"])) > 1e-3 * G


def test_particle_method_and_fem_agree_on_the_paper_model():
    p = replace(P, t_end=1.0)
    lag, fem = run_lagrangian(p), run_fem(p)
    # RK4 at the default dt = 1e-3 (error ~1e-13) against DOP853 at rtol 1e-12.
    np.testing.assert_allclose(lag.series["A12"], fem.series["A12"], atol=1e-10)


def test_unstable_step_stops_with_time_and_cause():
    p = replace(P, integrator="euler", relaxation_time=1e-4, dt=1e-3, t_end=1.0)
    with np.errstate(all="ignore"), pytest.raises(NumericalFailure, match=r"at t = .*likely cause: time step"):
        run_lagrangian(p)


@pytest.mark.parametrize("relaxation", ["node", "element"])
def test_both_deformation_relaxations_give_eq46_to_the_rk4_time_error(relaxation):
    # ∇U is uniform, so both are exact in space; rk4 at dt = 1e-2 leaves ~1e-9 of max|A12|.
    run = run_lagrangian(ShearParams(relaxation=relaxation, integrator="rk4", dt=1e-2))
    assert run.errors["A12_max_rel"] < 1e-8
    assert run.errors["sigma12_max_rel"] < 1e-8


def test_ucm_relaxation_gives_the_upper_convected_maxwell_stress_of_the_fem():
    """γ = 0.5: far from linear, where Eq. 22 and UCM differ in σ11 by ~1e-3 G (module doc)."""
    p = ShearParams(relaxation="ucm", integrator="rk4", dt=1e-2)
    particle = run_lagrangian(p)
    ucm = run_fem(replace(p, model="ucm"))
    paper = run_fem(replace(p, model="relaxation"))
    for key in ("sigma11", "sigma12", "sigma22"):
        scale = np.abs(ucm.series[key]).max()
        # Exact per triangle: only rk4's error at dt = 1e-2 (~1e-9 of the stress) and the
        # FEM's tight time integration remain.
        assert np.abs(particle.series[key] - ucm.series[key]).max() < 1e-8 * scale, key
    # Control: the paper's model is far off in σ11, so the comparison can fail.
    assert np.abs(paper.series["sigma11"] - ucm.series["sigma11"]).max() > 1e-4 * p.shear_modulus
    assert np.all(np.isnan(particle.series["A12"]))  # a metric has no unique A (scene doc)
