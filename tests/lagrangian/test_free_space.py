"""Free-space regularized Stokeslets with the channel's interface (lagrangian.free_space)."""

import numpy as np
import pytest

from lagrangian.free_space import FreeSpaceStokeslets
from lagrangian.stokeslets import velocity


@pytest.fixture
def cloud():
    rng = np.random.default_rng(3)
    X = rng.uniform(-5, 5, size=(12, 2))
    F = rng.normal(size=(12, 2))
    return X, F - F.mean(axis=0)   # forces summing to zero, as the cell's do


def test_velocity_at_forces_is_the_free_space_sum(cloud):
    X, F = cloud
    fluid = FreeSpaceStokeslets(0.4, 0.5)
    U, solution = fluid.velocity_at_forces(0.0, X, F)
    assert solution is None
    # Same kernel, same arithmetic: round-off only.
    np.testing.assert_allclose(U, velocity(X, X, F, 0.4, 0.5), rtol=1e-13, atol=1e-15)


def test_mobility_maps_forces_to_the_same_velocities(cloud):
    X, F = cloud
    fluid = FreeSpaceStokeslets(0.4, 0.5)
    U, _ = fluid.velocity_at_forces(0.0, X, F)
    # The matrix and the matrix-free sum differ in summation order only.
    np.testing.assert_allclose(fluid.mobility(X, single=True) @ F.ravel(), U.ravel(), rtol=1e-12, atol=1e-13)


def test_no_walls_and_no_pressure_drop():
    fluid = FreeSpaceStokeslets(0.4, 0.5)
    distance, direction = fluid.wall_distance(np.zeros((3, 2)))
    assert np.all(np.isinf(distance)) and not direction.any()
    assert fluid.contains(np.zeros((3, 2))).all()
    with pytest.raises(ValueError, match="no pressure drop"):
        fluid.velocity_at_forces(190.0, np.zeros((1, 2)), np.zeros((1, 2)))
    with pytest.raises(ValueError):
        FreeSpaceStokeslets(0.0, 0.5)
