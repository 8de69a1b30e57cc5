"""The cell section's claims: Fig. 9's ordering and Section 4.4's transit times, judged from the runs."""

import math

from comparisons.report import CLAIMS
from comparisons.scenes.channel import CellChannelParams
from comparisons.studies import channel


def _runs(times: dict[float, float]) -> list[dict]:
    return [{"params": CellChannelParams(relaxation_time=lam), "extra": {"transit_time_min": t}}
            for lam, t in times.items()]


def _verdicts(times, energies=()) -> dict[str, str]:
    CLAIMS.clear()
    channel._claims(_runs(times), [[channel._label(lam), 0, 0, 0, w] for lam, w in energies])
    return {c.statement: c.verdict for c in CLAIMS}


def test_the_paper_s_transit_times_hold_when_measured_so():
    verdicts = _verdicts({math.inf: 30.0, 17.0: 12.0, 5.0: 6.0, 2.0: 3.0})
    assert set(verdicts.values()) == {"holds"} and len(verdicts) == 3


def test_a_fast_poroelastic_transit_with_the_right_order_fails_the_times_but_not_the_order():
    verdicts = _verdicts({math.inf: 0.0858, 17.0: 0.0857, 5.0: 0.0851, 2.0: 0.0849},
                         energies=[(math.inf, 36.31), (17.0, 36.09), (5.0, 36.10), (2.0, 35.62)])
    assert [v for s, v in verdicts.items() if "falls with" in s] == ["holds"]
    assert [v for s, v in verdicts.items() if "30 min" in s] == ["does not hold"]
    assert [v for s, v in verdicts.items() if "order of magnitude" in s] == ["does not hold"]
    assert [v for s, v in verdicts.items() if "strain energy" in s] == ["holds in part"]  # 17 < 5


def test_no_claims_from_quick_mode_s_two_cases():
    assert _verdicts({math.inf: 0.1, 2.0: 0.1}) == {}


def test_an_order_that_a_finer_mesh_reverses_holds_only_in_part():
    CLAIMS.clear()
    times = {math.inf: 0.0859, 17.0: 0.0851, 5.0: 0.0850, 2.0: 0.0849}
    channel._claims(_runs(times), [], [("mesh_size", 1.6, 0.983), ("rtol", 1e-4, 1.005)])
    order = next(c for c in CLAIMS if "falls with" in c.statement)
    assert order.verdict == "holds in part"
    assert "reversed at mesh_size = 1.6" in order.measured and "rtol" not in order.measured.split("reversed")[1]
    CLAIMS.clear()
    channel._claims(_runs(times), [], [("rtol", 1e-4, 1.005)])
    assert next(c for c in CLAIMS if "falls with" in c.statement).verdict == "holds"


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
