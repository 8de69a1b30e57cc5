"""The stepped channel's geometry: outline, walls, inside test and wall distance."""

import numpy as np
import pytest

from comparisons.geometry import INLET, OUTLET, WALL, ChannelGeometry

G = ChannelGeometry()


def _area(vertices):
    x, y = vertices.T
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


def test_outline_is_counter_clockwise_with_the_expected_area():
    vertices, kinds = G.outline()
    expected = 44 * (44 + 44) + 12.6 * 51  # two wide sections and the narrow one, µm²
    assert _area(vertices) == pytest.approx(expected, rel=1e-14)
    assert kinds.count(INLET) == kinds.count(OUTLET) == 1 and kinds.count(WALL) == 10


def test_straight_channel_is_a_rectangle():
    vertices, kinds = ChannelGeometry(narrow_width=44.0).outline()
    assert len(vertices) == 4 and kinds == [WALL, OUTLET, WALL, INLET]
    assert ChannelGeometry(narrow_width=44.0).reentrant_corners().shape == (0, 2)


def test_a_narrow_section_wider_than_the_channel_is_refused():
    with pytest.raises(ValueError, match="narrow_width = 50.0 is wider than the channel height = 44.0"):
        ChannelGeometry(narrow_width=50.0)


def test_inside_points_and_their_wall_distances():
    points = np.array([[-22.0, 0.0], [25.5, 6.0], [25.5, 7.0], [-1.0, 10.0], [100.0, 0.0]])
    assert G.contains(points).tolist() == [True, True, False, True, False]
    distance, direction = G.wall_distance(points[:4])
    # Nearest walls: y = ±22 (22 away), the narrow wall y = 6.3 (0.3 below), the same wall
    # from outside (0.7 above), the step face x = 0 (1 to its left).
    np.testing.assert_allclose(distance, [22.0, 0.3, 0.7, 1.0], atol=1e-12)
    np.testing.assert_allclose(direction[1], [0.0, -1.0])  # from the wall toward the point
    np.testing.assert_allclose(direction[3], [-1.0, 0.0])


def test_margin_excludes_points_near_walls():
    assert not G.contains(np.array([[25.5, 6.0]]), margin=0.5)[0]
    assert G.contains(np.array([[25.5, 5.0]]), margin=0.5)[0]
