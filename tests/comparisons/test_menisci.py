"""The exact Laplace blocking pressure of a membrane-only body (comparisons.menisci)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq, minimize_scalar

from comparisons.menisci import Entrance, blocking_pressure, boundary, path, path_limits, shape

#: Table 1's body: a disk of radius 8 µm, γ = 400 and k = 1600 pN/µm.
AREA, REST = math.pi * 64.0, 2.0 * math.pi * 8.0
GAMMA, K = 400.0, 1600.0


def _sharp_corner_threshold(b: float, area: float, gamma: float) -> float:
    """Sharp corners, no stretch: both menisci are arcs through the corners (0, ±b), the front a
    minor cap of radius R_f ≥ b and the rear the major cap holding the rest of the area, so
    ΔP_c = max over R_f of γ(1/R_f − 1/R_r), with the caps' areas in closed form."""
    def minor(radius):
        return radius * radius * math.asin(b / radius) - b * math.sqrt(radius * radius - b * b)

    def major(radius):
        return math.pi * radius * radius - minor(radius)

    def pressure(front):
        rear = brentq(lambda radius: minor(front) + major(radius) - area, b, 100.0, xtol=1e-14)
        return gamma * (1.0 / front - 1.0 / rear)

    found = minimize_scalar(lambda front: -pressure(front), bounds=(b, math.sqrt(area / math.pi)),
                            method="bounded", options={"xatol": 1e-12})
    return -found.fun


def test_sharp_corners_without_stretch_give_the_closed_form_of_two_caps():
    entrance = Entrance(half_width=6.3, corner_radius=0.0)
    found = blocking_pressure(entrance, AREA, REST, GAMMA, 0.0)
    # 1e-9: both are converged optimisations of the same smooth function (xatol 1e-10 and 1e-12).
    assert found.pressure == pytest.approx(_sharp_corner_threshold(6.3, AREA, GAMMA), rel=1e-9)
    # The maximum lies before the front is a semicircle: the front's cap gains area from the rear.
    assert found.front_radius > 6.3


@pytest.mark.parametrize("corner_radius, gap", [(0.0, 0.0), (2.0, 0.0), (2.0, 0.05), (1.0, 0.02)])
def test_every_shape_on_the_path_keeps_the_area_and_its_arcs_match_a_polygon(corner_radius, gap):
    entrance = Entrance(corner_radius=corner_radius, gap=gap)
    for body in path(entrance, AREA, REST, GAMMA, K, samples=12):
        # 1e-9 µm²: Brent's tolerance on the rear's centre (1e-13 µm) times the perimeter, with margin.
        assert body.area == pytest.approx(AREA, abs=1e-9)
        outline = boundary(entrance, body, points=4000)
        x, y = outline.T
        polygon_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        polygon_length = np.sum(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])))
        # 1e-5 relative: a 4000-point chord of an arc misses it by (Δθ)²/12, about 1e-7 of its area.
        assert polygon_area == pytest.approx(body.area, rel=1e-5)
        assert polygon_length == pytest.approx(body.perimeter, rel=1e-5)
        # Outside the walls: no point of the membrane in the narrow section's wall or the corner.
        narrow = (x > entrance.corner_radius) & (x < 40.0)
        assert np.all(np.abs(y[narrow]) <= entrance.half_width - gap + 1e-9)


def test_the_resting_disk_is_held_by_no_pressure_and_the_body_all_inside_by_none():
    entrance = Entrance()
    start, _, end = path_limits(entrance, AREA)
    first = shape(entrance, start, AREA, REST, GAMMA, K)
    last = shape(entrance, end, AREA, REST, GAMMA, K)
    # 1e-9: the rear's centre to Brent's tolerance; both radii are 8 µm exactly at the first touch.
    assert first.front_radius == pytest.approx(8.0, abs=1e-9) and first.rear_radius == pytest.approx(8.0, abs=1e-6)
    assert first.pressure == pytest.approx(0.0, abs=1e-6)
    assert last.pressure == pytest.approx(0.0, abs=1e-6)


def test_a_film_or_a_stiffer_membrane_raises_the_threshold_and_a_rounder_corner_lowers_it():
    base = blocking_pressure(Entrance(), AREA, REST, GAMMA, K).pressure
    assert blocking_pressure(Entrance(gap=0.05), AREA, REST, GAMMA, K).pressure > base
    assert blocking_pressure(Entrance(), AREA, REST, GAMMA, 2 * K).pressure > base
    assert blocking_pressure(Entrance(corner_radius=3.0), AREA, REST, GAMMA, K).pressure < base


def test_a_body_that_fits_the_narrow_section_is_refused():
    with pytest.raises(ValueError, match="nothing blocks it"):
        path_limits(Entrance(half_width=6.3), math.pi * 6.0 ** 2)


@pytest.mark.parametrize("jump", [0.0, 15.0])
def test_the_fitted_menisci_of_an_exact_shape_give_back_its_holding_pressure(jump):
    from comparisons.menisci import fitted_menisci

    entrance = Entrance()
    body = blocking_pressure(entrance, AREA, REST, GAMMA, K)
    nodes = boundary(entrance, body, points=60)
    x, y = nodes.T
    centre = entrance.centre()
    on_corner = np.abs(np.hypot(x - centre[0], np.abs(y) - centre[1]) - entrance.r) < 1e-9
    on_wall = (np.abs(np.abs(y) - entrance.b) < 1e-9) & (x >= entrance.r)
    # A tension higher by `jump` beyond the corners, as a tangential contact force would leave it.
    middle = 0.5 * (nodes + np.roll(nodes, -1, axis=0))
    tensions = np.where(middle[:, 0] > entrance.r, body.tension + jump, body.tension)
    held = fitted_menisci(nodes, tensions, on_corner | on_wall, front_from=entrance.r, rear_to=0.0)
    # 1e-9: the nodes lie on the two arcs exactly, so the circle fits are exact to round-off.
    assert held.front_radius == pytest.approx(body.front_radius, rel=1e-9)
    assert held.rear_radius == pytest.approx(body.rear_radius, rel=1e-9)
    assert held.pressure == pytest.approx(body.pressure + jump / body.front_radius, rel=1e-9)
    assert held.single_tension_pressure == pytest.approx(
        (body.tension + jump / 2) * (1 / body.front_radius - 1 / body.rear_radius), rel=1e-9)


def test_a_membrane_without_free_nodes_on_a_side_has_no_menisci():
    from comparisons.menisci import fitted_menisci

    ring = np.column_stack([np.cos(np.linspace(0, 2 * np.pi, 20, endpoint=False)),
                            np.sin(np.linspace(0, 2 * np.pi, 20, endpoint=False))]) * 8.0 - [20.0, 0.0]
    assert fitted_menisci(ring, np.full(20, 400.0), np.zeros(20, bool), front_from=2.0, rear_to=0.0) is None
