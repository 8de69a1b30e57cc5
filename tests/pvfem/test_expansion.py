"""The linear expansion continuum reference (pvfem.expansion) against Appendix A.

The reference solution here is written independently of pvfem.analytic:
steady state V(r) = U0 I1(alpha r) / I1(alpha R), alpha = sqrt(xi / (2 G lam))
(Eq. A.12), plus the Bessel series of Eqs. A.13/A.16 with coefficients by
quadrature.  Paper parameters (Section 3.2): xi = 0.5, lam = 0.05, G = 1,
U0 = 1e-2, R = 1.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from comparisons.convergence import fit_order
import pytest
from scipy.integrate import quad
from scipy.special import iv, jn_zeros, jv
from skfem import Basis, ElementTriP2

from pvfem.expansion import (ExpansionFields, _dof_vector, disk_mesh,
                             radial_error_l2, solve_expansion)
from pvfem.forms import azimuthal_square, unit

XI, LAM, G, U0, R = 0.5, 0.05, 1.0, 1e-2, 1.0
ALPHA = np.sqrt(XI / (2.0 * G * LAM))


def steady(radius: float = R):
    """Eq. A.12 on a disk of the given radius."""
    return lambda r: U0 * iv(1, ALPHA * r) / iv(1, ALPHA * radius)


@lru_cache(maxsize=None)
def _series_terms(n_terms: int = 10):
    c = jn_zeros(1, n_terms) / R
    V = steady()
    D = np.array([-quad(lambda r: jv(1, ck * r) * V(r) * r, 0.0, R, limit=200)[0]
                  / quad(lambda r: jv(1, ck * r) ** 2 * r, 0.0, R, limit=200)[0]
                  for ck in c])                                         # Eq. A.16
    return c, D


def series(t: float, n_terms: int = 10):
    """Eq. A.13: V(r) + sum_k D_k J1(c_k r) exp(-(2 G lam c_k^2 / xi + 1) t / lam)."""
    c, D = _series_terms(n_terms)
    decay = np.exp(-(2.0 * G * LAM * c ** 2 / XI + 1.0) * t / LAM)
    V = steady()
    return lambda r: V(r) + np.tensordot(D * decay, jv(1, np.multiply.outer(c, r)), axes=1)


@lru_cache(maxsize=None)
def mesh(mesh_size: float, radius: float = R):
    return disk_mesh(radius, mesh_size)


def solve(mesh_size: float, t_out, dt: float, *, relaxation_time: float = LAM,
          radius: float = R) -> ExpansionFields:
    return solve_expansion(mesh(mesh_size, radius), xi=XI, relaxation_time=relaxation_time,
                           shear_modulus=G, u0=U0, t_out=np.asarray(t_out, dtype=float), dt=dt)


def azimuthal_rms(fields: ExpansionFields, k: int) -> float:
    u = fields.basis.interpolate(_dof_vector(fields, k))
    return float(np.sqrt(azimuthal_square.assemble(fields.basis, u=u)
                         / unit.assemble(fields.basis)))


def mean_edge(m) -> float:
    p = m.doflocs
    return float(np.linalg.norm(p[:, m.facets[1]] - p[:, m.facets[0]], axis=0).mean())


# ---------------------------------------------------------------------------
# The reference itself


def test_series_reference_starts_at_rest_and_tends_to_steady_state():
    # The test's own series must satisfy U(r, 0) = 0 inside (Eq. A.15) and the
    # boundary condition.  At t = 0 the Fourier-Bessel series of -V, which
    # does not vanish at r = R, converges only like 1/n even inside (measured
    # max over r <= 0.8: 9.8e-2, 2.0e-2, 1.0e-2 U0 for 10, 50, 100 terms),
    # hence 100 terms and 2e-2 U0; a wrong D_k (sign, norm) leaves O(U0).
    r = np.linspace(0.0, 0.8, 9)
    assert np.max(np.abs(series(0.0, n_terms=100)(r))) < 2e-2 * U0
    # At r = R every J1(c_k R) vanishes (to rounding): U = U0.
    assert series(0.05)(np.array([R]))[0] == pytest.approx(U0, rel=1e-12)
    # By t = 0.1 the 10th term is exp(-404) and the 3rd exp(-43): 10 and 40
    # terms agree to rounding.
    assert np.max(np.abs(series(0.1)(r) - series(0.1, n_terms=40)(r))) < 1e-15 * U0


# ---------------------------------------------------------------------------
# Curved mesh


@pytest.mark.parametrize("radius", [1.0, 2.5])
def test_curved_mesh_boundary_nodes_including_midsides_lie_on_the_circle(radius):
    m = disk_mesh(radius, 0.2 * radius)
    boundary_nodes = m.dofs.get_facet_dofs(m.boundary_facets()).flatten()
    midsides = boundary_nodes[boundary_nodes >= m.t.max() + 1]
    assert len(midsides) == len(m.boundary_facets())
    # gmsh places nodes on the exact OCC circle: rounding only (1e-12 relative).
    r = np.linalg.norm(m.doflocs[:, boundary_nodes], axis=0)
    assert np.max(np.abs(r - radius)) < 1e-12 * radius
    # Curved geometry: the isoparametric area error is O(h^4) (measured
    # 1e-5 pi R^2 relative at h = 0.2 R); a straight-sided mesh of the same
    # size would lose ~ (2 pi R / h) h^3 / (12 R) ~ 5e-3 pi R^2.
    area = unit.assemble(Basis(m, ElementTriP2()))
    assert area == pytest.approx(np.pi * radius ** 2, rel=1e-4)


# ---------------------------------------------------------------------------
# Boundary data, initial state, time grid


def test_boundary_velocity_is_u0_times_outward_normal_and_initial_velocity_is_zero():
    f = solve(0.2, [0.0, 0.01], dt=1e-3)
    m = mesh(0.2)
    on_circle = m.dofs.get_facet_dofs(m.boundary_facets()).flatten()
    x = f.nodes[on_circle]
    # Nodal interpolation of U0 x / R at boundary nodes lying on the circle:
    # exact to rounding.
    np.testing.assert_allclose(f.U[1][on_circle], U0 * x / R, rtol=0, atol=1e-15)
    assert np.all(f.U[0] == 0.0)
    assert f.n_steps == 10 and f.n_dofs == 2 * len(f.nodes)


def test_output_time_off_the_step_grid_is_refused():
    with pytest.raises(ValueError):
        solve(0.4, [0.015, 0.1], dt=1e-2)


# ---------------------------------------------------------------------------
# Accuracy


def test_long_time_velocity_is_the_steady_bessel_profile_and_stays_radial():
    # t = 1 is 20 relaxation times and 16 decay times of the slowest mode
    # (rate 2 G c_1^2 / xi + 1 / lam = 79): transients are exp(-79) ~ 0, and
    # BDF2 with dt = 0.05 damps them by |root| < 0.3 per step.  What remains
    # is the P2 discretisation error of the steady state: measured 1.1e-6 U0
    # at mesh_size 0.04 (C h^3 with C ~ 0.018), ceiling 2e-6 leaves room for
    # a different unstructured mesh of the same size.
    f = solve(0.04, [1.0], dt=0.05)
    assert radial_error_l2(f, 0, steady()) < 2e-6 * U0
    # The unstructured mesh breaks the radial symmetry only at discretisation
    # level: measured U_theta RMS 6.3e-7 U0.
    assert azimuthal_rms(f, 0) < 1e-6 * U0


def test_steady_state_on_a_larger_disk_uses_its_radius():
    # R = 2, mesh_size 0.2 (h / R = 0.1): measured 1.1e-4 U0 (the profile
    # I1(alpha r) is steeper, alpha R = 4.5).  Normal or radius mistakes in
    # the boundary data give O(U0).
    f = solve(0.2, [2.0], dt=0.05, radius=2.0)
    assert radial_error_l2(f, 0, steady(2.0)) < 2e-4 * U0


def test_elastic_limit_relaxes_to_the_linear_profile_exactly():
    # lam = inf: xi dU/dt = G (Lap U + grad div U), steady state U0 x / R,
    # which P2 represents exactly; slowest decay rate 2 G c_1^2 / xi = 59, so
    # at t = 1 only rounding is left (measured 5e-15 U0).
    f = solve(0.2, [1.0], dt=0.02, relaxation_time=np.inf)
    assert np.max(np.abs(f.U[0] - U0 * f.nodes / R)) < 1e-12 * U0


def test_bdf2_time_error_is_second_order():
    # Same mesh for all runs, so only the time error is measured; BDF2's error
    # is mesh-independent here (identical on mesh_size 0.1 and 0.2 to 3
    # digits), so a coarse mesh suffices.  Reference dt 16 times below the
    # smallest: its own error is 1/256 of the smallest one measured.
    kw = dict(mesh_size=0.2, t_out=[0.1])
    ref = solve(dt=6.25e-4 / 16, **kw).U[0]
    dts = np.array([2.5e-3, 1.25e-3, 6.25e-4])
    errors = np.array([np.max(np.abs(solve(dt=dt, **kw).U[0] - ref)) for dt in dts]) / U0
    # Measured local orders 2.11, 2.06 (the non-smooth start's O(dt^2 / t^2)
    # terms are still visible at dt = 2.5e-3); 2 +- 0.2 as specified.
    assert fit_order(dts, errors) == pytest.approx(2.0, abs=0.2)
    # Measured 1.0e-6 U0 at dt = 6.25e-4.
    assert errors[-1] < 2e-6


def test_p2_space_error_against_series_is_third_order():
    # dt = 1.25e-4: time error ~ 3e-8 U0 (BDF2 constant measured above), below
    # 2 % of the finest spatial error (2.3e-6 U0).
    sizes = [0.4, 0.2, 0.1, 0.05]
    exact = series(0.1)
    errors = np.array([radial_error_l2(solve(h, [0.1], dt=1.25e-4), 0, exact)
                       for h in sizes]) / U0
    h = np.array([mean_edge(mesh(s)) for s in sizes])
    # P2 in L2: order 3.  The unstructured meshes are not exact refinements
    # and "h" is a choice (fit against the mean edge: measured 3.17; against
    # the nominal mesh_size: 2.95), hence a +-0.4 band.
    assert 2.6 < fit_order(h, errors) < 3.4
    # Measured 2.3e-6 U0 at mesh_size 0.05.
    assert errors[-1] < 4e-6


def test_project_accuracy_target_at_t_0_1_is_met():
    # The project's acceptance target: L2 error / U0 <= 1e-5 at t = 0.1.
    # mesh_size 0.06, dt 1e-3 measured 4.3e-6 (space ~3.9e-6, time ~0.4e-6).
    # Its wall time is a benchmark, not asserted here.
    f = solve_expansion(disk_mesh(R, 0.06), xi=XI, relaxation_time=LAM, shear_modulus=G,
                        u0=U0, t_out=np.array([0.1]), dt=1e-3)
    assert radial_error_l2(f, 0, series(0.1)) / U0 <= 1e-5
