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
