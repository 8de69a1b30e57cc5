"""A NumericalFailure carries the integrator's last accepted step, whatever raised it."""

import numpy as np
import pytest

from lagrangian.adaptive import ADAPTIVE, integrate_adaptive
from lagrangian.diagnostics import NumericalFailure
from lagrangian.integrators import INTEGRATORS, integrate


def _decay(t, y):
    return -y


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
@pytest.mark.parametrize("where", ["check", "rhs"])
def test_fixed_steps_hand_over_the_last_step_that_passed(name, where):
    # dt = 0.1 and outputs at 0, 1, 2: whatever fails just past t = 0.36 fails in a step
    # that starts at 0.3 or 0.4, long after the last output time, t = 0.
    failed = []

    def rhs(t, y):
        if where == "rhs" and t > 0.36:
            failed.append(t)
            raise NumericalFailure(f"blow-up at t = {t:.6g}")
        return -y

    def check(t, y):
        if where == "check" and t > 0.36:
            failed.append(t)
            raise NumericalFailure(f"inverted triangle at t = {t:.6g}")

    with pytest.raises(NumericalFailure) as caught:
        integrate(rhs, np.array([1.0]), np.array([0.0, 1.0, 2.0]), 0.1, INTEGRATORS[name],
                  jacobian=np.array([[-1.0]]), check=check)
    failure = caught.value
    assert failure.t_last == pytest.approx(0.3) or failure.t_last == pytest.approx(0.4)
    assert failure.t_last <= failed[0] <= failure.t_last + 0.1 + 1e-12  # within one step
    assert failure.y_last[0] == pytest.approx(np.exp(-failure.t_last), rel=5e-2)  # Euler: 2 %


@pytest.mark.parametrize("name", sorted(ADAPTIVE))
def test_adaptive_steps_hand_over_the_last_accepted_step(name):
    accepted = []

    def check(t, y):
        if t > 0.5:
            raise NumericalFailure(f"membrane crossed a channel wall at t = {t:.6g}")
        accepted.append((t, y.copy()))

    with pytest.raises(NumericalFailure) as caught:
        integrate_adaptive(_decay, np.array([1.0, 2.0]), np.array([0.0, 10.0]), scheme=name, rtol=1e-6,
                           atol=1e-9, dt_min=1e-12, check=check, jacobian=np.array([[-1.0, 0.0], [0.0, -1.0]]))
    failure = caught.value
    t_failed = float(str(failure).rsplit("= ", 1)[1])
    assert failure.t_last == accepted[-1][0] < 0.5 < t_failed
    np.testing.assert_array_equal(failure.y_last, accepted[-1][1])
    # Within one step of the message's time: the step after the last one is at most 5 times longer.
    assert t_failed - failure.t_last <= 5.0 * (accepted[-1][0] - accepted[-2][0]) + 1e-12


def test_a_failure_before_any_step_hands_over_the_initial_state():
    def check(t, y):
        raise NumericalFailure("at once")

    with pytest.raises(NumericalFailure) as caught:
        integrate_adaptive(_decay, np.array([3.0]), np.array([1.0, 2.0]), scheme="rkf45", rtol=1e-6, atol=1e-9,
                           dt_min=1e-12, check=check)
    assert caught.value.t_last == 1.0 and caught.value.y_last.tolist() == [3.0]


def test_a_step_collapse_hands_over_the_state_it_collapsed_at():
    # y' = y^2 from 1 blows up at t = 1: the step collapses just before, where y is huge.
    with pytest.raises(NumericalFailure, match="step size collapsed at t = ") as caught:
        integrate_adaptive(lambda t, y: y * y, np.array([1.0]), np.array([0.0, 2.0]), scheme="rkf45",
                           rtol=1e-6, atol=1e-9, dt_min=1e-9)
    t_message = float(str(caught.value).split("at t = ")[1].split(":")[0])
    assert caught.value.t_last == pytest.approx(t_message, abs=1e-5)
    assert 1e3 < caught.value.y_last[0] < np.inf  # the state near the blow-up, not y(0) = 1
