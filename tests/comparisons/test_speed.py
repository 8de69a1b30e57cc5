"""Speed against accuracy: Pareto fronts and the fastest configuration for a target error."""

import numpy as np

from comparisons.speed import decade_targets, fastest_for_targets, pareto_front


def _dominated_brute_force(cost, error):
    n = len(cost)
    return np.array([
        any(cost[j] <= cost[i] and error[j] <= error[i] and (cost[j] < cost[i] or error[j] < error[i])
            for j in range(n))
        for i in range(n)
    ])


def test_pareto_front_keeps_exactly_the_non_dominated_points():
    cost = np.array([1.0, 2.0, 3.0, 4.0, 2.0, 5.0])
    error = np.array([5.0, 3.0, 4.0, 1.0, 3.0, 1.0])
    # (3, 4) is beaten by (2, 3); (5, 1) by (4, 1), equal error, lower cost; the duplicated
    # (2, 3) beats neither copy of itself, so both stay.
    np.testing.assert_array_equal(pareto_front(cost, error), [True, True, False, True, True, False])
    rng = np.random.default_rng(3)
    cost, error = rng.integers(0, 8, 60).astype(float), rng.integers(0, 8, 60).astype(float)  # many ties
    np.testing.assert_array_equal(pareto_front(cost, error), ~_dominated_brute_force(cost, error))


def test_fastest_for_target_picks_the_cheapest_point_at_or_below_each_target():
    labels = ["a", "b", "c", "d"]
    wall = [1.0, 2.0, 0.5, 4.0]
    error = [1e-2, 1e-3, 5e-2, 1e-5]
    rows = fastest_for_targets(labels, wall, error, [1e-1, 1e-2, 1e-4, 1e-6])
    assert [r[1] for r in rows] == ["c", "a", "d", "none reaches it"]
    assert rows[1][2:] == [1.0, 1e-2]  # equality counts as reaching the target


def test_fastest_for_target_ignores_failed_points():
    rows = fastest_for_targets(["blow-up", "ok"], [0.1, 1.0], [np.nan, 1e-3], [1e-2])
    assert rows[0][1] == "ok"


def test_decade_targets_span_the_measured_errors():
    assert decade_targets([3e-2, 4e-4, 2e-5]) == [1e-2, 1e-3, 1e-4]
    assert decade_targets([np.nan, 0.0]) == []
    assert len(decade_targets(np.logspace(-1, -12, 12), n=4)) <= 4


def test_decade_targets_within_one_decade_is_reachable():
    assert decade_targets([3e-3, 5e-3]) == [1e-2]
