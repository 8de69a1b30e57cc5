"""The explicit step limit: stability intervals, the lattice constant, and the mesh's true spectrum."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import eigsh

from comparisons import meshing
from lagrangian.elasticity import ForceKernel, IncompressibleNeoHookean, JScaledNeoHookean
from lagrangian.integrators import INTEGRATORS
from lagrangian.stability import lattice_kappa, predicted_dt_limit, real_stability_limit


@pytest.mark.parametrize("name, beta", [("euler", 2.0), ("midpoint", 2.0), ("rk4", 2.785293563405282)])
def test_real_stability_interval_of_each_explicit_scheme(name, beta):
    # Classical values: |1 + z| <= 1, |1 + z + z²/2| <= 1, and RK4's real root 2.7852935634...
    assert real_stability_limit(INTEGRATORS[name]) == pytest.approx(beta, rel=1e-9)


@pytest.mark.parametrize("name", ["rosenbrock-euler", "ros2"])
def test_linearly_implicit_schemes_have_no_step_limit(name):
    assert math.isinf(real_stability_limit(INTEGRATORS[name]))


def test_lattice_constant_of_the_j_scaled_law_is_32_over_3():
    # Closed form at the M point (module doc of lagrangian.stability); the grid contains it exactly.
    assert lattice_kappa(JScaledNeoHookean(2.5)) == pytest.approx(32.0 / 3.0, rel=1e-9)


def test_lattice_constant_of_a_vector_laplacian_is_6():
    # P = G A linearises to G H: the P1 Laplacian, whose lattice maximum 6/h² sits at the K point.
    assert lattice_kappa(IncompressibleNeoHookean(0.4)) == pytest.approx(6.0, rel=1e-9)


@pytest.mark.parametrize("mesh_size", [0.26, 0.13])
def test_predicted_limit_is_safe_and_within_1_5_of_the_true_spectral_limit(mesh_size):
    """The true limit of forward Euler, 2 / rho(W) for the interior block, against the prediction."""
    mesh = meshing.disk(1.0, mesh_size)
    kernel = ForceKernel(mesh.triangles, mesh.n_nodes)
    law, xi, relaxation_time = JScaledNeoHookean(1.0), 0.5, 0.05
    interior = np.ones(mesh.n_nodes, dtype=bool)
    interior[mesh.boundary] = False
    dofs = np.flatnonzero(np.repeat(interior, 2))
    scale = sp.diags(1.0 / np.sqrt(np.repeat(kernel.node_areas(mesh.points), 2)))
    symmetric = (scale @ -kernel.stiffness(mesh.points, law) @ scale).tocsr()[dofs][:, dofs]
    rho = eigsh(symmetric, k=1, which="LA")[0][0] / xi + 1.0 / relaxation_time
    true_limit = 2.0 / rho
    predicted = predicted_dt_limit(INTEGRATORS["euler"], law, xi, mesh.min_edge, relaxation_time)
    # Safe (the prediction does not exceed the true limit) and, as the issue asks, within a factor 1.5.
    assert predicted <= true_limit < 1.5 * predicted

