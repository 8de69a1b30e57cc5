"""The membrane-only body in its own frame (lagrangian.comoving)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from lagrangian import membrane
from lagrangian.comoving import ComovingMembrane, film_gaps, stadium, straight_channel


def test_the_stadium_is_evenly_spaced_and_encloses_its_exact_area():
    flat, radius = 6.0, 2.0
    X = stadium(flat, radius, 0.01)
    lengths = membrane.segment_lengths(X)
    perimeter = 2 * flat + 2 * math.pi * radius
    # Chords of the caps are shorter than their arcs by (Δs)²/(24 r²) relatively.
    assert lengths.max() <= 0.01 and lengths.min() > 0.01 * (1 - 1e-3)
    assert abs(lengths.sum() / perimeter - 1) < 1e-5
    # The inscribed polygon misses the caps' sagittas: area error ~ perimeter (Δs)²/(12 r), 1e-5 relative.
    area = 2 * radius * flat + math.pi * radius**2
    assert abs(membrane_area(X) / area - 1) < 1e-5


def membrane_area(X):
    from lagrangian.spreading import polygon_area
    return polygon_area(X)


def test_the_film_gaps_are_read_where_the_vertical_line_crosses_the_membrane():
    X = stadium(6.0, 2.0, 0.1, centre=1.5)
    top, bottom = film_gaps(X + [0.0, 0.25], 2.5)
    # The flat sides are at y = ±2, moved up by 0.25: gaps 0.25 above and 0.75 below.
    assert top == pytest.approx(0.25, abs=1e-12) and bottom == pytest.approx(0.75, abs=1e-12)
    with pytest.raises(ValueError, match="does not cross"):
        film_gaps(X, 2.5, x=20.0)


@pytest.fixture(scope="module")
def body():
    b = 2.0
    X = stadium(4.0, 1.6, 0.2)
    channel = straight_channel(b, 20.0, fine_half_length=5.0, fine_spacing=0.2, max_spacing=0.8, grading=0.2,
                               mu=0.5, force_epsilon=0.2, offset_ratio=0.3)
    model = ComovingMembrane(membrane.segment_lengths(X) * 0.98, 400.0, 1600.0, 19e3, 0.05, b, channel, 40.0)
    return model, X


def test_the_frame_moves_with_the_membrane_s_weighted_mean_velocity(body):
    model, X = body
    rate = model(0.0, X.ravel()).reshape(-1, 2)
    u = model.lab_velocity(X)
    # The relative velocities' weighted mean along the channel vanishes, and across it is the fluid's.
    assert abs(model.weights(X) @ rate[:, 0]) < 1e-12 * np.abs(u).max()
    np.testing.assert_allclose(rate[:, 1], u[:, 1], rtol=0, atol=1e-12 * np.abs(u).max())
    assert model.speed(X, u) > 0  # pushed toward the outlet


@pytest.mark.parametrize("speed", [None, 5.0])
def test_the_jacobian_predicts_the_rate_of_a_small_displacement(body, speed):
    model, X = body
    model = replace(model, speed_target=speed)  # None: at the fixed pressure drop; else at that speed's
    dX = 1e-5 * np.random.default_rng(3).standard_normal(X.shape)
    J = model.jacobian(0.0, X.ravel())
    exact = model(0.0, (X + dX).ravel()) - model(0.0, X.ravel())
    # J drops the mobility's and the weights' change with X (module doc), which multiply the
    # body's whole force (its Laplace pressure, not small): measured 6 % of the rate's change
    # here, so a Newton iteration with it contracts by about that much; 10 % is the band.  A
    # wrong sign or a missing term (the stiffness's transverse part alone is most of it) is
    # off by 100 %.
    assert np.linalg.norm(J @ dX.ravel() - exact) < 0.10 * np.linalg.norm(exact)


def test_driven_at_a_speed_the_membrane_s_mean_moves_at_it(body):
    model, X = body
    model = replace(model, speed_target=5.0)
    u = model.lab_velocity(X)
    # ΔP is solved so that the weighted mean is the target, to the solve's round-off.
    assert model.speed(X, u) == pytest.approx(5.0, rel=1e-10)
    assert model.pressure_drop > 0  # pushing toward the outlet
