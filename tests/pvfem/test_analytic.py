"""Exact linear-expansion solution (pvfem.analytic) against Appendix A.

The checks are independent of the series' own algebra: the PDE (Eq. A.8) is
checked with finite differences of the summed series, the coefficients
against scipy quadrature of Eq. A.16, and the truncation against longer sums.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import iv, j1

from pvfem.analytic import MAX_TERMS, ExpansionSolution, elastic_limit

# The paper's scene (Section 3.2.1).
PAPER = dict(radius=1.0, xi=0.5, relaxation_time=0.05, shear_modulus=1.0, u0=1e-2)


def solution(**overrides) -> ExpansionSolution:
    return ExpansionSolution(**{**PAPER, **overrides})


# Fourth-order central differences.
def d1(f, x, h):
    return (-f(x + 2 * h) + 8 * f(x + h) - 8 * f(x - h) + f(x - 2 * h)) / (12 * h)


def d2(f, x, h):
    return (-f(x + 2 * h) + 16 * f(x + h) - 30 * f(x) + 16 * f(x - h)
            - f(x - 2 * h)) / (12 * h**2)


def pde_relative_residual(sol: ExpansionSolution, r: np.ndarray, t: float) -> np.ndarray:
    """|U_t + U/lam - (2G/xi)(U_rr + U_r/r - U/r^2)| / (largest term).

    Eq. A.8 divided by lambda_T, so that lambda_T = inf is covered too."""
    # Steps: the finest length scale at t >= 0.01 is the diffusion length
    # sqrt(2 G t / xi) >= 0.2 and the fastest live rate ~ 1/t <= 100, so with
    # h = 1e-3, dt = 1e-5 the O(h^4) truncation is ~1e-10 relative while the
    # rounding amplification eps/h^2 ~ 2e-10 stays below it.
    h, dt = 1e-3, 1e-5
    lam, k = sol.relaxation_time, 2 * sol.shear_modulus / sol.xi
    u = sol.velocity(r, t)
    u_t = d1(lambda s: sol.velocity(r, s), t, dt)
    u_r = d1(lambda x: sol.velocity(x, t), r, h)
    u_rr = d2(lambda x: sol.velocity(x, t), r, h)
    terms = np.stack([u_t, u / lam, k * u_rr, k * u_r / r, k * u / r**2])
    residual = terms[0] + terms[1] - (terms[2] + terms[3] - terms[4])
    return np.abs(residual) / np.abs(terms).max(axis=0)


@pytest.mark.parametrize("t", [0.01, 0.05, 0.1])
def test_series_satisfies_the_linearised_maxwell_pde(t):
    sol = solution()
    r = np.array([0.2, 0.4, 0.6, 0.8, 0.95])
    rel = pde_relative_residual(sol, r, t)
    # Finite-difference error is ~1e-9 relative (see the step choice); a
    # wrong exponent or coefficient gives O(1) relative residuals.
    assert rel.max() < 1e-6, rel


def test_pde_residual_detects_a_wrong_decay_rate():
    """The residual check above can fail: a series whose rates are off by 1%
    (a solution of a different PDE) has an O(1e-2) relative residual."""

    class Wrong(ExpansionSolution):
        def decay_rates(self, n):
            return 1.01 * super().decay_rates(n)

    wrong = Wrong(**PAPER)
    rel = pde_relative_residual(wrong, np.array([0.5, 0.8]), 0.01)
    assert rel.max() > 1e-4


@pytest.mark.parametrize("t", [1e-6, 1e-3, 0.01, 0.1, 1.0])
def test_boundary_condition_holds(t):
    sol = solution()
    # J1(j_k) is zero to ~1e-16 (scipy's zeros), so the series adds at most
    # ~n * 1e-16 * |D_k| ~ 1e-15 to U0 at r = R.
    assert abs(sol.velocity(1.0, t) - PAPER["u0"]) < 1e-12


def test_initial_condition_interior_at_tiny_time():
    sol = solution()
    r = np.linspace(0.0, 0.9, 91)
    u = sol.velocity(r, 1e-6)
    # The diffusion length at t = 1e-6 is sqrt(2Gt/xi) = 2e-3 << 0.1, so the
    # exact profile is ~exp(-0.1^2 / (4 * 4e-6)) ~ 0 for r < 0.9; what remains
    # is the 1e-14 truncation bound plus rounding of ~900 O(U0) terms.
    assert np.abs(u).max() < 1e-12 * PAPER["u0"]
    # And exactly the initial condition at t = 0.
    assert np.array_equal(sol.velocity(np.array([0.0, 0.5, 1.0]), 0.0),
                          np.array([0.0, 0.0, PAPER["u0"]]))


@pytest.mark.parametrize("relaxation_time", [0.05, 2.0])
def test_steady_state_solves_its_ode_and_boundary_value(relaxation_time):
    sol = solution(relaxation_time=relaxation_time)
    r = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    h = 1e-3
    v = sol.steady(r)
    lhs = d2(sol.steady, r, h) + d1(sol.steady, r, h) / r - v / r**2
    # V is smooth on the scale 1/alpha >= 0.6; O(h^4) truncation ~1e-11 and
    # rounding eps*U0/h^2 ~ 2e-12 relative to alpha^2 V ~ 1e-3.
    np.testing.assert_allclose(lhs, sol.alpha**2 * v, rtol=1e-7)
    assert sol.steady(1.0) == pytest.approx(PAPER["u0"], rel=1e-15)  # exact up to rounding
    # V = U0 I1(alpha r)/I1(alpha R) where I1 does not overflow.
    np.testing.assert_allclose(v, PAPER["u0"] * iv(1, sol.alpha * r) / iv(1, sol.alpha),
                               rtol=1e-13)  # ive vs iv differ by rounding only


def test_velocity_tends_to_steady_state_at_large_time():
    sol = solution()
    r = np.linspace(0.0, 1.0, 21)
    # The slowest transient decays like exp(-mu_1 t), mu_1 ~ 79: at t = 1 the
    # transient is ~1e-37 U0, so only rounding remains.
    np.testing.assert_allclose(sol.velocity(r, 1.0), sol.steady(r), rtol=0, atol=1e-17)
    # ... and not at t = 0.05, where the transient is still visible.
    assert np.abs(sol.velocity(r, 0.05) - sol.steady(r)).max() > 1e-5 * PAPER["u0"]


@pytest.mark.parametrize("params", [PAPER, dict(PAPER, radius=1.7, relaxation_time=0.3)],
                         ids=["paper", "R=1.7"])
def test_closed_form_coefficients_match_quadrature(params):
    sol = ExpansionSolution(**params)
    R, n = sol.radius, 20
    closed = sol.coefficients(n)
    c = sol.wavenumbers(n)
    for k in range(n):
        num, _ = quad(lambda x: x * j1(c[k] * x) * sol.steady(x), 0.0, R, limit=200,
                      epsabs=0, epsrel=1e-12)
        den, _ = quad(lambda x: x * j1(c[k] * x) ** 2, 0.0, R, limit=200,
                      epsabs=0, epsrel=1e-12)
        # quad (epsrel 1e-12) on <= 20 half-oscillations; 1e-10 leaves margin.
        assert closed[k] == pytest.approx(-num / den, rel=1e-10)


def test_n_terms_grows_as_time_decreases():
    sol = solution()
    counts = [sol.n_terms(t) for t in (0.1, 0.01, 0.001)]
    assert counts[0] <= 15  # the paper's 10 terms at t = 0.1 are more than enough
    assert counts[0] < counts[1] < counts[2]
    assert counts[2] >= 20
    assert sol.n_terms(0.0) == MAX_TERMS


@pytest.mark.parametrize("t", [0.1, 0.01, 0.001, 1e-5])
def test_more_terms_than_n_terms_change_little(t):
    sol = solution()
    tol = 1e-14
    n = sol.n_terms(t, tol)
    r = np.linspace(0.0, 1.0, 51)
    auto = sol.velocity(r, t, tol=tol)
    longer = sol.velocity(r, t, n_terms=4 * n + 50)
    # The tail bound is tol * |U0|; rounding of the (up to ~300) O(U0) terms
    # adds ~1e-17 each, well inside the bound.
    assert np.abs(longer - auto).max() <= tol * PAPER["u0"]
    # Fewer terms than needed do violate it (so the check is not vacuous).
    if n > 1:
        shorter = sol.velocity(r, t, n_terms=n // 2)
        assert np.abs(longer - shorter).max() > tol * PAPER["u0"]


def test_long_relaxation_time_gives_a_nearly_linear_profile():
    r = np.linspace(0.0, 1.0, 101)
    linear = elastic_limit(r, 1.0, PAPER["u0"])
    elastic_like = solution(relaxation_time=2.0).velocity(r, 0.1)
    viscous_like = solution(relaxation_time=0.05).velocity(r, 0.1)
    dev_elastic = np.abs(elastic_like - linear).max()
    dev_viscous = np.abs(viscous_like - linear).max()
    assert dev_elastic < dev_viscous
    # Loose bound: alpha = sqrt(xi / (2 G lambda_T)) = sqrt(0.125) = 0.354 bends the
    # steady V from the line by at most max r (1 - r^2) alpha^2/8 ~ 0.385 * 0.0156 ~ 6e-3
    # of U0 (I1(x) ~ x/2 (1 + x^2/8)), and the transient left at t = 0.1 is
    # ~exp(-mu_1 t) ~ 2e-3 of U0 (measured 6.0e-3 and 2.0e-3; together 7.9e-3).
    assert dev_elastic < 0.03 * PAPER["u0"]


def test_infinite_relaxation_time_is_the_continuous_limit():
    inf = solution(relaxation_time=math.inf)
    large = solution(relaxation_time=1e8)
    r = np.linspace(0.0, 1.0, 41)
    assert inf.alpha == 0.0 and math.isinf(inf.diffusivity)
    np.testing.assert_array_equal(inf.steady(r), elastic_limit(r, 1.0, PAPER["u0"]))
    for t in (0.01, 0.1):
        # 1/lambda_T = 1e-8 perturbs rates by t/lambda_T <= 1e-9 and alpha^2
        # = 2.5e-9 perturbs V and D_k by ~1e-9 relative: far below 1e-7.
        np.testing.assert_allclose(inf.velocity(r, t), large.velocity(r, t),
                                   rtol=0, atol=1e-7 * PAPER["u0"])
    # The elastic series still satisfies its (lambda_T = inf) PDE,
    # U_t = (2G/xi)(U_rr + U_r/r - U/r^2) (same FD error budget as above),
    # and the boundary condition (as in test_boundary_condition_holds).
    assert pde_relative_residual(inf, np.array([0.3, 0.7, 0.95]), 0.01).max() < 1e-6
    assert abs(inf.velocity(1.0, 0.01) - PAPER["u0"]) < 1e-12


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("relaxation_time", [1e-6, 1e-8])
def test_large_alpha_steady_state_is_finite_without_overflow(relaxation_time):
    sol = solution(relaxation_time=relaxation_time)  # alpha = 500 and 5000
    r = np.linspace(0.0, 1.0, 1001)
    # Overflow / invalid must raise; underflow of exp(alpha (r - R)) to 0 is benign.
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise",
                                                divide="raise"):
        warnings.simplefilter("error")
        v = sol.steady(r)
        u = sol.velocity(r, 1e-3)
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(u))
    assert v[-1] == pytest.approx(PAPER["u0"], rel=1e-15)  # V(R) = U0 up to rounding
    # Boundary layer of width 1/alpha: with I1(x) ~ e^x / sqrt(2 pi x),
    # V ~ U0 sqrt(R/r) exp(alpha (r - R)) (1 + O(1/(alpha r))).
    inner = r > 0.9
    approx = PAPER["u0"] * np.sqrt(1.0 / r[inner]) * np.exp(sol.alpha * (r[inner] - 1.0))
    np.testing.assert_allclose(v[inner], approx, rtol=3 / (8 * sol.alpha * 0.9) * 1.1)
    # mu_1 t >= 1/lambda_T * 1e-3 >= 1000: the transient is gone, U = V.
    np.testing.assert_allclose(u, v, rtol=0, atol=1e-15 * PAPER["u0"])
