"""The blocking section (comparisons.studies.blocking): the best reading's check against the printed bracket."""

from dataclasses import replace

from comparisons.bisection import Bracket
from comparisons.studies import blocking


def _threshold():
    p = blocking._base(False, blocking.LADDER[0], blocking.POROELASTIC)
    return blocking.Threshold(p, Bracket(34.28, 34.34, ((34.28, False), (34.34, True)), 2), 0.9)


def _run(threshold, status, transit=None, mu=30.0):
    p = replace(threshold.params, mu=mu, t_end=threshold.params.t_end * mu / threshold.params.mu)
    return {"params": p, "extra": {"status": status, "transit_time_min": transit}}


def test_the_best_reading_shares_the_threshold_only_if_it_lodges_below_and_passes_above():
    t = _threshold()
    same = blocking._best_reading_text("Pa·min, paper, ucm", [_run(t, "did_not_pass"), _run(t, "passed", 61.3)], t)
    assert "threshold is the printed reading's" in same and "61.3 min" in same and "60 times" in same
    both = blocking._best_reading_text("Pa·min, paper, ucm", [_run(t, "passed", 50.0), _run(t, "passed", 40.0)], t)
    assert "not the printed reading's bracket" in both
    assert "not checked" in blocking._best_reading_text("x", [], t)


def _fake_runs(monkeypatch, threshold_of, log):
    """``run_all`` replaced by a model whose cell passes above ``threshold_of(p)``, logging each round."""
    def run_all(points, quick):
        log.append([p.pressure_drop for p in points])
        return [{"params": p, "extra": {"status": "passed" if p.pressure_drop > threshold_of(p) else "did_not_pass",
                                        "transit_time_min": 1.0}} for p in points]

    monkeypatch.setattr(blocking, "run_all", run_all)


def test_a_full_report_s_bisection_tries_the_same_drives_on_any_machine(monkeypatch):
    import comparisons.sweep

    p = blocking._base(False, blocking.LADDER[0], blocking.POROELASTIC)
    brackets = []
    for cores in (1, 2, 8):
        monkeypatch.setattr(comparisons.sweep, "default_jobs", lambda cores=cores: cores)
        log = []
        _fake_runs(monkeypatch, lambda q: 34.3, log)
        brackets.append((blocking.threshold(p, 28.0, 42.0, quick=False).bracket, log))
    assert brackets[0] == brackets[1] == brackets[2]
    # Rounds of PER_ROUND interior values after the two ends, narrowing to the section's tolerance.
    bracket, log = brackets[0]
    assert [len(r) for r in log[1:]] == [blocking.PER_ROUND] * (len(log) - 1) and bracket.lower < 34.3 < bracket.upper
    assert bracket.relative_width <= blocking.TOLERANCE


def test_the_ladders_side_by_side_give_the_brackets_of_the_ladders_in_turn(monkeypatch):
    monkeypatch.setattr(blocking, "exact_threshold", lambda p: 10.0 + p.mesh_size + (p.contact == "barrier"))
    # Each body's threshold from its own parameters: what a chain tries depends on its outcomes only.
    model = (lambda p: 0.93 * blocking.exact_threshold(p) if p.shear_modulus < 1 else 30.0 + p.mesh_size)
    _fake_runs(monkeypatch, model, [])
    side_by_side = blocking.ladders(quick=False)
    monkeypatch.setattr(blocking, "ladders", lambda quick: (blocking.membrane_ladder(quick),
                                                            blocking.poroelastic_ladder(quick)))
    in_turn = blocking.ladders(quick=False)
    assert side_by_side == in_turn
    assert len(side_by_side[1]) == len(blocking.LADDER) and all(t.bracket for t in side_by_side[1])


def test_a_failing_chain_s_error_reaches_the_section_and_a_stopped_chain_starts_no_round(monkeypatch):
    import threading

    import pytest

    started = threading.Event()

    def run_all(points, quick):
        if points[0].shear_modulus >= 1:  # the poroelastic chain fails once the others run
            started.wait(5.0)
            raise ZeroDivisionError("a bug in a run")
        started.set()
        return [{"params": p, "extra": {"status": "passed" if p.pressure_drop > 11 else "did_not_pass",
                                        "transit_time_min": 1.0}} for p in points]

    monkeypatch.setattr(blocking, "run_all", run_all)
    monkeypatch.setattr(blocking, "exact_threshold", lambda p: 10.0)
    with pytest.raises(ZeroDivisionError):
        blocking.ladders(quick=False)
    stop = threading.Event()
    stop.set()
    p = blocking._base(False, blocking.LADDER[0], blocking.MEMBRANE_ONLY, "frictionless")
    with pytest.raises(blocking._Abandoned):
        blocking.threshold(p, 9.0, 12.0, quick=False, stop=stop)
