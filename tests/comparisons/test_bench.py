"""The benchmark runner's bookkeeping (its times are measurements, never asserted)."""

import json

import pytest

from comparisons import bench
from comparisons.bench import BENCHMARKS, RATIOS, Benchmark, format_rows, run_benchmarks
from comparisons.cli import main
from comparisons.scenes.expansion import ExpansionParams, run_lagrangian as run_expansion


def test_every_ratio_names_two_registered_benchmarks():
    for _, slow, fast in RATIOS:
        assert slow in BENCHMARKS and fast in BENCHMARKS


def test_bench_reports_the_error_and_checks_it_against_the_target():
    rows, ratios = run_benchmarks(["expansion-ros2"], repeat=1)
    (row,) = rows
    assert row["name"] == "expansion-ros2" and row["n_steps"] == 100
    # The value is the space error of the paper mesh against the series (Eq. 31): the same scene at a
    # quarter of the step gives it within ros2's time error at dt = 1e-3 (second order; measured
    # 1.1 %, hence 3 %). A benchmark reporting another error, or running another setting, misses it.
    finer = run_expansion(ExpansionParams(integrator="ros2", dt=2.5e-4)).errors["U_r_L2_rel"]
    assert row["value"] == pytest.approx(finer, rel=0.03)
    # Regression value (not derived): measured 5.90e-4 on the fixed gmsh mesh (the paper's Euler at
    # dt = 1e-5 gives 5.97e-4, its "6e-4"); about ±20 %.
    assert 0.8 * 5.9e-4 < row["value"] < 1.2 * 5.9e-4 and row["error_ok"] is True
    assert row["min_s"] <= row["median_s"] <= row["max_s"]
    assert row["time_ratio"] is None  # no time target
    assert ratios == []  # only one side of the speed-up ran


class FakeClock:
    """``perf_counter`` that advances only when a fake benchmark runs, by scripted durations."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        return self.now

    def run(self, durations, value):
        durations = iter(durations)

        def make():
            def run():
                self.now += next(durations)
                return value, 7

            return run

        return make


def test_bench_ratios_and_targets_from_known_times_and_errors(monkeypatch):
    """Times and errors scripted, so every ratio is known by hand (not recomputed by the code's formula)."""
    clock = FakeClock()
    # Durations: the untimed warm-up first, then the three timed runs (median 3, min 2, max 4 s).
    fakes = {
        "slow": Benchmark("slow", clock.run([100.0, 2.0, 4.0, 3.0], 3e-4), max_seconds=6.0, max_error=1e-3),
        "fast": Benchmark("fast", clock.run([100.0, 0.5, 0.25, 1.0], 2e-4), max_seconds=0.4, max_error=1e-4),
    }
    monkeypatch.setattr(bench, "BENCHMARKS", fakes)
    monkeypatch.setattr(bench, "RATIOS", (("fake speed-up", "slow", "fast"),))
    monkeypatch.setattr(bench, "time", clock)
    rows, ratios = run_benchmarks(["slow", "fast"], repeat=3)
    slow, fast = rows
    assert (slow["median_s"], slow["min_s"], slow["max_s"]) == (3.0, 2.0, 4.0)
    # 3 s of 6 s and 3e-4 of 1e-3: both met; 0.5 s of 0.4 s and 2e-4 of 1e-4: both missed.
    assert slow["time_ratio"] == pytest.approx(0.5) and slow["time_ok"] is True
    assert slow["error_ratio"] == pytest.approx(0.3) and slow["error_ok"] is True
    assert fast["time_ratio"] == pytest.approx(1.25) and fast["time_ok"] is False
    assert fast["error_ratio"] == pytest.approx(2.0) and fast["error_ok"] is False
    # The speed-up is the ratio of the medians, 3 s / 0.5 s.
    assert ratios == [{"name": "fake speed-up", "slow": "slow", "fast": "fast", "ratio": pytest.approx(6.0)}]
    text = format_rows(rows, ratios).splitlines()
    assert "(target <= 0.001, measured/target 0.3 ok)" in text[1]
    assert "(target <= 6 s, measured/target 0.50 ok)" in text[1]
    assert "(target <= 0.0001, measured/target 2 MISSED)" in text[2]
    assert "(target <= 0.4 s, measured/target 1.25 MISSED)" in text[2]
    assert text[3].startswith("fake speed-up: 6.0x (slow / fast")


def test_bench_prints_every_target():
    rows, ratios = run_benchmarks(["expansion-ros2", "expansion-fem"], repeat=1)
    text = format_rows(rows, ratios)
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


def test_bench_markdown_has_a_row_per_benchmark_and_one_per_speed_up():
    from comparisons.bench import format_markdown

    rows, ratios = run_benchmarks(["expansion-ros2", "expansion-paper"], repeat=1)
    text = format_markdown(rows, ratios)
    lines = text.splitlines()
    assert sum(line.startswith("| expansion-") for line in lines) == 2
    (speedup,) = [line for line in lines if "/ `expansion-ros2`" in line]
    assert f"{ratios[0]['ratio']:.1f}×" in speedup
    assert "≤ 0.001: 0.59 (met)" in text  # ros2's error against its target, as in the plain table


def test_bench_command_prints_markdown(capsys):
    assert main(["bench", "--only", "expansion-ros2", "--repeat", "1", "--markdown"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| benchmark |") and "| expansion-ros2 |" in out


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
    calls.clear()
    run_benchmarks(["new", "old"], repeat=2)
    assert calls == ["new", "old"] * 3  # named in the other order: still in turns
    calls.clear()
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


def test_the_transit_benchmarks_replace_the_designs_kept_beside_them():
    # The closed membrane costs at most twice the printed one; the printed one keeps the speed
    # issue's target against 896d8ca's design.
    closed, printed = BENCHMARKS["channel-transit-2min"], BENCHMARKS["channel-transit-2min-nodes"]
    assert closed.replaces == "channel-transit-2min-nodes" and closed.min_speedup == 0.5
    assert printed.replaces == "channel-transit-2min-baseline" and printed.min_speedup == 5.0
    assert printed.replaces in BENCHMARKS
