"""The frames' derived fields: the reference shape drawn over the network (comparisons.frames)."""

import numpy as np
import pytest
import scipy.sparse as sp

from comparisons import meshing
from comparisons.frames import fitted_positions, reference_shape
from lagrangian.elasticity import ForceKernel, edge_matrices
from lagrangian.relaxation import RELAXATIONS


def _turn(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


@pytest.mark.parametrize("name", sorted(RELAXATIONS))
def test_a_stretched_turned_and_moved_network_has_its_rest_mesh_as_reference_shape_on_its_centroid(name):
    mesh = meshing.disk(8.0, 2.3)
    P = mesh.points
    relaxation = RELAXATIONS[name](ForceKernel(mesh.triangles, mesh.n_nodes))
    R = _turn(0.7)
    # A uniform stretch, a turn and a translation of the network at rest at P.
    X = 1.3 * P @ R.T + np.array([30.0, 2.0])
    shape = reference_shape(X, relaxation.initial(P), relaxation)
    # node and element: the reference itself (P, or its edges, in the fixed frame), moved onto the cell;
    # ucm, whose metric has no orientation: each triangle at rest, turned as it is now.
    rest = P @ R.T if name == "ucm" else P
    expected = rest - rest.mean(axis=0) + X.mean(axis=0)
    # Round-off of an eigen-decomposition and of a sparse solve on coordinates of size 30.
    np.testing.assert_allclose(shape, expected, atol=1e-10)


def test_edges_that_do_not_fit_together_give_the_least_squares_mesh():
    mesh = meshing.disk(8.0, 2.3)
    triangles = mesh.triangles
    edges = edge_matrices(mesh.points, triangles)
    edges = edges * (1.0 + 0.1 * np.sin(np.arange(len(triangles))))[:, None, None]  # incompatible
    P = fitted_positions(edges, triangles, mesh.n_nodes)
    # The normal equations of min |G P - e|: the residual is orthogonal to every node's column.
    n_tri = len(triangles)
    rows = np.repeat(np.arange(2 * n_tri), 2)
    cols = np.column_stack([triangles[:, 1], triangles[:, 0], triangles[:, 2], triangles[:, 0]]).ravel()
    G = sp.csr_matrix((np.tile([1.0, -1.0], 2 * n_tri), (rows, cols)), shape=(2 * n_tri, mesh.n_nodes))
    residual = G @ P - np.swapaxes(edges, -1, -2).reshape(2 * n_tri, 2)
    assert np.abs(residual).max() > 1e-2  # the edges really do not fit
    # A direct solve of the normal equations: round-off of edges of size 2.
    np.testing.assert_allclose(G.T @ residual, 0.0, atol=1e-9)
    np.testing.assert_allclose(P.mean(axis=0), 0.0, atol=1e-12)


def test_triangles_turned_at_random_are_fitted_back_into_their_mesh_when_their_turn_is_free():
    mesh = meshing.disk(8.0, 2.3)
    edges = edge_matrices(mesh.points, mesh.triangles)
    angles = np.random.default_rng(20261224).uniform(-0.5, 0.5, len(mesh.triangles))
    turned = np.stack([_turn(a) for a in angles]) @ edges
    P = fitted_positions(turned, mesh.triangles, mesh.n_nodes, turn=True)
    # The mesh comes back up to one rigid turn: every edge has its length again (to the
    # iteration's tolerance, 1e-10 of the mesh's 16 µm).
    for a, b in ((1, 0), (2, 0)):
        fitted = np.linalg.norm(P[mesh.triangles[:, a]] - P[mesh.triangles[:, b]], axis=1)
        exact = np.linalg.norm(mesh.points[mesh.triangles[:, a]] - mesh.points[mesh.triangles[:, b]], axis=1)
        np.testing.assert_allclose(fitted, exact, rtol=1e-7)
    # Without the turn free the same edges do not fit together.
    stiff = fitted_positions(turned, mesh.triangles, mesh.n_nodes)
    assert np.abs(np.linalg.norm(stiff[mesh.triangles[:, 1]] - stiff[mesh.triangles[:, 0]], axis=1)
                  - np.linalg.norm(edges[:, :, 0], axis=1)).max() > 0.1


def test_ucm_s_reference_edges_are_the_triangles_at_rest_turned_as_they_are_now():
    mesh = meshing.disk(8.0, 2.3)
    relaxation = RELAXATIONS["ucm"](ForceKernel(mesh.triangles, mesh.n_nodes))
    X = mesh.points @ np.diag([2.0, 0.5]).T @ _turn(0.3).T  # a stretch, then a turn
    edges, oriented = relaxation.reference_edges(X, relaxation.initial(mesh.points))
    assert not oriented
    expected = _turn(0.3) @ edge_matrices(mesh.points, mesh.triangles)
    # Round-off of an eigen-decomposition of A Aᵀ, of size 4.
    np.testing.assert_allclose(edges, expected, atol=1e-12)
