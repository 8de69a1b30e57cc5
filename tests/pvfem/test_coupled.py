"""The coupled (fluid + network) expansion reference (pvfem.coupled).

Exact solution: the fluid is at rest, u = 0, the network velocity is the
uncoupled one (pvfem.expansion, the Appendix-A series), and the pressure is
the potential of the drag, p = xi int_0^r U_r dr' + const.  Paper parameters
(Section 3.2): xi = 0.5, lam = 0.05, G = 1, U0 = 1e-2, R = 1; mu = 1.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import i0, iv, j0

from comparisons.convergence import fit_order
from pvfem.analytic import ExpansionSolution
from pvfem.coupled import (GRAD_DIV_RATIO, CoupledFields, pressure_error_l2,
                           solve_coupled_expansion)
from pvfem.expansion import ExpansionFields, disk_mesh, radial_error_l2, solve_expansion
from pvfem.forms import unit_load

XI, LAM, G, U0, R = 0.5, 0.05, 1.0, 1e-2, 1.0
T_OUT = np.round(np.arange(11) * 0.01, 12)      # the scene's outputs, 0 to 0.1
SERIES = ExpansionSolution(radius=R, xi=XI, relaxation_time=LAM, shear_modulus=G, u0=U0)


def drag_potential(t: float):
    """P(r) = xi int_0^r U_r(r', t) dr' of the series (Eq. A.17), term by term:
    int_0^r I1(a s) ds = (I0(a r) - 1) / a, int_0^r J1(c s) ds = (1 - J0(c r)) / c."""
    n = SERIES.n_terms(t)
    c = SERIES.wavenumbers(n)
    weights = SERIES.coefficients(n) * np.exp(-SERIES.decay_rates(n) * t)
    a = SERIES.alpha

    def P(r):
        r = np.asarray(r, dtype=float)
        steady = U0 * (i0(a * r) - 1.0) / (a * iv(1, a * R))
        transient = np.tensordot(1.0 - j0(np.multiply.outer(r, c)), weights / c, axes=1)
        return XI * (steady + transient)

    return P


@lru_cache(maxsize=None)
def mesh(mesh_size: float):
    return disk_mesh(R, mesh_size)


@lru_cache(maxsize=None)
def coupled(mesh_size: float, t_out: tuple = tuple(T_OUT), dt: float = 1e-3, *,
            relaxation_time: float = LAM, grad_div_ratio: float = GRAD_DIV_RATIO
            ) -> CoupledFields:
    return solve_coupled_expansion(
        mesh(mesh_size), xi=XI, relaxation_time=relaxation_time, shear_modulus=G, u0=U0,
        t_out=np.array(t_out), dt=dt, grad_div_ratio=grad_div_ratio)


@lru_cache(maxsize=None)
def plain(mesh_size: float, t_out: tuple = tuple(T_OUT), dt: float = 1e-3, *,
          relaxation_time: float = LAM) -> ExpansionFields:
    return solve_expansion(mesh(mesh_size), xi=XI, relaxation_time=relaxation_time,
                           shear_modulus=G, u0=U0, t_out=np.array(t_out), dt=dt)


def network_difference(f: CoupledFields, g: ExpansionFields) -> np.ndarray:
    """max over nodes |U_coupled - U_plain| / max |U_plain|, per output t > 0."""
    return (np.abs(f.network.U[1:] - g.U[1:]).max(axis=(1, 2))
            / np.abs(g.U[1:]).max(axis=(1, 2)))


def max_fluid_speed(f: CoupledFields) -> float:
    return float(np.linalg.norm(f.u, axis=-1).max())


def relative_pressure_error(f: CoupledFields, k: int, P) -> float:
    """pressure_error_l2 relative to the RMS of P itself (best constant
    removed from both), the latter computed as the error of a zero pressure."""
    at_rest = CoupledFields(f.network, f.u, np.zeros_like(f.p), f.pressure_basis, f.n_dofs,
                            f.grad_div)
    return pressure_error_l2(f, k, P) / pressure_error_l2(at_rest, k, P)


def mean_edge(m) -> float:
    p = m.doflocs
    return float(np.linalg.norm(p[:, m.facets[1]] - p[:, m.facets[0]], axis=0).mean())


# ---------------------------------------------------------------------------
# The reference pressure itself


def test_reference_pressure_is_xi_times_the_integral_of_the_series():
    # Closed-form antiderivative against adaptive quadrature of the series:
    # both are accurate to ~1e-13 relative; 1e-10 leaves room, while a wrong
    # antiderivative (sign, 1/c, the -1 of I0) is off by O(1).
    P = drag_potential(0.1)
    r = np.linspace(0.0, R, 6)
    by_quadrature = [XI * quad(lambda s: SERIES.velocity(np.array([s]), 0.1)[0], 0.0, x,
                               epsabs=0.0, epsrel=1e-13)[0] for x in r]
    np.testing.assert_allclose(P(r), by_quadrature, rtol=1e-10, atol=1e-16)


# ---------------------------------------------------------------------------
# Boundary data, layout, arguments


def test_layout_boundary_values_and_zero_mean_pressure():
    f = coupled(0.2)
    m = mesh(0.2)
    on_circle = m.dofs.get_facet_dofs(m.boundary_facets()).flatten()
    x = f.network.nodes[on_circle]
    n_nodes = m.doflocs.shape[1]
    n_vertices = m.t.max() + 1
    assert f.network.U.shape == f.u.shape == (len(T_OUT), n_nodes, 2)
    assert f.p.shape == (len(T_OUT), n_vertices)
    assert f.n_dofs == 4 * n_nodes + n_vertices and f.network.n_steps == 100
    # The pressure nodes are the mesh vertices, the first P2 nodes.
    np.testing.assert_array_equal(f.vertices, m.doflocs[:, :n_vertices].T)
    # Dirichlet values are set exactly: U = U0 x / R (boundary nodes lie on
    # the circle to rounding), u = 0; everything is zero at t = 0.
    np.testing.assert_allclose(f.network.U[1:, on_circle], np.broadcast_to(U0 * x / R, (10, *x.shape)),
                               rtol=0, atol=1e-15)
    assert np.all(f.u[:, on_circle] == 0.0)
    assert np.all(f.network.U[0] == 0.0) and np.all(f.u[0] == 0.0) and np.all(f.p[0] == 0.0)
    # Zero mean to rounding (pressure ~ 1e-3, sums of ~100 terms).
    means = f.p @ unit_load.assemble(f.pressure_basis)
    assert np.max(np.abs(means)) < 1e-17
    assert f.grad_div == GRAD_DIV_RATIO * 1.0


def test_invalid_arguments_are_refused():
    with pytest.raises(ValueError):     # output time off the step grid
        coupled(0.4, (0.015, 0.1), 1e-2)
    with pytest.raises(ValueError):
        solve_coupled_expansion(mesh(0.4), xi=XI, relaxation_time=LAM, shear_modulus=G,
                                u0=U0, t_out=np.array([0.1]), dt=1e-2, mu=0.0)
    with pytest.raises(ValueError):
        solve_coupled_expansion(mesh(0.4), xi=XI, relaxation_time=LAM, shear_modulus=G,
                                u0=U0, t_out=np.array([0.1]), dt=1e-2, grad_div_ratio=-1.0)


# ---------------------------------------------------------------------------
# Fluid at rest, network as without fluid


def test_coarse_mesh_network_velocity_equals_the_uncoupled_solver_and_fluid_is_at_rest():
    # Same mesh, same dt: the only difference is the spurious fluid velocity
    # fed back through the drag.  Measured on mesh_size 0.2: max |u| 1.7e-7
    # U0, network difference 7.1e-8 relative.  The issue's targets (1e-6 for
    # both) hold already on this coarse mesh, with a factor >= 6 to spare.
    f, g = coupled(0.2), plain(0.2)
    assert np.max(network_difference(f, g)) < 1e-6
    assert max_fluid_speed(f) < 1e-6 * U0


def test_plain_taylor_hood_needs_the_grad_div_term():
    # Without grad-div the P1 pressure cannot balance the drag of the P2
    # network: measured max |u| 6.9e-5 U0 on mesh_size 0.2 (3.0e-6 at the
    # default 0.07, above the 1e-6 target).  The default removes a factor
    # 400; asserting > 1e-5 and a factor > 100 fails if the gamma term is
    # lost or mis-scaled.
    without = max_fluid_speed(coupled(0.2, grad_div_ratio=0.0))
    assert without > 1e-5 * U0
    assert without > 100.0 * max_fluid_speed(coupled(0.2))


def test_spurious_velocity_scales_like_one_over_mu_and_stays_bounded_in_the_darcy_limit():
    # Plain Taylor-Hood on mesh_size 0.2, where the spurious velocity is
    # large enough to read.  For mu >> xi h^2 the fluid's own drag xi u is
    # negligible and u ~ xi / mu: measured 6.885e-5 and 6.890e-6 U0 for mu =
    # 1 and 10 (ratio 9.99; 9 to 11 allows the xi h^2 / mu correction).
    def speed(mu):
        return max_fluid_speed(solve_coupled_expansion(
            mesh(0.2), xi=XI, relaxation_time=LAM, shear_modulus=G, u0=U0,
            t_out=np.array([0.05, 0.1]), dt=1e-3, mu=mu, grad_div_ratio=0.0))
    assert 9.0 < speed(1.0) / speed(10.0) < 11.0
    # For mu -> 0 (Darcy) the drag on the fluid bounds u by the force's
    # non-gradient part, not 1 / mu: measured 0.11 U0 at mu = 1e-4 (0.16 at
    # 1e-8).  Without the xi u term the scheme blows up (measured > 1e10 U0
    # at mu = 1e-2).
    assert speed(1e-4) < 0.5 * U0


def test_default_setting_meets_the_issue_targets():
    # The issue's "done when" at the scene's default setting (mesh_size 0.07,
    # dt = 1e-3, outputs every 0.01 to 0.1).  Measured: network difference
    # 1.2e-9 relative (target 1e-6), max |u| 1.0e-8 U0 (target 1e-6 U0),
    # U_r_L2_rel 6.4e-6 at t = 0.1 (target 1e-5, the project's acceptance
    # value).  Its wall time (~2.5 s solve) is a benchmark, not asserted.
    f, g = coupled(0.07), plain(0.07)
    assert np.all(network_difference(f, g) < 1e-6)
    assert max_fluid_speed(f) < 1e-6 * U0
    error = radial_error_l2(f.network, len(T_OUT) - 1, lambda r: SERIES.velocity(r, 0.1))
    assert error / U0 <= 1e-5


# ---------------------------------------------------------------------------
# Pressure


def test_pressure_is_the_drag_potential_up_to_a_constant():
    # L2 over the disk, best constant removed, relative to the RMS of P
    # (itself zero-mean-shifted).  Measured 1.28e-2 at mesh_size 0.2: the
    # P1 interpolation error of P (second order, next test); 2e-2 leaves
    # room for another mesh of that size.  A missing xi or a wrong sign of
    # the drag is an O(1) error.
    assert relative_pressure_error(coupled(0.2), len(T_OUT) - 1, drag_potential(0.1)) < 2e-2


def test_pressure_error_is_second_order():
    # P1 pressure of Taylor-Hood: O(h^2) in L2.  dt = 1e-3 (time error of U
    # ~1e-7 relative, invisible here: dt = 1.25e-4 gives the same three
    # digits).  Measured local orders against the mean edge 2.19, 2.11 for
    # mesh_size 0.4, 0.2, 0.1; the meshes are not nested refinements, hence
    # a +-0.3 band.  Measured 3.3e-3 of the RMS of P at 0.1.
    sizes = [0.4, 0.2, 0.1]
    P = drag_potential(0.1)
    errors = np.array([pressure_error_l2(coupled(s, (0.1,)), 0, P) for s in sizes])
    h = np.array([mean_edge(mesh(s)) for s in sizes])
    assert 1.7 < fit_order(h, errors) < 2.3
    assert errors[-1] < 5e-6        # RMS of P is 5.5e-4: 0.9 % of it


# ---------------------------------------------------------------------------
# Elastic limit


def test_elastic_limit_runs_and_relaxes_to_the_linear_profile_at_rest():
    # lam = inf: the network tends to U0 x / R (slowest rate 2 G c_1^2 / xi =
    # 59, so at t = 1 only rounding is left: measured 1e-14 U0), the fluid
    # stays at rest (measured 3e-8 U0 over both outputs), and the pressure
    # tends to xi U0 r^2 / (2 R), which P1 represents only to O(h^2):
    # measured 0.85 % of its RMS on mesh_size 0.2.
    t_out = (0.1, 1.0)
    f = coupled(0.2, t_out, 0.02, relaxation_time=np.inf)
    g = plain(0.2, t_out, 0.02, relaxation_time=np.inf)
    assert np.max(np.abs(f.network.U[1] - U0 * f.network.nodes / R)) < 1e-12 * U0
    assert np.max(network_difference(f, g)) < 1e-6
    assert max_fluid_speed(f) < 1e-6 * U0
    assert relative_pressure_error(f, 1, lambda r: XI * U0 * r ** 2 / (2.0 * R)) < 2e-2
