"""The membrane–cortex force (Eqs. 58–59) against its discrete energy, and its relaxation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from lagrangian import membrane
from lagrangian.integrators import INTEGRATORS, integrate

SETTINGS = settings(max_examples=60, deadline=None)
GAMMA, K = 400.0, 1600.0  # Table 1, pN/µm


def regular_polygon(n: int, r: float, centre=(0.0, 0.0), phase: float = 0.0) -> np.ndarray:
    theta = phase + 2 * np.pi * np.arange(n) / n
    return np.column_stack([centre[0] + r * np.cos(theta), centre[1] + r * np.sin(theta)])


@st.composite
def closed_curves(draw):
    """A jittered regular N-gon with reference lengths within ±40% of its sides.

    A jitter of at most 0.2 of the side keeps every segment longer than 0.6
    sides, so the tangents stay well defined; the curve need not be simple
    for the gradient identity, which holds for any positions.
    """
    n = draw(st.integers(3, 14))
    r = draw(st.floats(1.0, 10.0))
    side = 2 * r * np.sin(np.pi / n)
    jitter = draw(arrays(float, (n, 2), elements=st.floats(-0.2, 0.2)))
    X = regular_polygon(n, r) + side * jitter
    ratio = draw(arrays(float, (n,), elements=st.floats(0.6, 1.4)))
    ds = membrane.segment_lengths(X) * ratio
    return X, ds


@SETTINGS
@given(closed_curves())
def test_force_is_minus_the_gradient_of_the_energy(curve):
    X, ds = curve
    F = membrane.forces(X, ds, GAMMA, K)
    h = 1e-6
    grad = np.zeros_like(X)
    for j in range(X.shape[0]):
        for c in range(2):
            dX = np.zeros_like(X)
            dX[j, c] = h
            grad[j, c] = (membrane.energy(X + dX, ds, GAMMA, K) - membrane.energy(X - dX, ds, GAMMA, K)) / (2 * h)
    # Central differences: truncation ~ h² k / L² ≈ 1e-9, round-off ~ eps E / h with
    # E < 1e5 pN, i.e. ~ 2e-5 pN/µm, against forces of order γ + k ~ 1e3: 1e-3 absolute is
    # well above both and far below any wrong factor or sign.
    np.testing.assert_allclose(F, -grad, atol=1e-3)


@SETTINGS
@given(closed_curves())
def test_no_net_force_and_no_net_torque(curve):
    X, ds = curve
    F = membrane.forces(X, ds, GAMMA, K)
    scale = np.abs(F).max()
    torque = np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0])
    # Both vanish identically; what is left is round-off of N terms of size |F| (and |X||F|).
    assert np.abs(F.sum(axis=0)).max() < 1e-12 * X.shape[0] * scale
    assert abs(torque) < 1e-12 * X.shape[0] * scale * np.abs(X).max()


@pytest.mark.parametrize("n", [3, 8, 62, 200])
def test_regular_polygon_at_rest_gives_the_laplace_pressure(n):
    r, centre = 8.0, np.array([3.0, -2.0])
    X = regular_polygon(n, r, centre, phase=0.3)
    ds = membrane.segment_lengths(X)
    F = membrane.forces(X, ds, GAMMA, K)
    f = membrane.force_density(X, ds, GAMMA, K)
    inward = (centre - X) / r
    # Exact discrete values (module docstring): |F| = 2γ sin(π/N) inward, |f| = γ/r;
    # only round-off is allowed.
    np.testing.assert_allclose(F, 2 * GAMMA * np.sin(np.pi / n) * inward, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(f, GAMMA / r * inward, rtol=1e-12, atol=1e-10)
    # At rest the tension reduces to γ, exactly (L / ds = 1 in floating point).
    np.testing.assert_array_equal(membrane.tensions(X, ds, GAMMA, K), GAMMA)


def test_stretched_polygon_carries_the_elastic_tension():
    n, r, stretch = 20, 5.0, 1.1
    X = regular_polygon(n, r)
    ds = membrane.segment_lengths(X) / stretch
    T = GAMMA + K * (stretch - 1.0)
    # Round-off only: both sides are closed-form.
    np.testing.assert_allclose(membrane.tensions(X, ds, GAMMA, K), T, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(membrane.forces(X, ds, GAMMA, K), axis=1),
                               2 * T * np.sin(np.pi / n), rtol=1e-12)
    side = 2 * r * np.sin(np.pi / n)
    expected = n * (GAMMA * side + 0.5 * K * (side - side / stretch) ** 2 / (side / stretch))
    assert membrane.energy(X, ds, GAMMA, K) == pytest.approx(expected, rel=1e-12)


def test_node_lengths_sum_to_the_length_of_the_curve():
    ds = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(membrane.node_lengths(ds), [2.5, 1.5, 2.5, 3.5])
    assert membrane.node_lengths(ds).sum() == pytest.approx(ds.sum())


def test_relaxation_fixed_point_and_poroelastic_limit():
    X = regular_polygon(10, 4.0) + 0.1 * np.random.default_rng(0).standard_normal((10, 2))
    L = membrane.segment_lengths(X)
    # At ds = L the rate is exactly zero.
    np.testing.assert_array_equal(membrane.reference_length_rate(X, L, 30.0), 0.0)
    # Longer segments than their reference grow it and shorter ones shrink it.
    ds = L * np.linspace(0.7, 1.3, 10)
    rate = membrane.reference_length_rate(X, ds, 30.0)
    assert np.all(np.sign(rate) == np.sign(L - ds))
    np.testing.assert_array_equal(membrane.reference_length_rate(X, ds, np.inf), 0.0)


def test_relaxation_relaxes_the_stretch_exponentially_at_fixed_length():
    """The 1D Eq. 22 at rest: A - 1 = (A0 - 1) exp(-t / λ_T), for any initial stretch."""
    X = regular_polygon(6, 2.0)
    L = membrane.segment_lengths(X)
    A0 = np.array([0.5, 0.8, 1.0, 1.2, 1.6, 2.5])
    lam, t_end = 2.0, 3.0
    final = {}
    integrate(lambda t, ds: membrane.reference_length_rate(X, ds, lam), L / A0, np.array([0.0, t_end]),
              1e-2, INTEGRATORS["rk4"], on_output=lambda t, ds: final.update(ds=ds))
    A = L / final["ds"]
    # RK4 at dt = 1e-2 on a rate of order 1/λ_T = 0.5: global error ~ (dt/λ)^4 ~ 1e-10;
    # the simpler law d(ds)/dt = (L - ds)/λ would miss by ~ 0.1 for A0 = 2.5.
    np.testing.assert_allclose(A - 1.0, (A0 - 1.0) * np.exp(-t_end / lam), atol=1e-8)


def test_invalid_input_is_refused():
    X = regular_polygon(5, 1.0)
    with pytest.raises(ValueError, match="shape"):
        membrane.forces(X[:2], np.ones(2), GAMMA, K)
    with pytest.raises(ValueError, match="positive"):
        membrane.forces(X, np.zeros(5), GAMMA, K)
    with pytest.raises(ValueError, match="shape"):
        membrane.forces(X, np.ones(4), GAMMA, K)


def test_the_stiffness_is_the_forces_derivative_and_symmetric():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0 * np.pi, 11, endpoint=False)
    X = np.column_stack([np.cos(t), np.sin(t)]) * (1.0 + 0.1 * rng.standard_normal((11, 1)))
    ds = 0.9 * membrane.segment_lengths(X)
    K = membrane.stiffness(X, ds, 2.0, 5.0).toarray()
    h = 1e-6
    numeric = np.empty_like(K)
    for i in range(K.shape[1]):
        step = np.zeros(K.shape[1])
        step[i] = h
        plus = membrane.forces((X.ravel() + step).reshape(-1, 2), ds, 2.0, 5.0)
        minus = membrane.forces((X.ravel() - step).reshape(-1, 2), ds, 2.0, 5.0)
        numeric[:, i] = ((plus - minus) / (2.0 * h)).ravel()
    # Central differences: error ~ h² |F'''| ~ 1e-11, round-off ~ 1e-16/h ~ 1e-10.
    np.testing.assert_allclose(K, numeric, rtol=0, atol=1e-8)
    np.testing.assert_array_equal(K, K.T)  # minus the energy's Hessian
