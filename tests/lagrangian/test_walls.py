"""Wall repulsion (Eq. 60): range, linearity, direction, continuity; the crossing failure."""

from __future__ import annotations

import numpy as np
import pytest

from comparisons.geometry import ChannelGeometry
from lagrangian.diagnostics import NumericalFailure
from lagrangian.walls import (
    DEFAULT_CAUSE,
    check_inside,
    repulsion_density,
    repulsion_forces,
    repulsion_stiffness,
)

K_REP, DELTA_W = 19_000.0, 0.05  # Table 1 (19 kPa read as pN/µm³, see lagrangian.walls), µm
CHANNEL = ChannelGeometry()  # narrow section 0 <= x <= 51, |y| < 6.3


def density_at(points: np.ndarray) -> np.ndarray:
    d, m = CHANNEL.wall_distance(points)
    return repulsion_density(d, m, K_REP, DELTA_W)


def test_zero_at_and_beyond_the_range():
    d = np.array([DELTA_W, 1.0001 * DELTA_W, 0.3, 5.0, 100.0])
    m = np.tile([0.0, 1.0], (5, 1))
    # Exactly zero, not merely small: nodes away from the walls must feel nothing.
    np.testing.assert_array_equal(repulsion_density(d, m, K_REP, DELTA_W), 0.0)


def test_linear_in_the_penetration_of_the_layer():
    d = np.linspace(0.0, DELTA_W, 11)[:-1]
    m = np.tile([0.6, 0.8], (10, 1))
    f = repulsion_density(d, m, K_REP, DELTA_W)
    # Closed form k (δ_w - d) along m; round-off only.
    np.testing.assert_allclose(f, (K_REP * (DELTA_W - d))[:, None] * m, rtol=1e-13, atol=1e-12)


def test_continuous_at_the_edge_of_the_layer():
    eps = np.array([1e-3, 1e-6, 1e-9]) * DELTA_W
    d = DELTA_W - eps
    f = repulsion_density(d, np.tile([1.0, 0.0], (3, 1)), K_REP, DELTA_W)
    # |f| = k ε -> 0 as ε -> 0: no jump at d = δ_w.  1e-6 relative: forming δ_w - d for
    # ε = 1e-9 δ_w cancels about 9 digits, leaving a relative error ~ 2e-16 / 1e-9 = 2e-7.
    np.testing.assert_allclose(np.linalg.norm(f, axis=1), K_REP * eps, rtol=1e-6)


@pytest.mark.parametrize(
    "point, away",
    [
        ((20.0, -6.3 + 0.02), (0.0, 1.0)),    # bottom wall of the narrow section: up
        ((20.0, 6.3 - 0.02), (0.0, -1.0)),    # top wall of the narrow section: down
        ((-0.02, 12.0), (-1.0, 0.0)),         # upstream step face: back upstream
        ((51.03, -15.0), (1.0, 0.0)),         # downstream step face: downstream
        ((-10.0, -22.0 + 0.01), (0.0, 1.0)),  # bottom wall of the wide inlet section
        ((-0.02, 6.28), (-np.sqrt(0.5), -np.sqrt(0.5))),  # at the corner: straight away from it
    ],
)
def test_pushes_straight_away_from_the_nearest_wall(point, away):
    p = np.array([point])
    d, _ = CHANNEL.wall_distance(p)
    f = density_at(p)[0]
    # Direction and magnitude are closed-form for these points; 1e-9 covers the
    # round-off of the geometry's projection on segments of length ~50 µm.
    np.testing.assert_allclose(f / np.linalg.norm(f), away, atol=1e-9)
    assert np.linalg.norm(f) == pytest.approx(K_REP * (DELTA_W - d[0]), rel=1e-9)


def test_force_is_minus_the_gradient_of_the_layer_energy():
    """With fixed node lengths, F = -∇ Σ k/2 (δ_w - d)² Δs: the repulsion is conservative."""
    rng = np.random.default_rng(3)
    # Points inside the layer near the bottom wall, a step face and a corner.
    points = np.array([[20.0, -6.27], [-0.03, 10.0], [-0.015, 6.28], [51.02, 6.32], [30.0, 6.27]])
    points += rng.uniform(-5e-3, 5e-3, points.shape)
    lengths = rng.uniform(1.0, 3.0, len(points))
    d, m = CHANNEL.wall_distance(points)
    assert np.all(d < DELTA_W) and CHANNEL.contains(points).all()
    F = repulsion_forces(d, m, lengths, K_REP, DELTA_W)

    def energy(p):
        return np.sum(0.5 * K_REP * np.maximum(DELTA_W - CHANNEL.wall_distance(p)[0], 0.0) ** 2 * lengths)

    h = 1e-7
    grad = np.zeros_like(points)
    for i in range(len(points)):
        for c in range(2):
            dp = np.zeros_like(points)
            dp[i, c] = h
            grad[i, c] = (energy(points + dp) - energy(points - dp)) / (2 * h)
    # The energy is quadratic in d and d is smooth here (away from the corner's
    # bisector), so the error is round-off, eps * E / h ~ 1e-6 on forces ~ 1e3.
    np.testing.assert_allclose(F, -grad, atol=1e-4)


def test_stiffness_is_minus_the_derivative_of_the_nodal_force_at_a_flat_wall():
    # Inside the layer at the bottom wall, on a step face, and one node outside it.
    points = np.array([[20.0, -6.28], [-0.03, 12.0], [30.0, -6.2]])
    lengths = np.array([2.0, 1.5, 2.5])
    d, m = CHANNEL.wall_distance(points)
    K = repulsion_stiffness(d, m, lengths, K_REP, DELTA_W)
    h = 1e-7
    for j in range(len(points)):
        for c in range(2):
            dp = np.zeros_like(points)
            dp[j, c] = h
            plus = repulsion_forces(*CHANNEL.wall_distance(points + dp), lengths, K_REP, DELTA_W)[j]
            minus = repulsion_forces(*CHANNEL.wall_distance(points - dp), lengths, K_REP, DELTA_W)[j]
            # Linear in X at a flat wall: central differences are exact up to round-off,
            # eps |F| / h ~ 1e-6 on entries ~ 4e4.
            np.testing.assert_allclose(-(plus - minus) / (2 * h), K[j][:, c], atol=1e-3)
    np.testing.assert_array_equal(K[2], 0.0)  # outside the layer: no stiffness
    np.testing.assert_allclose(K[0], K_REP * 2.0 * np.array([[0.0, 0.0], [0.0, 1.0]]), rtol=1e-12)


def test_nodal_force_is_density_times_membrane_length():
    d = np.array([0.01, 0.04, 0.2])
    m = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0]])
    lengths = np.array([2.0, 0.5, 3.0])
    # Exact products.
    np.testing.assert_allclose(repulsion_forces(d, m, lengths, K_REP, DELTA_W),
                               repulsion_density(d, m, K_REP, DELTA_W) * lengths[:, None], rtol=1e-15)


def test_invalid_input_is_refused():
    with pytest.raises(ValueError, match="delta_w"):
        repulsion_density(np.ones(2), np.ones((2, 2)), K_REP, 0.0)
    with pytest.raises(ValueError, match="shape"):
        repulsion_density(np.ones(2), np.ones((3, 2)), K_REP, DELTA_W)
    with pytest.raises(ValueError, match="lengths"):
        repulsion_forces(np.ones(2), np.ones((2, 2)), np.ones(3), K_REP, DELTA_W)
    with pytest.raises(ValueError, match="lengths"):
        repulsion_stiffness(np.ones(2), np.ones((2, 2)), np.ones(3), K_REP, DELTA_W)


def test_no_failure_while_every_node_is_inside():
    X = np.array([[20.0, 0.0], [20.0, 6.29], [-5.0, 21.9]])
    check_inside(1.0, X, CHANNEL.contains(X))  # must not raise


def test_a_node_through_a_wall_stops_the_run_with_time_node_place_and_cause():
    X = np.array([[20.0, 0.0], [20.0, 6.2], [25.0, 6.31], [26.0, 6.4]])
    inside = CHANNEL.contains(X)
    d, _ = CHANNEL.wall_distance(X)
    with pytest.raises(NumericalFailure) as failure:
        check_inside(12.5, X, inside, nodes=np.array([40, 41, 42, 43]), distance=d)
    message = str(failure.value)
    assert "t = 12.5 s" in message
    assert "membrane node 2 (mesh node 42)" in message
    assert "(25, 6.31)" in message
    assert "0.01 µm beyond the wall" in message
    assert "2 of 4 membrane nodes outside" in message
    assert "likely cause: " + DEFAULT_CAUSE in message
    assert "step is too large" in message and "δ_w is below the resolution" in message


def test_a_node_exactly_on_the_wall_counts_as_crossed():
    X = np.array([[10.0, -6.3]])
    d, m = CHANNEL.wall_distance(X)
    # On the wall the direction is undefined and the force vanishes, so only the check can stop it.
    np.testing.assert_array_equal(repulsion_density(d, m, K_REP, DELTA_W), 0.0)
    with pytest.raises(NumericalFailure, match="membrane node 0 at"):
        check_inside(0.0, X, CHANNEL.contains(X), likely_cause="test")


def test_a_corner_between_two_membrane_nodes_is_caught_as_a_pierced_membrane():
    from lagrangian.walls import check_not_pierced

    # A square membrane with 2 µm sides around the corner (0, 6.3): both nearby nodes are in the fluid.
    X = np.array([[-1.0, 5.0], [1.0, 5.0], [1.0, 7.0], [-1.0, 7.0]])
    corner = np.array([[0.0, 6.3]])
    with pytest.raises(NumericalFailure, match=r"wall pierced the membrane at t = 2 s: the wall point \(0, "
                                               r"6.3\) µm is 0.7 µm inside the cell \(allowed 0\), between membrane nodes 2 and 3"):
        check_not_pierced(2.0, X, corner, likely_cause="test")
    check_not_pierced(2.0, X + np.array([-3.0, 0.0]), corner)  # the corner outside: nothing raised


def test_a_chord_over_a_rounded_corner_is_within_its_sagitta():
    from lagrangian.walls import check_not_pierced, chord_sagitta

    # A chord of length 2 with both ends on a circle of radius 2 cuts 2 - √3 into it.
    assert chord_sagitta(2.0, 2.0) == pytest.approx(2.0 - np.sqrt(3.0), rel=1e-14)
    assert chord_sagitta(5.0, 2.0) == 2.0  # longer than the diameter: the whole radius
    theta = np.linspace(0.0, 2.0 * np.pi, 33)[:-1]
    arc = 2.0 * np.column_stack([np.cos(theta), np.sin(theta)])  # the wall's rounded vertices
    # A membrane whose chord x = 1.8 cuts 0.2 µm into the arc's tip (2, 0): within the sagitta, allowed.
    membrane_nodes = np.array([[2.0, -1.0], [2.0, 1.0], [5.0, 1.0], [5.0, -1.0]])
    check_not_pierced(0.0, membrane_nodes - np.array([0.2, 0.0]), arc, corner_radius=2.0)
    with pytest.raises(NumericalFailure, match=r"0.2 µm inside the cell \(allowed 0.1\)"):
        check_not_pierced(0.0, membrane_nodes - np.array([0.2, 0.0]), arc, tolerance=0.1)
