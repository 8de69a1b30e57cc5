"""The compiled network-rate kernel against the vectorised numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from comparisons import meshing
from lagrangian.elasticity import LAWS, CompressibleNeoHookean, ForceKernel, StandardNeoHookean
from lagrangian.rates import NetworkRates
from lagrangian.relaxation import RELAXATIONS


@pytest.fixture(scope="module")
def disk():
    mesh = meshing.disk(1.0, 0.3)
    return mesh, ForceKernel(mesh.triangles, mesh.n_nodes)


def _law(name):
    cls = LAWS[name]
    return cls(1.3, 2.1) if cls in (CompressibleNeoHookean, StandardNeoHookean) else cls(1.3)


def _deformed(points, seed=0):
    rng = np.random.default_rng(seed)
    s = points + 2e-3 * rng.standard_normal(points.shape)
    X = points @ np.array([[1.02, 0.01], [-0.005, 0.99]]).T + 2e-3 * rng.standard_normal(points.shape)
    return X, s


@pytest.mark.parametrize("relaxation", list(RELAXATIONS))
@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("relaxation_time", [0.05, math.inf])
def test_compiled_rates_equal_the_numpy_reference(disk, name, relaxation_time, relaxation):
    mesh, kernel = disk
    X, s = _deformed(mesh.points)
    law = _law(name)
    compiled = NetworkRates(kernel, law, relaxation_time, "numba", relaxation=relaxation)
    reference = NetworkRates(kernel, law, relaxation_time, "numpy", relaxation=relaxation)
    s = compiled.relaxation.initial(s)  # the reference of each strategy, from perturbed positions
    force, rate, bad = compiled(X, s)
    force_ref, rate_ref, bad_ref = reference(X, s)
    # Same arithmetic in another order: round-off of a sum over <= 8 triangles, relative to the largest value.
    np.testing.assert_allclose(force, force_ref, rtol=0, atol=1e-13 * np.abs(force_ref).max())
    np.testing.assert_allclose(rate, rate_ref, rtol=0, atol=1e-13 * max(np.abs(rate_ref).max(), 1.0))
    assert bad == bad_ref == -1
    if math.isinf(relaxation_time):
        assert np.all(rate == 0.0)


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_metric_that_is_not_positive_definite_is_flagged(disk, backend):
    # ucm's reference is H = (S^T S)^{-1}; an indefinite H has no real factor S.
    mesh, kernel = disk
    rates = NetworkRates(kernel, _law("j-scaled"), 0.05, backend, relaxation="ucm")
    H = rates.relaxation.initial(mesh.points)
    H[4] = np.diag([1.0, -1.0])
    with np.errstate(invalid="ignore"):
        _, _, bad = rates(mesh.points, H)
    assert bad == 4


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_an_inverted_triangle_is_flagged(disk, backend):
    mesh, kernel = disk
    X = mesh.points.copy()
    i, j, k = mesh.triangles[5]
    X[i] = X[j] + X[k] - X[i]  # reflect vertex i through the opposite edge's midpoint
    _, _, bad = NetworkRates(kernel, _law("j-scaled"), 0.05, backend)(X, mesh.points)
    assert bad >= 0 and i in mesh.triangles[bad]


@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_a_non_finite_position_is_flagged(disk, backend):
    mesh, kernel = disk
    X = mesh.points.copy()
    X[mesh.triangles[7, 0]] = np.nan
    with np.errstate(invalid="ignore"):
        _, _, bad = NetworkRates(kernel, _law("j-scaled"), 0.05, backend)(X, mesh.points)
    assert bad >= 0 and mesh.triangles[7, 0] in mesh.triangles[bad]


def test_an_unknown_backend_is_refused(disk):
    with pytest.raises(ValueError, match="unknown backend"):
        NetworkRates(disk[1], _law("j-scaled"), 0.05, "fortran")
