"""The cell section's claims: Fig. 9's ordering and Section 4.4's transit times, judged from the runs."""

import math

import pytest

from comparisons.report import CLAIMS
from comparisons.reporting import INDISTINCT, ordering_verdict
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies import channel


def _run(lam: float, t: float, energy: float = 30.0, **params) -> dict:
    """A finished transit: its time and a trajectory whose rear passes the strain energy's position."""
    trajectory = {"rear_x": [-18.0, 60.0], "max_strain_energy": [energy, energy]}
    return {"params": CellChannelParams(relaxation_time=lam, **params),
            "extra": {"transit_time_min": t, "trajectory": trajectory}}


def _verdicts(times, energies=None, spread=None) -> dict:
    """The claims of four runs with ``times`` (and strain energies), and a sensitivity study whose
    one resolution setting moves the extremes' ratio by ``spread`` (relative)."""
    energies = energies or {lam: 30.0 for lam in times}
    CLAIMS.clear()
    runs = [_run(lam, t, energies[lam]) for lam, t in times.items()]
    references = [runs[0], runs[-1]]
    groups = []
    if spread is not None:
        groups = [("mesh_size", 1.6, [_run(math.inf, times[math.inf] * (1 + spread), energies[math.inf] * (1 + spread)),
                                      _run(2.0, times[2.0], energies[2.0])]),
                  ("x_start", -20.0, [_run(math.inf, 10 * times[math.inf]), _run(2.0, times[2.0])])]
    channel._claims(runs, references, groups)
    return {c.statement: c for c in CLAIMS}


TRANSIT_ORDER = ("transit time falls with λ_T: poroelastic > 17 > 5 > 2 min (the paper's mesh, Table 1's ΔP = 190 Pa, "
                 "G/ΔP = 0.75)")
ENERGY_ORDER = "lower strain energy in the narrow section for smaller λ_T (ΔP = 190 Pa)"


def test_the_paper_s_transit_times_hold_when_measured_so():
    claims = _verdicts({math.inf: 30.0, 17.0: 12.0, 5.0: 6.0, 2.0: 3.0},
                       {math.inf: 40.0, 17.0: 30.0, 5.0: 20.0, 2.0: 10.0}, spread=0.01)
    assert {c.verdict for c in claims.values()} == {"holds"} and len(claims) == 2


def test_an_ordering_within_the_resolution_s_uncertainty_is_not_distinguishable():
    # Steps of 0.1 % to 0.4 % against a resolution that moves the ratio by 0.5 %: not counted.
    claims = _verdicts({math.inf: 0.03285, 17.0: 0.03283, 5.0: 0.03281, 2.0: 0.03274},
                       {math.inf: 52.6, 17.0: 52.7, 5.0: 52.9, 2.0: 53.2}, spread=0.005)
    order = claims[TRANSIT_ORDER]
    assert order.verdict == INDISTINCT and "±0.005" in order.measured and "1.0006" in order.measured
    # The strain energy rises by 1 % overall, a step beyond the same ±0.5 %: reversed.
    assert claims[ENERGY_ORDER].verdict == "does not hold"
    # Section 4.4's transit figures are the converged section's, not the paper mesh's.
    assert not any("about 30 min" in statement for statement in claims)


def test_only_the_resolution_settings_set_the_uncertainty():
    # The x_start setting moves the ratio tenfold, but it is a detail of the model, not of the
    # resolution: the steps of 5 % count against the mesh's 1 %.
    claims = _verdicts({math.inf: 0.1158, 17.0: 0.110, 5.0: 0.105, 2.0: 0.100}, spread=0.01)
    assert claims[TRANSIT_ORDER].verdict == "holds"


def test_no_claims_from_quick_mode_s_two_cases():
    assert _verdicts({math.inf: 0.1, 2.0: 0.1}) == {}


def test_ordering_verdict_counts_a_step_only_beyond_its_uncertainty():
    assert ordering_verdict([4.0, 3.0, 2.0], 0.1) == ("holds", [4 / 3, 1.5])
    assert ordering_verdict([4.0, 3.9, 2.0], 0.1)[0] == INDISTINCT
    assert ordering_verdict([4.0, 4.5, 2.0], 0.1)[0] == "does not hold"
    assert ordering_verdict([4.0, 3.0], math.nan)[0] == "does not hold"  # no uncertainty known


def test_the_report_pool_runs_one_transit_before_boost_and_computes_each_once(monkeypatch):
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor
    from dataclasses import replace

    from comparisons import cache
    from comparisons.studies import channel as study

    running, most, calls, lock = [0], [0], [], threading.Lock()

    def fake_run(p, frames):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
            calls.append((p.relaxation_time, frames))
        time.sleep(0.05)
        with lock:
            running[0] -= 1
        return {"params": p, "frames_flag": frames}

    monkeypatch.setattr(study, "_run", fake_run)
    points = [replace(study.QUICK, relaxation_time=lam) for lam in (1.0, 2.0, 3.0, 4.0)]
    with ThreadPoolExecutor(max_workers=2) as executor:
        pool = study.TransitPool(executor, jobs=2)
        pool.prefetch([(points[0], True), (points[1], False), (points[2], False)])
        time.sleep(0.3)  # every prefetched run is done by now, one at a time
        assert most[0] == 1 and len(calls) == 3
        monkeypatch.setattr(study, "POOL", pool)
        previous = cache.use(cache.Cache(folder=None))
        try:
            # points[0] without frames is served by its run with frames; points[3] is new.
            results = study.run_all([points[0], points[1], points[3], points[3]], quick=False)
        finally:
            cache.use(previous)
    assert [r["params"].relaxation_time for r in results] == [1.0, 2.0, 4.0, 4.0]
    assert results[0]["frames_flag"] is True
    assert sorted(calls) == [(1.0, True), (2.0, False), (3.0, False), (4.0, False)]  # each once


def test_after_boost_the_report_pool_runs_on_every_core(monkeypatch):
    import threading
    import time
    from concurrent.futures import ThreadPoolExecutor
    from dataclasses import replace

    from comparisons.studies import channel as study

    running, most, lock = [0], [0], threading.Lock()

    def fake_run(p, frames):
        with lock:
            running[0] += 1
            most[0] = max(most[0], running[0])
        time.sleep(0.1)
        with lock:
            running[0] -= 1
        return {"params": p}

    monkeypatch.setattr(study, "_run", fake_run)
    with ThreadPoolExecutor(max_workers=2) as executor:
        pool = study.TransitPool(executor, jobs=2)
        pool.prefetch([(replace(study.QUICK, relaxation_time=float(k + 1)), False) for k in range(4)])
        pool.boost()
        time.sleep(0.5)
    assert most[0] == 2


def test_a_lone_run_is_made_in_the_report_s_thread_and_in_the_pool_from_a_bisection_s_thread(monkeypatch):
    import threading
    from concurrent.futures import ThreadPoolExecutor
    from dataclasses import replace

    from comparisons import cache
    from comparisons.studies import channel as study

    where = []

    def fake_run(p, frames):
        where.append((p.relaxation_time, threading.current_thread().name))
        return {"params": p}

    monkeypatch.setattr(study, "_run", fake_run)
    previous = cache.use(cache.Cache(folder=None))
    try:
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="worker") as executor:
            monkeypatch.setattr(study, "POOL", study.TransitPool(executor, jobs=1))
            study.run_all([replace(study.QUICK, relaxation_time=1.0)], quick=False)
            with ThreadPoolExecutor(max_workers=1, thread_name_prefix="bisection") as chain:
                chain.submit(study.run_all, [replace(study.QUICK, relaxation_time=2.0)], False).result()
    finally:
        cache.use(previous)
    # Not queued behind the pool's prefetched transits from the report's own thread; from a
    # bisection's thread (several may run at once) never in the report's process.
    assert where[0] == (1.0, threading.main_thread().name)
    assert where[1][0] == 2.0 and where[1][1].startswith("worker")


def _square(x: float) -> float:
    import threading
    import time

    _SQUARED.append((x, threading.current_thread().name))
    time.sleep(0.2 if x == 2.0 else 0.0)  # the worker is still on 2 when the caller asks for 3
    return x * x


_SQUARED: list = []


def test_a_prefetched_call_is_computed_once_by_a_worker_or_by_the_caller_who_finds_it_queued():
    from concurrent.futures import ThreadPoolExecutor

    from comparisons import cache
    from comparisons.studies import channel as study

    square = cache.memo(_square)
    _SQUARED.clear()
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="worker") as executor:
        pool = study.TransitPool(executor, jobs=1)
        previous = cache.use(cache.Cache(folder=None, pending=pool.claim))
        try:
            pool.prefetch_calls([(square, (2.0,)), (square, (3.0,)), (square, (3.0,))])  # one 3, not two
            assert square(3.0) == 9.0  # still queued behind 2: taken off the queue, computed here
            assert square(2.0) == 4.0  # started by the worker: its result, waited for
        finally:
            cache.use(previous)
    assert sorted(_SQUARED) == [(2.0, "worker_0"), (3.0, "MainThread")]
    # A call never prefetched is the caller's.
    assert pool.claim(square.cache_name, ((5.0,), {})) is None


def test_the_fig9_claim_s_command_gives_the_report_s_transit_to_the_last_bit(tmp_path):
    import json
    import subprocess
    import sys

    # The report runs the λ_T = 2 min case sampled every 0.005 min; its claim's command runs the
    # scene's defaults, sampled every 0.25 min.  The samples come from the dense output and the
    # transit is the located crossing, so both are the same number (the runs are reproducible:
    # test_reproducibility).
    case = next(p for p in channel._studies(False)["cases"] if p.relaxation_time == 2.0)
    assert case.output_interval != CellChannelParams().output_interval
    # In a spawned process, as the report's pool runs it: this worker's earlier tests leave
    # process-wide caches (the channels' systems) that a fresh process does not have.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        report = pool.submit(channel._run, case).result()["extra"]["transit_time_min"]
    done = subprocess.run([sys.executable, "-m", "comparisons.cli", "run", "channel", "--set", "relaxation_time=2",
                           "--no-vtk", "--quiet", "--out", str(tmp_path / "run")],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads((tmp_path / "run" / "result.json").read_text())["transit_time_min"] == report


@pytest.mark.parametrize("integrator", ["rkf45", "bdf"])
def test_an_error_in_the_right_hand_side_ends_the_report_with_the_error_code_and_caches_nothing(
        integrator, monkeypatch, tmp_path, capsys):
    """A ValueError inside the cell's right-hand side is a bug, not a transit: no cache entry holds it."""
    import comparisons.studies  # noqa: F401  (registers the sections before they are replaced)
    from comparisons import cache, report
    from comparisons.cli import EXIT_ERROR, main
    from comparisons.reporting import Section
    from lagrangian.cell import CellModel

    real = CellModel.__call__
    calls = []

    def broken(self, t, y):
        calls.append(t)
        if len(calls) > 4:  # past the start and the first step size: inside a step
            raise ValueError("injected into the right-hand side")
        return real(self, t, y)

    monkeypatch.setattr(CellModel, "__call__", broken)
    # Under bdf the error is raised inside scipy's step, which lagrangian.adaptive lets through
    # because the state was finite.
    p = CellChannelParams(mesh_size=3.0, wall_spacing=1.6, t_end=0.004, output_interval=0.002,
                          integrator=integrator)

    def cell_section(out, quick):
        channel.run_all([p], quick=True)
        return ""

    # The report with one section, which runs one coarse transit through the cell study's cache.
    monkeypatch.setattr(report, "SECTIONS", {"cell": Section("cell", "The cell", 0, cell_section)})
    folder = tmp_path / "cache"
    code = main(["report", "--quick", "--quiet", "--out", str(tmp_path / "report"), "--cache", str(folder)])
    assert code == EXIT_ERROR
    err = capsys.readouterr().err
    assert "ValueError: injected into the right-hand side" in err and err.count("\n") == 1
    assert len(calls) == 5  # the real right-hand side ran until the injected error
    assert not cache.Cache(folder / "quick").holds(channel.CACHE_NAME, (p, False))
    assert not list(folder.rglob("*.pickle"))
    assert not (tmp_path / "report").exists()
