"""The network's Jacobian at rest, used by the linearly implicit integrators."""

from __future__ import annotations

import numpy as np
import pytest

from comparisons import meshing
from lagrangian.elasticity import ForceKernel, IncompressibleNeoHookean, JScaledNeoHookean
from lagrangian.rates import NetworkRates


@pytest.mark.parametrize("law", [JScaledNeoHookean(1.0), IncompressibleNeoHookean(0.7)])
def test_jacobian_at_rest_equals_finite_differences_of_the_rates(law):
    mesh = meshing.disk(1.0, 0.35)
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    xi, relaxation_time = 0.5, 0.05
    rates = NetworkRates(kernel, law, relaxation_time, "numpy")
    prescribed = np.zeros(mesh.n_nodes, dtype=bool)
    prescribed[mesh.boundary] = True

    def rhs(y):
        X, s = y.reshape(2, -1, 2)
        force, rate, _ = rates(X, s)
        U = force / xi
        U[prescribed] = 0.0  # a constant velocity: no dependence on the state
        return np.stack([U, rate]).ravel()

    y0 = np.stack([mesh.points, mesh.points]).ravel()
    h = 1e-6
    fd = np.empty((y0.size, y0.size))
    for c in range(y0.size):
        e = np.zeros_like(y0)
        e[c] = h
        fd[:, c] = (rhs(y0 + e) - rhs(y0 - e)) / (2 * h)
    W = rates.jacobian_at_rest(mesh.points, xi, prescribed).toarray()
    # Central differences: the rates are smooth, truncation ~h² and round-off
    # ~1e-16 |rhs| / h; both far below 1e-6 of the largest entry (~G/(ξ h_mesh²)).
    np.testing.assert_allclose(W, fd, rtol=0, atol=1e-6 * np.abs(W).max())
