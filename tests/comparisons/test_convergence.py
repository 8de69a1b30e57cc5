"""Orders and limits from a quantity at several resolutions (comparisons.convergence)."""

import math

import numpy as np
import pytest

from comparisons.convergence import MAX_ORDER, ORDER_STABILITY, extrapolate, richardson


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


def test_an_order_above_the_cap_is_capped_and_its_correction_grows():
    h = np.array([0.4, 0.2, 0.1])
    values = 0.0258 + 0.03 * h ** 3.0  # a third-order-looking sequence, faster than the method can be
    e = extrapolate(h, values)
    assert e.fitted_order == pytest.approx(3.0, abs=1e-9)
    assert e.order == MAX_ORDER
    # At the capped order the correction is (v2 - v1)/(2^2 - 1), more than at the fitted one.
    assert e.error == pytest.approx(abs(values[2] - values[1]) / 3.0, rel=1e-12)
    assert e.error > 0.03 * 0.1 ** 3.0


def test_three_levels_with_an_expected_order_widen_the_error_to_cover_its_limit():
    h = np.array([0.4, 0.2, 0.1])
    values = 0.0258 + 0.03 * h ** 1.5
    e = extrapolate(h, values, expected_order=1.0)
    assert e.order == pytest.approx(1.5, abs=1e-9) and e.limit == pytest.approx(0.0258, abs=1e-12)
    at_one = values[2] + (values[2] - values[1])  # Richardson at order 1, ratio 2
    assert e.expected_limit == pytest.approx(at_one, rel=1e-12)
    # The error reaches the first-order limit and that limit's own correction beyond it.
    assert e.error == pytest.approx(abs(e.limit - at_one) + abs(values[2] - values[1]), rel=1e-12)
    assert e.limit - e.error <= at_one - abs(values[2] - values[1])
    # When the fit finds the expected order, the spread vanishes and the error is the correction.
    same = extrapolate(h, 0.0258 + 0.03 * h, expected_order=1.0)
    assert same.order_spread == pytest.approx(0.0, abs=1e-15)
    assert same.error == pytest.approx(0.03 * 0.1, rel=1e-9)
    assert extrapolate(h, values).stable is None  # three levels cannot test their order


def test_four_levels_tell_an_asymptotic_ladder_from_one_that_is_not():
    h = np.array([0.8, 0.4, 0.2, 0.1])
    power = extrapolate(h, 1.0 + 0.3 * h)
    assert power.stable is True and np.allclose(power.orders, 1.0, atol=1e-9)
    # The same ladder with its coarsest level off by a second effect (an unconverged mesh, say):
    # its first triple's order departs from the second's by more than the band.
    kinked = extrapolate(h, 1.0 + 0.3 * h + np.array([0.08, 0.0, 0.0, 0.0]))
    assert kinked.stable is False and abs(kinked.orders[0] - kinked.orders[1]) > ORDER_STABILITY
    assert kinked.order == pytest.approx(1.0, abs=1e-9)  # the finest triple is still first order
