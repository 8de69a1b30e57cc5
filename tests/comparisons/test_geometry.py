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


def test_rounded_corners_add_the_fluid_of_four_fillets():
    r = 2.0
    vertices, kinds = ChannelGeometry(corner_radius=r).outline()
    # Each fillet replaces an r x r square of solid by a quarter disk: the fluid gains
    # (1 - π/4) r² per corner; the polyline arc of ARC_SEGMENTS chords cuts a little of it back.
    from comparisons.geometry import ARC_SEGMENTS

    chord_loss = 0.5 * r**2 * (np.pi / 2 / ARC_SEGMENTS - np.sin(np.pi / 2 / ARC_SEGMENTS)) * ARC_SEGMENTS
    expected = 44 * 88 + 12.6 * 51 + 4 * ((1 - np.pi / 4) * r**2 + chord_loss)
    assert _area(vertices) == pytest.approx(expected, rel=1e-12)
    assert kinds.count(WALL) == 10 + 4 * ARC_SEGMENTS  # each corner vertex becomes ARC_SEGMENTS + 1
    assert len(vertices) == len(kinds)


def test_a_rounded_corner_moves_the_wall_inside_test_and_distance():
    g = ChannelGeometry(corner_radius=2.0)
    # (0.5, -6.5) is solid with a sharp corner and fluid beside the fillet (the arc there is at y = -6.98).
    point = np.array([[0.5, -6.5]])
    assert not G.contains(point)[0] and g.contains(point)[0]
    distance, _ = g.wall_distance(point)
    # Distance to the arc of centre (2, -8.3) and radius 2, to the chords' accuracy (sagitta 0.0096 µm).
    assert distance[0] == pytest.approx(np.hypot(1.5, 1.8) - 2.0, abs=0.01)


def test_a_corner_radius_larger_than_the_step_is_refused():
    with pytest.raises(ValueError, match="corner_radius = 20.0 must be at least 0 and below the step height 15.7"):
        ChannelGeometry(corner_radius=20.0)
