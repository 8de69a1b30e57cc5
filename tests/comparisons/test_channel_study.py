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
