"""The node-level reference relaxation (Eq. 35) against the deformation relaxation (Eq. 22)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from comparisons import meshing
from lagrangian.elasticity import ForceKernel, deformation_gradient
from lagrangian.integrators import INTEGRATORS, integrate
from lagrangian.relaxation import AVERAGES, reference_rate

LAMBDA = 0.3


def _F(t: float) -> np.ndarray:
    """A homogeneous motion with stretch, shear and rotation, F(0) = I."""
    c, s = math.cos(0.4 * t), math.sin(0.4 * t)
    R = np.array([[c, -s], [s, c]])
    return R @ np.array([[1 + 0.3 * t, 0.5 * math.sin(2 * t)], [0.1 * t, 1 - 0.2 * t]])


def _dF(t: float, h: float = 1e-6) -> np.ndarray:
    return (_F(t + h) - _F(t - h)) / (2 * h)


@pytest.fixture(scope="module")
def mesh():
    return meshing.disk(1.0, 0.35)


@pytest.mark.parametrize("average", AVERAGES)
def test_node_relaxation_reproduces_eq22_under_homogeneous_deformation(mesh, average):
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    X0 = mesh.points
    t_end = 1.0

    def rhs(t, s):
        return reference_rate(X0 @ _F(t).T, s, kernel, LAMBDA, average)

    final = {}
    integrate(rhs, X0.copy(), np.array([0.0, t_end]), 1e-3, INTEGRATORS["rk4"],
              on_output=lambda t, s: final.update(s=s))
    A_nodes = deformation_gradient(X0 @ _F(t_end).T, final["s"], mesh.triangles)

    # Eq. 22 for a homogeneous field: dA/dt = (∇U) A + (I - A)/λ, with ∇U = F' F^{-1}.
    def eq22(t, a):
        A = a.reshape(2, 2)
        L = _dF(t) @ np.linalg.inv(_F(t))
        return (L @ A + (np.eye(2) - A) / LAMBDA).ravel()

    ref = solve_ivp(eq22, (0, t_end), np.eye(2).ravel(), method="DOP853", rtol=1e-12, atol=1e-14)
    A_exact = ref.y[:, -1].reshape(2, 2)
    # RK4 at dt = 1e-3 has error ~1e-12 here; the central difference in _dF ~1e-10:
    # 1e-8 leaves margin yet fails for any inconsistency of order dt or λ.
    np.testing.assert_allclose(A_nodes, np.broadcast_to(A_exact, A_nodes.shape), atol=1e-8)
    # The relaxation must have acted: A differs from the unrelaxed F by far more than the tolerance.
    assert np.abs(A_exact - _F(t_end)).max() > 0.1


def test_reference_is_at_rest_when_it_equals_the_current_configuration(mesh):
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    X = mesh.points @ _F(0.7).T
    np.testing.assert_array_equal(reference_rate(X, X.copy(), kernel, LAMBDA), 0.0)


def test_infinite_relaxation_time_freezes_the_reference(mesh):
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    X = mesh.points @ _F(0.7).T
    rate = reference_rate(X, mesh.points, kernel, math.inf)
    assert rate.shape == X.shape and not rate.any()


def test_rate_scales_inversely_with_relaxation_time(mesh):
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    X = mesh.points @ _F(0.7).T
    np.testing.assert_allclose(reference_rate(X, mesh.points, kernel, 0.1),
                               2 * reference_rate(X, mesh.points, kernel, 0.2), rtol=1e-13)


def test_averages_differ_under_inhomogeneous_deformation(mesh):
    """The node-level choice matters only when A varies between a node's triangles."""
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    s = mesh.points
    X = s + 0.2 * np.column_stack([s[:, 0] ** 2, np.sin(2 * s[:, 1])])
    inverse, direct = (reference_rate(X, s, kernel, 1.0, a) for a in AVERAGES)
    assert np.abs(inverse - direct).max() > 1e-4


def test_unknown_average_is_rejected(mesh):
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    with pytest.raises(ValueError, match="unknown average"):
        reference_rate(mesh.points, mesh.points, kernel, 1.0, "median")


# ------------------------------------------------------- per-triangle strategies (element, ucm)


def _motion(X0: np.ndarray, t: float) -> np.ndarray:
    """A smooth non-uniform motion: every triangle has its own velocity gradient."""
    x, y = X0[:, 0], X0[:, 1]
    return np.column_stack([x + 0.3 * t * y * y + 0.1 * math.sin(t) * x,
                            y + 0.2 * t * x * y - 0.15 * t * y])


def _motion_velocity(X0: np.ndarray, t: float) -> np.ndarray:
    """``d/dt`` of :func:`_motion`."""
    x, y = X0[:, 0], X0[:, 1]
    return np.column_stack([0.3 * y * y + 0.1 * math.cos(t) * x, 0.2 * x * y - 0.15 * y])


def _edges(X: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    from lagrangian.elasticity import edge_matrices

    return edge_matrices(X, triangles)


def _exact_per_triangle(mesh, law_rate, A0, t_end):
    """Integrate, for every triangle at once, an ODE in ``A`` driven by that triangle's own
    ``L_T = dE/dt E^{-1}`` (the piecewise-linear motion), to 1e-12.  The edges are linear in the
    nodes, so ``dE/dt`` is the edges of the nodes' velocities, exactly (a central difference's
    round-off, about 1e-10, made DOP853 take ten thousand steps at this tolerance)."""
    n = len(mesh.triangles)

    def rhs(t, a):
        E = _edges(_motion(mesh.points, t), mesh.triangles)
        dE = _edges(_motion_velocity(mesh.points, t), mesh.triangles)
        return law_rate(a.reshape(n, 2, 2), dE @ np.linalg.inv(E)).ravel()

    start = np.broadcast_to(A0, (n, 2, 2)).ravel()
    ref = solve_ivp(rhs, (0, t_end), start, method="DOP853", rtol=1e-12, atol=1e-14)
    return ref.y[:, -1].reshape(n, 2, 2)


def _run(mesh, name, X_of_t, t_end, dt=1e-3, relaxation_time=LAMBDA):
    from lagrangian.relaxation import RELAXATIONS

    relaxation = RELAXATIONS[name](ForceKernel(mesh.triangles, mesh.n_nodes))
    final = {}
    integrate(lambda t, r: relaxation.rate(X_of_t(t), r, relaxation_time), relaxation.initial(mesh.points),
              np.array([0.0, t_end]), dt, INTEGRATORS["rk4"], on_output=lambda t, r: final.update(r=r))
    return relaxation, final["r"]


def test_element_relaxation_is_eq22_on_every_triangle_of_a_non_uniform_motion():
    mesh = meshing.disk(1.0, 0.5)
    t_end = 1.0
    relaxation, S = _run(mesh, "element", lambda t: _motion(mesh.points, t), t_end)
    A = relaxation.deformation_gradient(_motion(mesh.points, t_end), S)
    exact = _exact_per_triangle(mesh, lambda A, L: L @ A + (np.eye(2) - A) / LAMBDA, np.eye(2), t_end)
    # Exact per triangle: only RK4's error at dt = 1e-3 (~1e-12) and the reference's
    # tolerance (1e-12) remain.  The node-level Eq. 35 misses by ~1e-2 here.
    np.testing.assert_allclose(A, exact, atol=1e-8)
    assert np.abs(exact - np.eye(2)).max() > 0.1  # a real, non-uniform deformation
    assert np.ptp(exact[:, 0, 1]) > 0.05


def test_ucm_relaxation_is_the_upper_convected_maxwell_model_on_every_triangle():
    mesh = meshing.disk(1.0, 0.5)
    t_end = 1.0
    relaxation, H = _run(mesh, "ucm", lambda t: _motion(mesh.points, t), t_end)
    A = relaxation.deformation_gradient(_motion(mesh.points, t_end), H)
    C = A @ np.swapaxes(A, 1, 2)
    # Eq. 17: dC/dt = L C + C L^T + (I - C)/λ, C(0) = I.
    exact = _exact_per_triangle(mesh, lambda C, L: L @ C + C @ np.swapaxes(L, 1, 2) + (np.eye(2) - C) / LAMBDA, np.eye(2), t_end)
    np.testing.assert_allclose(C, exact, atol=1e-8)  # same error budget as the element test


def test_the_force_of_ucm_does_not_depend_on_the_factor_of_its_metric():
    """Any S with S^T S = H^{-1} gives the same forces: S and R S (R a rotation) here."""
    from lagrangian.elasticity import LAWS, CompressibleNeoHookean, StandardNeoHookean, gradients_from_edges
    from lagrangian.relaxation import cholesky_factors

    mesh = meshing.disk(1.0, 0.4)
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    rng = np.random.default_rng(3)
    X = mesh.points @ np.array([[1.1, 0.2], [-0.1, 0.9]]).T + 0.01 * rng.standard_normal(mesh.points.shape)
    H = np.linalg.inv(np.swapaxes(S0 := _edges(mesh.points + 0.02 * rng.standard_normal(mesh.points.shape),
                                                mesh.triangles), 1, 2) @ S0)
    S = cholesky_factors(H)
    np.testing.assert_allclose(np.swapaxes(S, 1, 2) @ S, np.linalg.inv(H), rtol=1e-12)
    angles = rng.uniform(-np.pi, np.pi, len(S))
    R = np.stack([np.stack([np.cos(angles), -np.sin(angles)], -1), np.stack([np.sin(angles), np.cos(angles)], -1)], 1)
    for name, cls in LAWS.items():
        law = cls(1.3, 2.1) if cls in (CompressibleNeoHookean, StandardNeoHookean) else cls(1.3)
        f = kernel.force_density_from(X, *gradients_from_edges(S), law)
        f_rotated = kernel.force_density_from(X, *gradients_from_edges(R @ S), law)
        # Isotropy: P(A R^T) = P(A) R^T and grad N' = R grad N; round-off only.
        np.testing.assert_allclose(f_rotated, f, rtol=0, atol=1e-11 * np.abs(f).max(), err_msg=name)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), travel=st.floats(-100.0, 100.0), turns=st.floats(-3.0, 3.0),
       direction=st.floats(-np.pi, np.pi))
def test_per_triangle_relaxations_do_not_depend_on_where_the_network_is(seed, travel, turns, direction):
    """A deformed network held in shape while it moves rigidly (up to 100 µm, any rotation)
    ends in the same state as the one held still: element under translation (it is not
    objective), ucm under translation and rotation.  The node-level Eq. 35 does not
    (module doc; measured in the report's frame-independence section)."""
    mesh = meshing.disk(8.0, 4.0)
    rng = np.random.default_rng(seed)
    X_def = mesh.points @ (np.eye(2) + 0.2 * rng.uniform(-1, 1, (2, 2))).T
    X_def = X_def + 0.3 * rng.uniform(-1, 1, X_def.shape)
    t_end, lam = 1.0, 2.0  # a third of the strain relaxes: the end state is still deformed
    shift = travel * np.array([math.cos(direction), math.sin(direction)])

    def rotation(t):
        c, s = math.cos(turns * t), math.sin(turns * t)
        return np.array([[c, -s], [s, c]])

    still = {name: _run(mesh, name, lambda t: X_def, t_end, 0.05, lam) for name in ("element", "ucm")}
    moves = {"element": lambda t: X_def + t * shift,
             "ucm": lambda t: X_def @ rotation(t).T + t * shift}
    for name, X_of_t in moves.items():
        relaxation, reference = _run(mesh, name, X_of_t, t_end, 0.05, lam)
        A = relaxation.deformation_gradient(X_of_t(t_end), reference)
        A_still = still[name][0].deformation_gradient(X_def, still[name][1])
        if name == "element":
            measured, expected = A, A_still
        else:  # the right Cauchy-Green tensor A^T A is what a rigid motion cannot change
            measured, expected = np.swapaxes(A, 1, 2) @ A, np.swapaxes(A_still, 1, 2) @ A_still
        # The rates see only E^{-1} E^{-T} (ucm) or E (element), unchanged by the motion up to
        # the round-off of subtracting positions ~100 µm apart: ~1e-14 relative.
        np.testing.assert_allclose(measured, expected, rtol=0, atol=1e-10 * np.abs(expected).max(), err_msg=name)
        assert np.abs(expected - np.eye(2)).max() > 1e-2  # the state is deformed, the test can fail
