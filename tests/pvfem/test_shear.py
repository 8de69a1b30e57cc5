"""Oscillatory-shear continuum reference (pvfem.shear) against Section 3.1.

Closed forms are written here from the paper (Eqs. 45-49) and independent
reference solutions come from quadrature of the variation-of-constants
formula, not from the solver's own ODE machinery.
"""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from scipy.integrate import quad

from pvfem.shear import MODELS, solve_shear

# Parameters of the paper's scene (Section 3.1.1).
RELAXATION_TIME = 0.5
SHEAR_MODULUS = 0.5
GAMMA = 0.5
OMEGA = 1.0
T_OUT = np.linspace(0.0, 5.0, 501)


def tensor_mesh() -> skfem.MeshTri:
    """50 elements on the scene's square [-0.5, 0.5]^2."""
    x = np.linspace(-0.5, 0.5, 6)
    return skfem.MeshTri.init_tensor(x, x)


def refined_mesh() -> skfem.MeshTri:
    """A differently structured mesh (32 elements) of the same square."""
    return skfem.MeshTri().refined(2).translated((-0.5, -0.5))


def shear_velocity(gamma: float):
    """Eq. 38: U = (gamma y cos(2 pi omega t), 0)."""
    def velocity(x: np.ndarray, t: float) -> np.ndarray:
        return np.stack([gamma * x[1] * np.cos(2 * np.pi * OMEGA * t),
                         np.zeros_like(x[0])])
    return velocity


def a12_exact(t: np.ndarray, gamma: float = GAMMA,
              lam: float = RELAXATION_TIME) -> np.ndarray:
    """Eq. 46."""
    w = 2 * np.pi * OMEGA
    denom = w**2 * lam**2 + 1
    return (gamma * lam / denom * (-np.exp(-t / lam) + np.cos(w * t))
            + w * gamma * lam**2 * np.sin(w * t) / denom)


def normal_stress_excess(t: np.ndarray, decay_rate: float) -> np.ndarray:
    """Solution m of m' + decay_rate m = 2 gamma cos(2 pi omega t) A12, m(0)=0.

    Variation of constants, integrated by adaptive quadrature:
    m(t) = int_0^t exp(-decay_rate (t - s)) 2 gamma cos(2 pi omega s) A12(s) ds.
    """
    def integrand(s: float, t_: float) -> float:
        return (np.exp(-decay_rate * (t_ - s)) * 2 * GAMMA
                * np.cos(2 * np.pi * OMEGA * s) * a12_exact(s))
    return np.array([quad(integrand, 0.0, t_, args=(t_,), epsabs=1e-16,
                          epsrel=1e-13, limit=200)[0] for t_ in t])


def solve(model: str, *, gamma: float = GAMMA, mesh=None,
          relaxation_time: float = RELAXATION_TIME):
    return solve_shear(tensor_mesh() if mesh is None else mesh,
                       shear_velocity(gamma), model=model,
                       relaxation_time=relaxation_time,
                       shear_modulus=SHEAR_MODULUS, t_out=T_OUT)


def max_relative_error(numeric: np.ndarray, exact: np.ndarray) -> float:
    """Max-in-time error normalised by the max of |exact| over t in [0, 5]."""
    return float(np.abs(numeric - exact).max() / np.abs(exact).max())


@pytest.fixture(scope="module")
def relaxation():
    return solve("relaxation")


@pytest.fixture(scope="module")
def ucm():
    return solve("ucm")


def test_relaxation_deformation_gradient_matches_eqs_45_to_48(relaxation):
    A = relaxation.mean(relaxation.A)
    # Space is exact for this scene and DOP853 runs at rtol=1e-12, atol=1e-15
    # on A12 ~ 0.02: the global error is ~1e-11 relative; 1e-9 leaves
    # headroom for platform-dependent step sequences.
    assert max_relative_error(A[:, 0, 1], a12_exact(T_OUT)) < 1e-9
    # A11, A22, A21 are constant in exact arithmetic (their ODEs are only
    # touched by round-off in the P2 gradient of the linear velocity).
    np.testing.assert_allclose(A[:, 0, 0], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A[:, 1, 1], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A[:, 1, 0], 0.0, rtol=0, atol=1e-12)


def test_linear_maxwell_small_amplitude_shear_stress_is_G_times_a12():
    gamma = 1e-3
    fields = solve("linear-maxwell", gamma=gamma)
    sigma = fields.mean(fields.sigma)
    assert fields.A is None
    # Project acceptance criterion (Eqs. 51-52): 1e-8 relative.  The default
    # atol=1e-15 against sigma12 ~ 2e-5 keeps the integration error ~1e-10.
    assert max_relative_error(sigma[:, 0, 1],
                              SHEAR_MODULUS * a12_exact(T_OUT, gamma)) < 1e-8
    np.testing.assert_allclose(sigma[:, 1, 0], sigma[:, 0, 1], rtol=0,
                               atol=1e-16)  # tau is symmetric by construction
    # tau11 = tau22 = 0 exactly (D has no diagonal); round-off only.
    np.testing.assert_allclose(sigma[:, 0, 0], SHEAR_MODULUS, rtol=0,
                               atol=1e-13)
    np.testing.assert_allclose(sigma[:, 1, 1], SHEAR_MODULUS, rtol=0,
                               atol=1e-13)


def test_ucm_shear_and_22_stress_follow_eqs_42_and_44_times_G(ucm):
    sigma = ucm.mean(ucm.sigma)
    # Same integration-error budget as the relaxation test.
    assert max_relative_error(sigma[:, 0, 1],
                              SHEAR_MODULUS * a12_exact(T_OUT)) < 1e-9
    # sigma22' = (G - sigma22)/lambda from sigma22(0) = G: round-off only.
    np.testing.assert_allclose(sigma[:, 1, 1], SHEAR_MODULUS, rtol=0,
                               atol=1e-12)


def test_normal_stress_relaxes_twice_as_fast_in_paper_model_as_in_ucm(
        relaxation, ucm):
    m_ucm = normal_stress_excess(T_OUT, 1 / RELAXATION_TIME)
    m_paper = normal_stress_excess(T_OUT, 2 / RELAXATION_TIME)
    sigma_ucm = ucm.mean(ucm.sigma)
    sigma_paper = relaxation.mean(relaxation.sigma)
    # m ~ A12^2 ~ 5e-4 and sigma11 ~ 0.5 is controlled by rtol=1e-12, so the
    # error relative to max|G m| is ~1e-9 at worst; 1e-8 leaves headroom while
    # the UCM/paper difference below is ~0.5 of max|m|.
    assert max_relative_error((sigma_ucm[:, 0, 0] - SHEAR_MODULUS)
                              / SHEAR_MODULUS, m_ucm) < 1e-8
    assert max_relative_error((sigma_paper[:, 0, 0] - SHEAR_MODULUS)
                              / SHEAR_MODULUS, m_paper) < 1e-8
    # Eq. 49: the paper model's m is A12^2 (same budget).
    assert max_relative_error((sigma_paper[:, 0, 0] - SHEAR_MODULUS)
                              / SHEAR_MODULUS, a12_exact(T_OUT)**2) < 1e-8
    # The models differ at gamma = 0.5 in sigma11 by a clearly nonzero
    # amount (>10% of the normal-stress excess, far above any error above)...
    assert (np.abs(sigma_ucm[:, 0, 0] - sigma_paper[:, 0, 0]).max()
            > 0.1 * np.abs(sigma_paper[:, 0, 0] - SHEAR_MODULUS).max())
    # ...while their shear stresses agree to the integration error.
    assert max_relative_error(sigma_ucm[:, 0, 1], sigma_paper[:, 0, 1]) < 1e-9


@pytest.mark.parametrize("model", MODELS)
def test_every_element_carries_the_same_fields(model):
    fields = solve(model, mesh=refined_mesh())
    # The shear's velocity gradient is uniform and every element starts from
    # the same state, so elements differ by round-off in the P2 gradient
    # only: 1e-12 of the field scale.
    for field in (fields.sigma,) if fields.A is None else (fields.sigma,
                                                            fields.A):
        scale = np.abs(field).max()
        np.testing.assert_allclose(field, np.broadcast_to(
            field[:, :1], field.shape), rtol=0, atol=1e-12 * scale)


def test_infinite_relaxation_time_gives_elastic_shear_of_eq_39():
    fields = solve("relaxation", relaxation_time=float("inf"))
    A = fields.mean(fields.A)
    assert np.all(np.isfinite(A))
    # A follows the displacement gradient of Eq. 39; integration error only.
    exact = GAMMA * np.sin(2 * np.pi * OMEGA * T_OUT) / (2 * np.pi * OMEGA)
    assert max_relative_error(A[:, 0, 1], exact) < 1e-9
    np.testing.assert_allclose(A[:, 0, 0], 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(A[:, 1, 1], 1.0, rtol=0, atol=1e-12)


def test_quadratic_velocity_gradient_is_exact_at_quadrature_points():
    # A non-uniform flow U = (gamma y^2 cos(2 pi omega t), 0): P2 holds it
    # exactly, so with no relaxation A12 = 2 y S(t) pointwise,
    # S = gamma sin(2 pi omega t)/(2 pi omega), and its element mean (linear in
    # y, integrated exactly) is 2 y_centroid S(t).
    mesh = tensor_mesh()

    def velocity(x, t):
        return np.stack([GAMMA * x[1]**2 * np.cos(2 * np.pi * OMEGA * t),
                         np.zeros_like(x[0])])

    fields = solve_shear(mesh, velocity, model="relaxation",
                         relaxation_time=float("inf"),
                         shear_modulus=SHEAR_MODULUS, t_out=T_OUT)
    S = GAMMA * np.sin(2 * np.pi * OMEGA * T_OUT) / (2 * np.pi * OMEGA)
    y_centroid = mesh.p[1, mesh.t].mean(axis=0)
    exact = 2 * S[:, None] * y_centroid[None, :]
    # Integration error only (rtol=1e-12 on A ~ 1).
    np.testing.assert_allclose(fields.A[:, :, 0, 1], exact, rtol=0,
                               atol=1e-10 * np.abs(exact).max())


def test_vertex_velocity_is_the_prescribed_velocity(relaxation):
    mesh = tensor_mesh()
    exact = np.stack([shear_velocity(GAMMA)(mesh.p, t).T for t in T_OUT])
    # Nodal interpolation is exact at the vertices; round-off only.
    np.testing.assert_allclose(relaxation.velocity, exact, rtol=0, atol=1e-15)


def test_n_dofs_counts_p2_velocity_dofs_and_four_unknowns_per_quadrature_point(
        relaxation):
    mesh = tensor_mesh()
    # Euler's formula for a triangulated disc: edges = vertices + faces - 1.
    n_edges = mesh.nvertices + mesh.nelements - 1
    n_velocity = 2 * (mesh.nvertices + n_edges)  # P2: vertex + edge nodes
    # skfem's default quadrature for P2 is the 6-point degree-4 rule.
    assert relaxation.n_dofs == n_velocity + 4 * 6 * mesh.nelements
    np.testing.assert_allclose(relaxation.element_areas, 1 / mesh.nelements,
                               rtol=1e-14)  # uniform mesh of the unit square


def test_unknown_model_raises_value_error_listing_models():
    with pytest.raises(ValueError, match="relaxation, linear-maxwell, ucm"):
        solve("oldroyd-b")
