"""The threshold's bisection keeps a true bracket (comparisons.bisection)."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from comparisons.bisection import BracketError, bracket_of, refine


def _cell_with_threshold(threshold: float, calls: list):
    def passes(values):
        calls.append(list(values))
        return [v > threshold for v in values]
    return passes


@settings(max_examples=60, deadline=None)
@given(threshold=st.floats(5.0, 39.0), per_round=st.integers(1, 4), rel_tol=st.sampled_from([0.05, 0.01, 0.002]))
def test_the_bracket_holds_the_threshold_and_shrinks_to_its_tolerance(threshold, per_round, rel_tol):
    calls = []
    found = refine(_cell_with_threshold(threshold, calls), 4.0, 40.0, rel_tol=rel_tol, per_round=per_round)
    # A true bracket: the lower end was run and lodged, the upper end was run and passed.
    assert (found.lower, False) in found.tried and (found.upper, True) in found.tried
    assert found.lower <= threshold < found.upper
    # 1e-5: the values tried are rounded to 6 significant digits, which can stop the bracket a
    # digit short of a tolerance below that.
    assert found.relative_width <= rel_tol + 1e-5
    assert found.monotone
    # Every round after the ends runs per_round values at once, all inside the bracket of its time.
    assert calls[0] == [4.0, 40.0] and all(len(c) <= per_round for c in calls[1:])


def test_more_values_a_round_need_fewer_rounds():
    one = refine(_cell_with_threshold(17.3, []), 4.0, 40.0, rel_tol=0.01, per_round=1)
    three = refine(_cell_with_threshold(17.3, []), 4.0, 40.0, rel_tol=0.01, per_round=3)
    assert three.rounds < one.rounds


@pytest.mark.parametrize("lower, upper, message", [(20.0, 40.0, "passes at the lower end"),
                                                   (4.0, 10.0, "does not pass at the upper end"),
                                                   (40.0, 4.0, "not below")])
def test_ends_that_do_not_bracket_are_refused(lower, upper, message):
    with pytest.raises(BracketError, match=message):
        refine(_cell_with_threshold(17.3, []), lower, upper)


@pytest.mark.parametrize("lower, upper", [(20.0, 40.0), (4.0, 10.0), (30.0, 31.0)])
def test_ends_that_miss_the_threshold_are_widened_to_a_true_bracket(lower, upper):
    calls = []
    found = refine(_cell_with_threshold(17.3, calls), lower, upper, rel_tol=0.01, per_round=2, widen=1.5)
    assert (found.lower, False) in found.tried and (found.upper, True) in found.tried
    assert found.lower <= 17.3 < found.upper and found.relative_width <= 0.01 + 1e-5
    # Each widening runs one value, beyond the ends: lower / 1.5 or upper * 1.5.
    widenings = calls[1:next(k for k, c in enumerate(calls[1:], 1) if len(c) > 1)]
    assert all(len(c) == 1 and not lower <= c[0] <= upper for c in widenings) and widenings


def test_widening_stops_at_its_limit_and_says_which_end_is_wrong():
    with pytest.raises(BracketError, match="passes at the lower end"):
        refine(_cell_with_threshold(1.0, []), 20.0, 40.0, widen=1.5, max_widenings=2)


def test_a_lodged_run_above_a_passing_one_is_flagged_not_hidden():
    tried = [(4.0, False), (40.0, True), (22.0, True), (13.0, False), (30.0, False)]
    found = bracket_of(tried)
    assert (found.lower, found.upper) == (13.0, 22.0)
    assert not found.monotone


#: The coarse cell of the channel's tests, with a t_end that a 190 Pa cell beats (its transit is
#: about 0.04 min on this mesh) and a 20 Pa one does not.
COARSE = ["mesh_size=3.0", "wall_spacing=1.6", "t_end=0.1", "output_interval=0.05"]


def _bisect(out, *extra):
    from comparisons.cli import main

    settings = [a for s in COARSE for a in ("--set", s)]
    return main(["sweep", "channel", "--quiet", "--jobs", "1", "--out", str(out), *settings, *extra])


def test_the_cli_bisection_brackets_a_lodged_run_below_a_passing_one_and_a_rerun_reuses_them(tmp_path, capsys):
    import csv

    out = tmp_path / "blocking"
    assert _bisect(out, "--bisect", "pressure_drop=20,190", "--tolerance", "0.5") == 0
    rows = list(csv.DictReader((out / "bisection.csv").open()))
    values = [float(r["pressure_drop"]) for r in rows]
    assert values == sorted(values) and values[0] == 20.0 and values[-1] == 190.0 and len(rows) >= 3
    passed = [r["passed"] == "True" for r in rows]
    statuses = [r["status"] for r in rows]
    # Monotone in the drive: lodged below, passed above, each run a result (no failure).
    assert passed == sorted(passed) and not passed[0] and passed[-1]
    assert set(statuses) == {"passed", "did_not_pass"}
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("pressure_drop: does not pass at ")
    table = (out / "bisection.csv").read_bytes()
    files = sorted(p.name for p in (out / "points").iterdir())
    assert _bisect(out, "--bisect", "pressure_drop=20,190", "--tolerance", "0.5") == 0
    assert (out / "bisection.csv").read_bytes() == table
    assert sorted(p.name for p in (out / "points").iterdir()) == files


@pytest.mark.parametrize("args, message", [
    (["--bisect", "pressure_drop=20"], "two numbers"),
    (["--bisect", "pressure_drop=190,20"], "LOWER below UPPER"),
    (["--bisect", "pressure_drop=20,190", "--grid", "mu=0.5,1"], "exclusive"),
    (["--bisect", "pressure_drop=20,190", "--tolerance", "2"], "--tolerance"),
    (["--bisect", "pressure_dorp=20,190"], "pressure_dorp"),
    (["--bisect", "pressure_drop=20,190", "--set", "pressure_drop=40"], "both bisected"),
])
def test_a_bad_bisection_exits_2_before_any_run(args, message, tmp_path, capsys):
    out = tmp_path / "never"
    assert _bisect(out, *args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (out / "points").exists()
