from __future__ import annotations

import math

import pytest

from iros.executor.actions import gains
from iros.executor.pid import PidGains, PidState, SettleTimer, pid_step
from iros.shared.config.executor import ExecutorSettings

pytestmark = pytest.mark.unit

GAINS = gains(ExecutorSettings())  # the shipped defaults


def rotate_onto(bearing: float, gains: PidGains, dt: float = 0.05, seconds: float = 10.0) -> list[float]:
    """A robot turning in place toward a fixed VP: its bearing falls by the yaw rate commanded."""
    state = PidState()
    errors = [bearing]
    for _ in range(int(seconds / dt)):
        state, wz = pid_step(gains, state, bearing, dt)
        bearing -= wz * dt
        errors.append(bearing)
    return errors


@pytest.mark.parametrize("start_deg", [40.0, -40.0, 5.0, -70.0])
def test_pid_converges_on_a_simulated_rotation(start_deg: float) -> None:
    errors = rotate_onto(math.radians(start_deg), GAINS)
    assert abs(errors[-1]) < math.radians(0.5)
    # no big overshoot: the error never crosses to the other side by more than 3°
    assert max(-e * math.copysign(1.0, start_deg) for e in errors) < math.radians(3.0)


def test_output_respects_the_turn_rate_limit() -> None:
    _, wz = pid_step(GAINS, PidState(), math.radians(80.0), 0.05)
    assert wz == pytest.approx(0.8)


def test_integral_is_bounded() -> None:
    state = PidState()
    for _ in range(1000):
        state, _ = pid_step(PidGains(0.0, 1.0, 0.0, 0.5, 100.0), state, 1.0, 0.1)
    assert state.integral == pytest.approx(0.5)


def test_non_finite_error_is_refused() -> None:
    with pytest.raises(ValueError, match="not finite"):
        pid_step(GAINS, PidState(), math.nan, 0.05)


def test_settle_timer_needs_continuous_alignment() -> None:
    timer = SettleTimer().update(0.01, 0.05, now=1.0)
    timer = timer.update(0.02, 0.05, now=1.4)
    assert timer.held_for(1.4) == pytest.approx(0.4)
    timer = timer.update(0.2, 0.05, now=1.5)  # knocked off: starts again
    assert timer.held_for(1.5) == 0.0
    assert timer.update(0.0, 0.05, now=2.0).held_for(2.5) == pytest.approx(0.5)
