"""PID steering: turn the camera's optical centre onto the chosen vanishing point.

The error is the VP's bearing in radians, counter-clockwise positive (a VP left of the
optical centre has a positive bearing), so the output is directly a yaw rate ``wz``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PidGains:
    kp: float
    ki: float
    kd: float
    integral_limit: float
    output_limit: float

    def __post_init__(self) -> None:
        for name in ("kp", "ki", "kd", "integral_limit", "output_limit"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"PID {name} must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class PidState:
    integral: float = 0.0
    previous_error: float | None = None


def pid_step(gains: PidGains, state: PidState, error: float, dt: float) -> tuple[PidState, float]:
    """One PID update; returns the new state and the clamped output."""
    if not math.isfinite(error):
        raise ValueError(f"PID error {error!r} is not finite")
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ValueError(f"PID dt {dt!r} must be finite and >= 0")
    integral = state.integral + error * dt
    integral = max(-gains.integral_limit, min(gains.integral_limit, integral))
    # No derivative kick on the first sample or a zero-length step.
    derivative = 0.0
    if state.previous_error is not None and dt > 0.0:
        derivative = (error - state.previous_error) / dt
    raw = gains.kp * error + gains.ki * integral + gains.kd * derivative
    output = max(-gains.output_limit, min(gains.output_limit, raw))
    if output != raw and (raw > 0) == (error > 0):
        integral = state.integral  # saturated: do not wind up further
    return PidState(integral, error), output


@dataclass(frozen=True)
class SettleTimer:
    """When the error first came within tolerance (None: not aligned now)."""

    aligned_since: float | None = None

    def update(self, error: float, tolerance: float, now: float) -> SettleTimer:
        if math.isfinite(error) and abs(error) <= tolerance:
            return self if self.aligned_since is not None else SettleTimer(now)
        return SettleTimer(None)

    def held_for(self, now: float) -> float:
        return 0.0 if self.aligned_since is None else max(0.0, now - self.aligned_since)
