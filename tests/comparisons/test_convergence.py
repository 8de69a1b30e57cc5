"""Orders and limits from a quantity at several resolutions (comparisons.convergence)."""

import math

import numpy as np
import pytest

from comparisons.convergence import extrapolate, richardson


def test_richardson_removes_an_error_of_the_order_it_is_given():
    for order in (1.0, 2.0):
        for ratio in (2.0, 1.5):
            coarse, fine = 0.3 + 0.8 * (0.1 * ratio) ** order, 0.3 + 0.8 * 0.1 ** order
            limit, left = richardson(coarse, fine, order, ratio=ratio)
            assert limit == pytest.approx(0.3, abs=1e-14)
            assert left == pytest.approx(0.8 * 0.1 ** order, rel=1e-12)  # the fine value's own error


@pytest.mark.parametrize("order", [1.0, 1.55, 2.0])
def test_three_levels_recover_the_order_and_the_limit_of_a_power_law_error(order):
    h = np.array([0.4, 0.2, 0.1])
    values = 0.0258 + 0.03 * h ** order  # a transit converging at this order from above
    e = extrapolate(h, values)
    # A pure power law: the order and the limit are exact to round-off.
    assert e.order == pytest.approx(order, abs=1e-9)
    assert e.limit == pytest.approx(0.0258, abs=1e-12)
    assert e.error == pytest.approx(0.03 * 0.1 ** order, rel=1e-9)
    assert e.finest_change == pytest.approx(abs(values[2] / values[1] - 1.0), rel=1e-12)


def test_a_ladder_whose_changes_do_not_fall_has_no_order_and_keeps_its_last_change_as_error():
    for values in ([1.0, 0.9, 0.95], [1.0, 0.99, 0.95]):  # a change of sign; a change that grows
        e = extrapolate([0.4, 0.2, 0.1], values)
        assert math.isnan(e.order) and e.limit == values[-1]
        assert e.error == pytest.approx(abs(values[-1] - values[-2]), rel=1e-12)
    missing = extrapolate([0.4, 0.2, 0.1], [math.nan, 0.96, 0.95])  # a run that failed
    assert math.isnan(missing.order) and missing.limit == 0.95


def test_two_levels_give_the_finest_value_and_its_change():
    e = extrapolate([0.2, 0.1], [1.0, 0.98])
    assert math.isnan(e.order) and e.limit == 0.98 and e.error == pytest.approx(0.02)
    assert e.finest_change == pytest.approx(0.02)
    with pytest.raises(ValueError):
        extrapolate([0.1], [1.0])
