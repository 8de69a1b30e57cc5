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
