from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from iros.executor.limits import STOP, LimitError, MotionLimits, Twist, apply_limits, within_limits

pytestmark = pytest.mark.unit

LIMITS = MotionLimits(max_speed_mps=0.5, max_accel_mps2=0.5, max_turn_rate_rps=0.8, max_turn_accel_rps2=3.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("field", ["vx", "vy", "wz"])
def test_non_finite_commands_are_refused_not_clamped(field: str, bad: float) -> None:
    with pytest.raises(LimitError, match=field):
        apply_limits(Twist(**{field: bad}), STOP, 0.05, LIMITS)


def test_speed_and_turn_rate_are_clamped() -> None:
    twist = STOP
    for _ in range(200):  # long enough for the ramps to finish
        twist = apply_limits(Twist(5.0, 0.0, -9.0), twist, 0.05, LIMITS)
    assert twist.vx == pytest.approx(0.5)
    assert twist.wz == pytest.approx(-0.8)


def test_diagonal_speed_is_limited_as_a_vector() -> None:
    twist = Twist(0.5, 0.5, 0.0)
    out = apply_limits(twist, twist, 0.05, LIMITS)
    assert math.hypot(out.vx, out.vy) == pytest.approx(0.5)


def test_acceleration_is_ramped_but_stopping_is_immediate() -> None:
    first = apply_limits(Twist(0.5, 0.0, 0.8), STOP, 0.1, LIMITS)
    assert first.vx == pytest.approx(0.05)  # 0.5 m/s² x 0.1 s
    assert first.wz == pytest.approx(0.3)  # 3 rad/s² x 0.1 s
    moving = Twist(0.5, 0.0, 0.8)
    assert apply_limits(STOP, moving, 0.01, LIMITS) == STOP


def test_reversing_passes_through_zero_under_the_accel_limit() -> None:
    out = apply_limits(Twist(-0.5, 0.0, 0.0), Twist(0.5, 0.0, 0.0), 0.1, LIMITS)
    assert out.vx == pytest.approx(-0.05)


def test_bad_limits_and_dt_are_refused() -> None:
    with pytest.raises(LimitError, match="max_speed_mps"):
        MotionLimits(math.nan, 1.0, 1.0, 1.0)
    with pytest.raises(LimitError, match="dt"):
        apply_limits(STOP, STOP, -1.0, LIMITS)


finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@given(st.lists(st.tuples(finite, finite, finite, st.floats(0.0, 0.5)), min_size=1, max_size=30))
def test_any_finite_sequence_stays_within_limits(steps: list[tuple[float, float, float, float]]) -> None:
    twist = STOP
    for vx, vy, wz, dt in steps:
        new = apply_limits(Twist(vx, vy, wz), twist, dt, LIMITS)
        assert within_limits(new, LIMITS)
        # speeding up never beats the acceleration limit
        if abs(new.vx) > abs(twist.vx) and new.vx * twist.vx > 0:
            assert abs(new.vx) - abs(twist.vx) <= LIMITS.max_accel_mps2 * dt + 1e-9
        twist = new
