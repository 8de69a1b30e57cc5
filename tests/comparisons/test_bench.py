"""The benchmark runner's bookkeeping (its times are measurements, never asserted)."""

import json

from comparisons.bench import BENCHMARKS, RATIOS, format_rows, run_benchmarks
from comparisons.cli import main


def test_every_ratio_names_two_registered_benchmarks():
    for _, slow, fast in RATIOS:
        assert slow in BENCHMARKS and fast in BENCHMARKS


def test_bench_reports_the_error_and_checks_it_against_the_target():
    rows, ratios = run_benchmarks(["expansion-ros2"], repeat=1)
    (row,) = rows
    assert row["name"] == "expansion-ros2" and row["n_steps"] == 100
    # ros2 at dt = 1e-3 on the paper mesh: the same 6e-4 as the paper's Euler (space error).
    assert 5e-4 < row["value"] < 7e-4 and row["error_ok"] is True
    assert row["min_s"] <= row["median_s"] <= row["max_s"]
    assert row["error_ratio"] == row["value"] / row["max_error"] and row["time_ratio"] is None
    assert ratios == []  # only one side of the speed-up ran


def test_bench_prints_every_target_with_the_measured_over_target_ratio():
    rows, ratios = run_benchmarks(["expansion-ros2", "expansion-fem"], repeat=1)
    text = format_rows(rows, ratios)
    fem = next(line for line in text.splitlines() if line.startswith("expansion-fem"))
    ratio = rows[1]["median_s"] / rows[1]["max_seconds"]
    assert f"measured/target {ratio:.2f}" in fem
    assert text.count("measured/target") == 3  # ros2: error; fem: error and time


def test_bench_command_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["bench", "--only", "expansion-ros2", "--repeat", "1", "--json", str(out)]) == 0
    document = json.loads(out.read_text())
    assert document["benchmarks"][0]["name"] == "expansion-ros2"
    assert "expansion-ros2" in capsys.readouterr().out


def test_every_benchmark_setting_resolves_before_any_timing():
    # make() checks the parameters (as the bench does before timing anything): a setting that
    # its scene rejects would otherwise surface only when someone runs the benchmark.
    for benchmark in BENCHMARKS.values():
        assert callable(benchmark.make())


def test_a_benchmark_and_the_one_it_replaces_run_in_turns_and_give_their_ratio(monkeypatch, tmp_path):
    from comparisons import bench

    calls = []

    def fake(name, value):
        def make():
            def run():
                calls.append(name)
                return value, 1
            return run
        return make

    monkeypatch.setitem(bench.BENCHMARKS, "old", bench.Benchmark("old", fake("old", 1.0), error="x"))
    monkeypatch.setitem(bench.BENCHMARKS, "new", bench.Benchmark("new", fake("new", 2.0), error="x", replaces="old",
                                                                 min_speedup=1e9))
    rows, _ = run_benchmarks(["old", "new"], repeat=3)
    # One warm-up each, then the two alternate: both see the same machine.
    assert calls == ["old", "new"] * 4
    old, new = rows
    assert new["speedup"] == old["median_s"] / new["median_s"] and new["replaced_median_s"] == old["median_s"]
    assert new["speedup_ok"] is False and old["speedup"] is None  # an unreachable target is reported missed
    assert "faster than old, run in turns, target >= 1e+09x MISSED" in format_rows(rows, [])
    out = tmp_path / "b.json"
    assert main(["bench", "--only", "old", "--only", "new", "--repeat", "1", "--json", str(out)]) == 0
    document = json.loads(out.read_text())["benchmarks"]
    assert {"median_s", "time_ratio", "speedup", "replaces"} <= set(document[1])


def test_the_transit_benchmark_replaces_the_baseline_kept_beside_it():
    b = BENCHMARKS["channel-transit-2min"]
    assert b.replaces == "channel-transit-2min-baseline" and b.min_speedup == 5.0
    assert b.replaces in BENCHMARKS
