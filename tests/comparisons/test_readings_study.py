"""The readings study of Fig. 9: each reading is its --set values, Pa·min is Pa·s slowed 60 times."""

import json
import math
import shlex
from dataclasses import fields, replace

import numpy as np
import pytest

from comparisons.params import resolve
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies import readings
from comparisons.studies.channel import QUICK, run_all

TABLE_1 = ("radius", "gamma", "membrane_stiffness", "shear_modulus", "bulk_modulus", "permeability",
           "pressure_drop", "height", "narrow_width", "k_repulsive", "delta_w")


@pytest.mark.parametrize("name", list(readings.READINGS))
def test_a_reading_resolves_into_exactly_its_set_values(name):
    words = shlex.split(readings.command(name, 2.0))
    sets = dict(words[k + 1].split("=", 1) for k, w in enumerate(words) if w == "--set")
    resolved = resolve(CellChannelParams, "lagrangian", sets)
    default = CellChannelParams()
    assert resolved == replace(default, **readings.READINGS[name], relaxation_time=2.0)
    changed = {f.name for f in fields(default) if getattr(resolved, f.name) != getattr(default, f.name)}
    assert changed <= {"mu", "law", "relaxation", "membrane"}  # λ_T = 2 is the default model
    for key in TABLE_1:  # Table 1 untouched; μ keeps its 0.5, read in Pa·s or Pa·min
        assert getattr(resolved, key) == getattr(default, key)
    assert resolved.mu in (0.5, 0.5 * 60)


def test_twelve_closed_readings_cover_units_law_and_relaxation_beside_the_printed_one():
    closed = {name: sets for name, sets in readings.READINGS.items() if name != readings.AS_PRINTED}
    assert len(closed) == 12 and all("membrane" not in sets for sets in closed.values())  # the default's
    assert {(s["mu"], s["law"], s["relaxation"]) for s in closed.values()} == {
        (mu, law, relaxation) for mu in (0.5, 30.0) for law in readings.LAWS for relaxation in readings.RELAXATIONS}
    assert readings.READINGS[readings.AS_PRINTED] == {"mu": 0.5, "law": "paper", "relaxation": "node",
                                                      "membrane": "nodes"}
    assert CellChannelParams().membrane != "nodes"  # so the printed one differs from the closed ones


def test_pa_min_with_the_poroelastic_cell_is_the_pa_s_run_with_time_stretched_by_60():
    """Stokes flow and drag ξ = μ/κ both scale with μ, and a poroelastic cell has no other time:
    every velocity divides by 60, so the trajectory is the same at 60 times the time."""
    slow, fast = (readings.reading_params(name, math.inf, QUICK)
                  for name in ("Pa·min, paper, node", "Pa·s, paper, node"))
    assert slow.t_end == pytest.approx(60 * fast.t_end) and slow.output_interval == pytest.approx(60 * fast.output_interval)
    runs = run_all([slow, fast], quick=True)
    a, b = (run["extra"]["trajectory"] for run in runs)
    np.testing.assert_allclose(a["t_min"], 60 * np.asarray(b["t_min"]), rtol=1e-12)
    # Same samples of the same path; the adaptive steps differ only by the scaled round-off, so
    # the positions agree far inside the error control's reach (rtol 1e-3 of ~5 µm moved).
    for key in ("rear_x", "front_x"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=5e-3)
    assert b["rear_x"][-1] - b["rear_x"][0] > 1.0  # the cell moved: the comparison can fail


def test_a_failed_reading_is_recorded_with_its_message_and_judged_not_to_hold():
    p = replace(readings.reading_params("Pa·s, paper, node", 2.0, QUICK), dt_min=1.0)
    (run,) = run_all([p], quick=True)
    measured = readings.measures(run, p)
    assert math.isnan(measured["transit_min"]) and "step size collapsed" in measured["failure"]
    models = {lam: measured for lam in (math.inf, 2.0)}
    assert readings.verdict(models) == {"ordering": False, "ratio": False, "poroelastic": False}


def test_quick_section_writes_the_readings_table(tmp_path):
    text = readings.build(tmp_path, quick=True)
    assert (tmp_path / "readings.png").stat().st_size > 0
    lines = (tmp_path / "readings.csv").read_text().splitlines()
    assert len(lines) >= 1 + 2 * len(readings.QUICK_READINGS)
    for name in readings.QUICK_READINGS:
        assert name in text.body
    # The finding counts the readings it judged.
    assert f"of {len(readings.QUICK_READINGS)} readings of the paper's cell model" in text.finding


def test_a_failed_reading_goes_to_the_failures_section_with_its_last_state(tmp_path, monkeypatch):
    from comparisons.studies import failures

    p = replace(readings.reading_params("Pa·s, paper, node", 2.0, QUICK), dt_min=1.0)
    (run,) = run_all([p], quick=True)
    table = {"Pa·s, paper, node": {2.0: readings.measures(run, p) | {"run": run}}}
    monkeypatch.setattr(readings, "run_readings", lambda quick: table)
    rows, messages = failures._readings(tmp_path, quick=True)
    assert len(rows) == len(messages) == 1 and messages[0][1] == run["failure"]
    assert "relaxation_time=2" in messages[0][0]  # the command that reproduces it
    (saved,) = (tmp_path / "failed").glob("*.failed")
    assert (saved / "last_state.pvd").exists() and (saved / "last_state_00000.vtu").stat().st_size > 0
    document = json.loads((saved / "failure.json").read_text())
    assert document["message"] == run["failure"] and document["params"]["dt_min"] == 1.0
    assert document["t_s"] == pytest.approx(run["last_state"].t * 60.0, rel=1e-12)


def test_each_reading_is_explained_by_its_own_measurements():
    def models(slow, fast):
        keys = ("transit_min", "length", "mean_gap", "W_at_position")
        return {math.inf: dict(zip(keys, slow), failure=None), 2.0: dict(zip(keys, fast), failure=None)}

    short = readings.explain("Pa·s, paper, node", models((0.086, 15.0, 0.04, 36.0), (0.085, 15.0, 0.04, 36.0)), 0.05)
    assert "no time to relax" in short and "1.01" in short
    # Relaxing: the strain energy falls, the cell lengthens and its gap widens, the transit barely
    # shortens; Eq. 9 as printed keeps its prestress, the stress-free law has none to keep.
    paper = readings.explain("Pa·min, paper, ucm", models((1.97, 19.2, 0.172, 51.5), (1.78, 19.9, 0.287, 17.9)), 0.05)
    assert "51.5 to 17.9 Pa" in paper and "prestress" in paper and "+4% longer" in paper
    assert "+67% wider, 0.287 µm (5.74 times" in paper and "shortens by only 10%" in paper and "1.11" in paper
    standard = readings.explain("Pa·min, standard, ucm", models((1.84, 18.7, 0.329, 36.6), (1.73, 19.8, 0.373, 15)), 0.05)
    assert "prestress" not in standard and "+13% wider" in standard and "1.06" in standard
    failed = models((4.0, 15.0, 0.04, 36.0), (4.0, 15.0, 0.04, 36.0))
    failed[2.0]["failure"] = "step size collapsed at t = 132.3: bdf needs dt = 1e-9; likely cause: x"
    assert "step size collapsed at t = 132.3" in readings.explain("Pa·min, paper, node", failed, 0.05)


def test_the_narrow_section_s_means_leave_out_the_crossing_s_sample_whichever_side_of_the_line_it_fell():
    from comparisons.studies.channel import FULL

    p = FULL
    # Three samples in the narrow section, then the crossing: the rear on the exit's line, the cell past
    # the narrow section (its gap to the wide section's walls, its length stretched on the way out).
    rear = [-5.0, 10.0, 20.0, 30.0]
    run = {"extra": {"status": "passed", "transit_time_min": 0.03, "dt_mean": 0.1, "area_drift": 0.0,
                     "trajectory": {"t_min": [0.0, 0.01, 0.02, 0.03], "min_gap": [5.0, 0.1, 0.2, 0.3],
                                    "front_x": [5.0, 28.0, 38.0, 48.0], "rear_x": rear}}}
    means = []
    for crossing in (p.transit_x - 1e-12, p.transit_x, p.transit_x + 1e-12):
        run["extra"]["trajectory"]["rear_x"] = rear + [crossing]
        run["extra"]["trajectory"]["t_min"] = [0.0, 0.01, 0.02, 0.03, 0.035]
        run["extra"]["trajectory"]["min_gap"] = [5.0, 0.1, 0.2, 0.3, 9.0]
        run["extra"]["trajectory"]["front_x"] = [5.0, 28.0, 38.0, 48.0, crossing + 25.0]
        run["extra"]["trajectory"]["max_strain_energy"] = [0.0, 10.0, 20.0, 30.0, 40.0]
        measured = readings.measures(run, p)
        means.append((measured["mean_gap"], measured["length"], measured["min_gap"]))
    # The same three samples every time: the mean gap (0.1 + 0.2 + 0.3) / 3 and the length 18.
    assert means[0] == means[1] == means[2]
    assert means[0][0] == pytest.approx(0.2, rel=1e-12) and means[0][1] == pytest.approx(18.0, rel=1e-12)
