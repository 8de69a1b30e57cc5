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


def _uneven_stadium() -> np.ndarray:
    """The stadium with its front half twice as coarse as its rear (every other node of x > 0
    dropped): node lengths that differ by 2x, so that weights other than the current lengths'
    give another mean."""
    X = stadium(4.0, 1.6, 0.1)
    keep = (X[:, 0] <= 0.0) | (np.arange(len(X)) % 2 == 0)
    return X[keep]


def _length_weights(X: np.ndarray) -> np.ndarray:
    """The frame's weights computed here, independently of the model: half of each adjacent
    segment's current length, over the perimeter."""
    L = np.linalg.norm(np.roll(X, -1, axis=0) - X, axis=1)
    w = 0.5 * (L + np.roll(L, 1))
    return w / L.sum()


@pytest.fixture(scope="module")
def body():
    b = 2.0
    X = _uneven_stadium()
    channel = straight_channel(b, 20.0, fine_half_length=5.0, fine_spacing=0.2, max_spacing=0.8, grading=0.2,
                               mu=0.5, force_epsilon=0.2, offset_ratio=0.3)
    model = ComovingMembrane(membrane.segment_lengths(X) * 0.98, 400.0, 1600.0, 19e3, 0.05, b, channel, 40.0)
    return model, X


def test_the_uneven_body_s_length_weights_differ_from_uniform_ones():
    w = _length_weights(_uneven_stadium())
    assert w.max() / w.min() > 1.9  # what makes the next tests tell the weights apart


def test_the_frame_moves_with_the_membrane_s_weighted_mean_velocity(body):
    model, X = body
    rate = model(0.0, X.ravel()).reshape(-1, 2)
    u = model.lab_velocity(X)
    w = _length_weights(X)
    # The relative velocities' length-weighted mean along the channel vanishes, and across it is
    # the fluid's.  Uniform weights leave a mean of a few % of the speed here (the body's front
    # and rear move apart as it deforms), front-biased ones more.
    assert abs(w @ rate[:, 0]) < 1e-12 * np.abs(u).max()
    np.testing.assert_allclose(rate[:, 1], u[:, 1], rtol=0, atol=1e-12 * np.abs(u).max())
    assert w @ u[:, 0] > 0  # pushed toward the outlet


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


@pytest.mark.parametrize("direction, band", [("stretch", 0.03), ("random", 0.15)])
def test_the_speed_drive_s_jacobian_term_predicts_the_pressure_drop_s_response(body, direction, band):
    model, X = body
    driven = replace(model, speed_target=5.0)
    driven(0.0, X.ravel())
    fixed = replace(model, pressure_drop=driven.pressure_drop)  # the same ΔP at X, held fixed
    if direction == "stretch":  # along the channel: the weights' change moves the mean most
        dX = 1e-4 * np.column_stack([X[:, 0], np.zeros(len(X))])
    else:
        dX = 1e-5 * np.random.default_rng(4).standard_normal(X.shape)
    # The speed term alone: what the solved ΔP's change adds to the rate, against the same
    # difference of the two Jacobians, which differ by that term only.
    term = (driven.jacobian(0.0, X.ravel()) - fixed.jacobian(0.0, X.ravel())) @ dX.ravel()
    exact = ((driven(0.0, (X + dX).ravel()) - driven(0.0, X.ravel()))
             - (fixed(0.0, (X + dX).ravel()) - fixed(0.0, X.ravel())))
    # The term carries J's dropped mobility change through w·∂u_0/∂X: measured 1.2 % of it on
    # the stretch (where the weights' own change dominates) and 9.5 % on the random direction.
    # Without the term the error is 100 %; without the weights' change in it, 98 % on the stretch.
    assert np.linalg.norm(term - exact) < band * np.linalg.norm(exact)


def test_the_mean_s_gradient_through_its_weights_matches_finite_differences(body):
    model, X = body
    v = np.random.default_rng(1).standard_normal(len(X))
    dX = 1e-6 * np.random.default_rng(2).standard_normal(X.shape)
    # Independent weights (computed here), central differences: error O(|dX|^2) relative, 1e-12.
    fd = (_length_weights(X + dX) @ v - _length_weights(X - dX) @ v) / 2
    assert model.mean_gradient(X, v) @ dX.ravel() == pytest.approx(fd, rel=1e-7)


def test_driven_at_a_speed_the_membrane_s_mean_moves_at_it(body):
    model, X = body
    model = replace(model, speed_target=5.0)
    u = model.lab_velocity(X)
    # ΔP is solved so that the length-weighted mean (computed here) is the target, to round-off.
    assert _length_weights(X) @ u[:, 0] == pytest.approx(5.0, rel=1e-10)
    assert model.pressure_drop > 0  # pushing toward the outlet
