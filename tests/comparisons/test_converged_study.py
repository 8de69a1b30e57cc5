"""The converged section (comparisons.studies.converged): its ladder, its limits and its verdicts."""

import math
from dataclasses import replace

import numpy as np
import pytest

from comparisons.studies import converged, readings
from comparisons.studies.channel import FULL


def _run(wall, transit, gaps=(0.45, 0.4, 0.5), drift=3e-4):
    """A ``run_all`` result with what :func:`converged.gap_summary` reads: the cell wholly inside the
    narrow section at the last three of four samples, its rear moving at 15 µm/s."""
    p = replace(converged.ladder_params(converged.AS_PRINTED_CLOSED, 2.0, quick=False)[0], wall_spacing=wall)
    rear = np.array([-5.0, 1.0, 10.0, 19.0])
    assert rear[-1] + 16.0 < p.narrow_length  # the front too is inside at every sample but the first
    trajectory = {"t_min": np.array([0.0, 0.01, 0.02, 0.03]), "rear_x": rear, "front_x": rear + 16.0,
                  "min_gap": np.array([1.0, *gaps])}
    return {"params": p, "extra": {"trajectory": trajectory, "transit_time_min": transit, "area_drift": drift,
                                   "integration_wall_s": 1.0}}


def test_the_ladder_refines_the_walls_and_the_blob_alone_and_checks_the_mesh_at_each_level():
    for quick in (True, False):
        ladder = converged.ladder_params(converged.AS_PRINTED_CLOSED, math.inf, quick)
        walls = [p.wall_spacing for p in ladder]
        assert len(ladder) >= 3 and all(a == 2.0 * b for a, b in zip(walls, walls[1:]))  # one ratio: extrapolate's
        assert all(p.cell_epsilon == pytest.approx(p.wall_spacing) for p in ladder)  # the blob is the walls'
        assert len({p.mesh_size for p in ladder}) == 1  # one parameter: the mesh is held
        assert all(p.membrane == FULL.membrane for p in ladder)  # the closed membrane at every level
        checks = converged.mesh_check_params(math.inf, quick)
        assert [replace(c, mesh_size=ladder[0].mesh_size) for c in checks] == ladder
        assert all(c.mesh_size > ladder[0].mesh_size for c in checks)


def test_the_mesh_steps_are_the_relative_changes_at_each_level():
    from comparisons.convergence import Extrapolation

    fine = Extrapolation((0.4, 0.2, 0.1), (1.0, 0.9, 0.85), 1.0, 0.8, 0.05, 0.06)
    assert converged.mesh_steps(fine, [1.1, 0.9, 0.85 / 1.01]) == pytest.approx([1 / 11, 0.0, 0.01], abs=1e-12)


def test_the_printed_reading_converges_on_the_closed_membrane():
    assert converged.closed(readings.AS_PRINTED) == converged.AS_PRINTED_CLOSED
    assert readings.READINGS[converged.AS_PRINTED_CLOSED] == {
        key: value for key, value in readings.READINGS[readings.AS_PRINTED].items() if key != "membrane"}
    assert converged.closed("Pa·min, paper, ucm") == "Pa·min, paper, ucm"


def test_a_ladder_s_transit_is_extrapolated_in_the_wall_spacing():
    walls = (0.4, 0.2, 0.1)
    runs = [_run(w, 0.0258 + 0.02 * w ** 1.5) for w in walls]
    e, summaries = converged.converge(runs)
    # A pure power law in the wall spacing: its order and limit back to round-off.
    assert e.order == pytest.approx(1.5, abs=1e-9) and e.limit == pytest.approx(0.0258, abs=1e-12)
    assert summaries[0]["gap_median"] == pytest.approx(0.45) and summaries[0]["gap_min"] == pytest.approx(0.4)
    assert summaries[0]["speed"] == pytest.approx(15.0, rel=1e-12)  # µm/s: 9 µm per 0.6 s


def test_a_failed_level_leaves_the_finest_transit_without_an_order():
    runs = [_run(0.4, 0.03), {"params": _run(0.2, 0.0)["params"], "failure": "step size collapsed"},
            _run(0.1, 0.026)]
    e, summaries = converged.converge(runs)
    assert summaries[1] is None and math.isnan(e.order) and e.limit == 0.026


def test_the_ratio_s_uncertainty_adds_the_two_extrapolations_relative_sizes():
    from comparisons.convergence import Extrapolation

    slow = Extrapolation((0.4, 0.2, 0.1), (3.0, 2.0, 1.6), 1.0, 1.5, 0.03, 0.2)
    fast = Extrapolation((0.4, 0.2, 0.1), (2.0, 1.0, 0.8), 1.0, 0.75, 0.015, 0.2)
    value, error = converged.ratio(slow, fast)
    assert value == pytest.approx(2.0) and error == pytest.approx(2.0 * (0.02 + 0.02))


@pytest.mark.parametrize("poroelastic, ratio, expected", [
    (30.0, 10.0, "holds"), (14.0, 10.0, "holds in part"), (30.0, 1.04, "holds in part"), (1.55, 1.04, "does not hold"),
    (math.nan, math.nan, "does not hold")])
def test_section_4_4_s_figures_are_judged_within_a_factor_two_and_a_ratio_of_five(poroelastic, ratio, expected):
    assert converged.verdict(poroelastic, ratio) == expected


def test_the_cause_bounds_the_ratio_by_the_soft_network_and_gives_each_reading_s_share():
    from comparisons.convergence import Extrapolation

    def limit(value):
        return Extrapolation((0.4, 0.2, 0.1), (value,) * 3, math.nan, value, 0.0, 0.0)

    # Table 1's network adds 40 % to the transit of a soft one; the best reading's relaxation takes back a tenth.
    text = converged._cause({converged.AS_PRINTED_CLOSED: {math.inf: limit(0.028), 2.0: limit(0.028)},
                             "Pa·min, paper, ucm": {math.inf: limit(1.56), 2.0: limit(1.5)}}, limit(0.02))
    assert "lengthens the transit by 40%" in text and "beyond about 1.4 ± 0" in text
    assert "Pa·min, paper, ucm: the poroelastic transit is 0.78 of λ_T = 2 min, and relaxation takes back 10%" in text
    assert "takes back 0% of that lengthening" in text  # the printed reading: no time to relax
    standard = converged._cause({converged.AS_PRINTED_CLOSED: {math.inf: limit(0.028), 2.0: limit(0.028)},
                                 "Pa·min, standard, ucm": {math.inf: limit(1.56), 2.0: limit(1.5)}}, limit(0.02))
    assert "(the ceiling is law=paper's, not this reading's)" in standard


@pytest.mark.parametrize("closest, words", [(4.6, "Eq. 60 never acts"), (0.8, "Eq. 60 acts"),
                                             (math.nan, "no sample inside the narrow section")])
def test_the_repulsion_is_said_to_act_only_below_its_range(closest, words):
    assert converged.contact(closest).startswith(words)


def test_the_runner_up_is_the_next_reading_on_the_closed_membrane():
    # The printed reading and its closed form are one ladder: the runner-up is the next other reading.
    ranked = [readings.AS_PRINTED, converged.AS_PRINTED_CLOSED, "Pa·min, paper, ucm"]
    assert converged.runner_up(ranked) == "Pa·min, paper, ucm"
    assert converged.runner_up([readings.AS_PRINTED, converged.AS_PRINTED_CLOSED]) is None


@pytest.mark.parametrize("runner_ratio, stays", [(1.2, True), (1.6, False)])
def test_the_best_reading_is_judged_against_the_runner_up_at_the_finest_level(runner_ratio, stays):
    best, second = [name for name in readings.READINGS if name != readings.AS_PRINTED][:2]
    finest = {best: {math.inf: 0.03, 2.0: 0.02}, second: {math.inf: 0.03, 2.0: 0.03 / runner_ratio}}
    text = converged._best_against_runner_up(best, second, finest)
    # Neither meets Section 4.4's figures (30 min, ratio 5): the ratio decides, 1.5 against the runner-up's.
    assert (f"{best} stays the best" in text) == stays and ("does not stay" in text) == (not stays)
    assert converged.command(second, 2.0) in text
