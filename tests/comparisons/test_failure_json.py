"""A failed channel run saves the last accepted step: failure.json's time is the failure's, not a sample's."""

import json
import re

import pytest

from comparisons.cli import main


def test_failure_json_has_the_last_accepted_step_its_parameters_and_version(tmp_path, capsys):
    out = tmp_path / "run"
    # Eq. 60 without repulsion and loose tolerances: the membrane crosses a wall within 0.4 s.  One
    # output interval over the whole run, so the last output sample is t = 0.
    code = main(["run", "channel", "--quiet", "--out", str(out), "--set", "mesh_size=4", "--set", "wall_spacing=1.6",
                 "--set", "t_end=0.05", "--set", "output_interval=0.05", "--set", "contact=paper", "--set", "k_repulsive=0",
                 "--set", "rtol=0.3", "--set", "atol=0.3"])
    assert code == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "last accepted state saved in" in err
    document = json.loads((tmp_path / "run.failed" / "failure.json").read_text())
    t_message = float(re.search(r"at t = ([0-9.e+-]+) s", document["message"]).group(1))
    # The failed step's start: before the message's time, well after the last sample (t = 0),
    # and within one step of it (the loose tolerances take steps of about 0.15 s here).
    assert 0.0 < document["t_s"] < t_message <= document["t_s"] + 0.3
    assert document["t_min"] == pytest.approx(document["t_s"] / 60.0)
    assert document["params"]["k_repulsive"] == 0.0 and document["params"]["output_interval"] == 0.05
    assert document["version"]
    assert (tmp_path / "run.failed" / "last_state_00000.vtu").exists()
    assert not out.exists()
