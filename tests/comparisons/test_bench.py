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
