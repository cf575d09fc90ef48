"""Speed, acceleration and turn-rate limits: the last gate before a command leaves.

A twist that is not finite is refused (:class:`LimitError`), never clamped into something
plausible; a finite one is clamped to the speed limits and, when speeding up, to the
acceleration limits. Slowing down is never rate-limited: a stop is always immediate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


class LimitError(ValueError):
    """A velocity that cannot be commanded (NaN, infinite)."""


@dataclass(frozen=True)
class Twist:
    """A body-frame velocity: vx forward and vy left in m/s, wz counter-clockwise in rad/s."""

    vx: float = 0.0
    vy: float = 0.0
    wz: float = 0.0

    def is_stop(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0


STOP = Twist()


@dataclass(frozen=True)
class MotionLimits:
    max_speed_mps: float
    max_accel_mps2: float
    max_turn_rate_rps: float
    max_turn_accel_rps2: float

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_accel_mps2", "max_turn_rate_rps", "max_turn_accel_rps2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise LimitError(f"{name} must be a positive finite number, got {value!r}")


def check_finite(twist: Twist) -> Twist:
    """Return ``twist`` or raise LimitError naming the offending component."""
    for name in ("vx", "vy", "wz"):
        value = getattr(twist, name)
        if not math.isfinite(value):
            raise LimitError(f"{name} = {value!r} is not finite; the command is refused")
    return twist


def _ramp(target: float, previous: float, max_step: float) -> float:
    # Speeding up (same sign, larger magnitude, or a sign change) is limited; slowing is not.
    if target * previous >= 0.0 and abs(target) <= abs(previous):
        return target
    start = previous if target * previous > 0.0 else 0.0
    step = target - start
    if abs(step) > max_step:
        return start + math.copysign(max_step, step)
    return target


def apply_limits(target: Twist, previous: Twist, dt: float, limits: MotionLimits) -> Twist:
    """Clamp ``target`` to the limits given the ``previous`` command ``dt`` seconds ago."""
    check_finite(target)
    check_finite(previous)
    if not (math.isfinite(dt) and dt >= 0.0):
        raise LimitError(f"dt = {dt!r} must be a finite, non-negative number of seconds")
    # Linear speed is limited as a vector so a diagonal command is not faster than a straight one.
    speed = math.hypot(target.vx, target.vy)
    scale = min(1.0, limits.max_speed_mps / speed) if speed > 0.0 else 1.0
    vx = _ramp(target.vx * scale, previous.vx, limits.max_accel_mps2 * dt)
    vy = _ramp(target.vy * scale, previous.vy, limits.max_accel_mps2 * dt)
    wz_target = max(-limits.max_turn_rate_rps, min(limits.max_turn_rate_rps, target.wz))
    wz = _ramp(wz_target, previous.wz, limits.max_turn_accel_rps2 * dt)
    return Twist(vx, vy, wz)


def within_limits(twist: Twist, limits: MotionLimits, slack: float = 1e-9) -> bool:
    """True when ``twist`` respects the speed and turn-rate limits (for checks and tests)."""
    return (
        math.hypot(twist.vx, twist.vy) <= limits.max_speed_mps + slack
        and abs(twist.wz) <= limits.max_turn_rate_rps + slack
    )
