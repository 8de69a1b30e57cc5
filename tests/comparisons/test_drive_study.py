"""The drive section (comparisons.studies.drive): its runs, the saddle-node fit and the creep's law."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comparisons.studies import drive
from comparisons.studies.channel import CASES, FULL


def test_the_map_runs_every_model_at_every_drive_on_the_paper_mesh_to_the_exit():
    points = drive.map_points(quick=False)
    assert {(p.pressure_drop, p.relaxation_time) for p in points} == {(P, lam) for P in drive.DRIVES for lam in CASES}
    assert all(p.mesh_size == FULL.mesh_size and p.transit_at == "exit" for p in points)
    assert drive.FIG9_DRIVE in drive.DRIVES  # Fig. 9's point is read off the map's own runs
    assert all(p.mesh_size == drive.CHECK_MESH and p.pressure_drop == drive.FIG9_DRIVE
               for p in drive.check_points(quick=False))
    assert drive.transit_points(quick=True) == []  # quick runs serially in the suite: nothing to prefetch


@settings(max_examples=30, deadline=None, derandomize=True)
@given(beta=st.floats(0.2, 1.0), threshold=st.floats(20.0, 50.0), c=st.floats(0.05, 2.0))
def test_the_saddle_node_fit_recovers_an_exact_power_law_and_its_threshold(beta, threshold, c):
    drives = threshold + np.array([0.05, 0.1, 0.3, 1.0, 3.0, 8.0])
    times = c * (drives - threshold) ** -beta
    fit = drive.saddle_node_fit(drives, times, (threshold - 0.5, threshold + 0.04))
    # Exact data: least squares in logarithms finds them to the optimiser's tolerance.
    assert fit["beta"] == pytest.approx(beta, rel=1e-5)
    assert fit["threshold"] == pytest.approx(threshold, abs=1e-5 * threshold)
    assert fit["c"] == pytest.approx(c, rel=1e-4)


def test_the_window_s_ends_are_where_the_law_takes_its_times_and_need_no_threshold():
    fit = {"beta": 0.5, "c": 0.3, "threshold": 34.0}
    low, high = drive.window(fit, (15.0, 60.0))  # offsets above the threshold, longest passage first
    # Round-off only: one power and one division each.
    assert 0.3 * low ** -0.5 == pytest.approx(60.0, rel=1e-12)
    assert 0.3 * high ** -0.5 == pytest.approx(15.0, rel=1e-12)
    assert drive.window({**fit, "threshold": 30.0}, (15.0, 60.0)) == (low, high)


def test_the_saddle_node_fit_keeps_its_threshold_in_the_bracket_and_below_every_passing_drive():
    drives = np.array([35.0, 36.0, 38.0, 42.0])
    times = 0.3 * (drives - 34.0) ** -0.5 + 0.05  # a regular part: not an exact power law
    fit = drive.saddle_node_fit(drives, times, (34.5, 36.0))
    assert 34.5 <= fit["threshold"] < 35.0
    assert np.isnan(drive.saddle_node_fit(drives[:3], times[:3], (34.5, 36.0))["beta"])  # three points, three unknowns


def test_the_creep_law_is_fitted_linear_in_the_relaxation_time_with_its_residual():
    t0, k, residual = drive.linear_in_relaxation_time([2.0, 5.0, 17.0], [0.7 + 1.2 * lam for lam in (2.0, 5.0, 17.0)])
    assert (t0, k) == pytest.approx((0.7, 1.2), rel=1e-12) and residual < 1e-12
    t0, k, residual = drive.linear_in_relaxation_time([2.0, 5.0, 17.0], [3.0, 9.0, 20.0])
    assert residual > 0.05  # not linear: the residual says so
    assert all(math.isnan(x) for x in drive.linear_in_relaxation_time([2.0, 5.0, 17.0], [3.0, math.nan, 20.0]))


def test_the_hold_is_read_where_the_front_is_in_and_the_rear_out():
    trajectory = {"front_x": [-2.0, 3.0, 5.0, 6.0, 30.0], "rear_x": [-18.0, -10.0, -9.0, -8.0, 5.0],
                  "min_gap": [4.0, 0.2, 0.1, 0.3, 2.0]}
    run = {"extra": {"trajectory": trajectory}}
    assert drive.held_median(run, "min_gap", corner_radius=2.0) == pytest.approx(0.2)  # samples 1-3
    assert math.isnan(drive.held_median({"failure": "x"}, "min_gap", 2.0))


def test_the_held_exponent_fit_finds_the_threshold_of_an_exact_law_and_the_local_exponents_are_its_beta():
    drives = 34.0 + np.array([0.02, 0.05, 0.2, 0.6, 2.0])
    times = 0.25 * (drives - 34.0) ** -0.5
    fit = drive.saddle_node_fit(drives, times, (33.5, 34.01), beta=0.5)
    assert fit["beta"] == 0.5 and fit["beta_error"] == 0.0
    assert fit["threshold"] == pytest.approx(34.0, abs=1e-6) and fit["c"] == pytest.approx(0.25, rel=1e-5)
    assert drive.local_exponents(drives, times, 34.0) == pytest.approx(np.full(4, 0.5), rel=1e-12)


def test_a_window_claim_without_a_fit_is_recorded_as_not_measured():
    from comparisons.reporting import CLAIMS, UNMEASURED

    CLAIMS.clear()
    nan_fit = drive.saddle_node_fit([], [], (34.0, 35.0))
    drive._window_claim(nan_fit, None, {}, [])
    assert [c.verdict for c in CLAIMS] == [UNMEASURED]
    CLAIMS.clear()
