"""Safety rules that sit above every decision (DESIGN.md §5).

- Protective stop (IEC 60204-1 category 2, Nav2's collision monitor): a front ultrasonic
  range under ``stop_distance_m`` stops motion toward the obstacle; rotating in place and
  backing off (rear sensors clear) stay allowed, and forward motion resumes by itself once
  the range exceeds the stop distance by ``estop_clear_margin_m`` (hysteresis). Nothing
  latches: the controller's recovery (back off, rotate, ask again) handles a lasting block.
- E-stop latches: an EStop *decision* or an operator e-stop, until an operator reset.
  ``estop_requires_reset`` turns a range reading into a latched e-stop as well (the old
  behaviour). No decision clears an e-stop.
- Deadman: the watched inputs (decisions, perception heartbeats) must be fresh
  (``deadman_mode``: any or all of them), otherwise stop.
- Liveliness: every required service must hold its token, otherwise stop.
- Range timeout (optional): no range reading for ``range_timeout_s`` -> stop.
- Turnover: while System Two thinks, stop or creep (``turnover_behaviour``).

The verdict ranks estop > stop > protect > creep > go; a stop pauses the running action, it
does not abandon it, so the robot continues once its inputs are back. All times are the
caller's monotonic clock.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Literal

from iros.executor.limits import STOP, Twist
from iros.shared.config.executor import ExecutorSettings
from iros.shared.messages import RangeReading

Mode = Literal["go", "creep", "protect", "stop", "estop"]


@dataclass(frozen=True)
class SafetyState:
    estop: bool = False
    estop_cause: Literal["", "range", "decision", "operator"] = ""
    nearest_m: float = math.inf
    rear_m: float = math.inf  # nearest back-sensor range
    blocked: bool = False  # protective stop: an obstacle ahead under the stop distance
    range_at: float | None = None
    decision_at: float | None = None
    scene_at: float | None = None
    alive: frozenset[str] = frozenset()
    turnover: bool = False
    side_ranges: tuple[tuple[str, float], ...] = ()  # the latest reading, for centring


@dataclass(frozen=True)
class Verdict:
    mode: Mode
    reason: str = ""
    speed_scale: float = 1.0  # slow-down as an obstacle approaches (1: no limit)

    @property
    def moving_allowed(self) -> bool:
        return self.mode in ("go", "creep", "protect")


def nearest_range(reading: RangeReading, sensors: list[str] | None) -> float:
    """The closest range among the sensors that may e-stop (all when ``sensors`` is None).

    A reading that has none of the named sensors falls back to all of its sensors: a
    misnamed sensor must not switch the e-stop off.
    """
    return nearest_of(reading.ranges_m, sensors)


def nearest_of(ranges: Mapping[str, float], sensors: list[str] | None) -> float:
    """:func:`nearest_range` on a plain sensor -> range mapping (what a behaviour sees)."""
    values = [v for k, v in ranges.items() if sensors is None or k in sensors]
    if not values:
        values = list(ranges.values())
    return min(values, default=math.inf)


def lateral_offset(ranges: dict[str, float], settings: ExecutorSettings) -> float | None:
    """How far right of the corridor centre the robot is (m), from the side sensors; None when
    centring is off, a side sensor is missing, or a side is open (a junction, a door)."""
    if not settings.centring_sensors:
        return None
    left_name, right_name = settings.centring_sensors
    left, right = ranges.get(left_name), ranges.get(right_name)
    if left is None or right is None:
        return None
    if max(left, right) > settings.centring_max_range_m:
        return None
    return (left - right) / 2.0


def side_walls(
    ranges: Mapping[str, float], settings: ExecutorSettings, opening: Sequence[str] = ()
) -> dict[str, float]:
    """The side walls' distances from the cameras by side ("left", "right"): the side sensor's
    range plus range_sensor_offset_m, for a side whose wall goes on ahead (no opening beside or
    ahead, openings_ahead): a plate seen ahead on that side hangs on it, not on a side arm's wall
    seen through a mouth (signless crossing: placed on the corridor's wall, 4.1 m off).
    ``opening``: openings_ahead of the same ranges."""
    if not settings.centring_sensors:
        return {}
    out: dict[str, float] = {}
    for side, name in zip(("left", "right"), settings.centring_sensors, strict=True):
        value = ranges.get(name)
        if value is not None and value <= settings.centring_max_range_m and side not in opening:
            out[side] = min(100.0, value + settings.range_sensor_offset_m)
    return out


def openings_ahead(
    ranges: Mapping[str, float], settings: ExecutorSettings
) -> list[Literal["left", "right"]] | None:
    """The sides ("left", "right") where the diagonal sensor reads past the point its ray would
    cross the side wall the side sensor measures (an opening ahead there), or where the side
    sensor itself reads open (one beside); None when a sensor of the pair is missing or off."""
    if not settings.diagonal_sensors or not settings.centring_sensors:
        return None
    out: list[Literal["left", "right"]] = []
    bearing = math.radians(settings.diagonal_bearing_deg)
    sides: tuple[Literal["left", "right"], ...] = ("left", "right")
    for side, diag_name, side_name in zip(
        sides, settings.diagonal_sensors, settings.centring_sensors, strict=True
    ):
        diag, lateral = ranges.get(diag_name), ranges.get(side_name)
        if diag is None or lateral is None:
            return None
        # the wall at `lateral` crosses a ray at this bearing lateral / sin(bearing) away
        if (
            lateral > settings.centring_max_range_m
            or diag > lateral / math.sin(bearing) + settings.diagonal_margin_m
        ):
            out.append(side)
    return out


def observe_range(
    state: SafetyState, reading: RangeReading, now: float, settings: ExecutorSettings
) -> SafetyState:
    nearest = nearest_range(reading, settings.estop_sensors)
    rear = min((v for k, v in reading.ranges_m.items() if k in settings.back_sensors), default=math.inf)
    blocked = nearest < settings.stop_distance_m or (state.blocked and not _clear(nearest, settings))
    state = replace(
        state,
        nearest_m=nearest,
        rear_m=rear,
        blocked=blocked,
        range_at=now,
        side_ranges=tuple(sorted(reading.ranges_m.items())),
    )
    if settings.estop_requires_reset and nearest < settings.stop_distance_m and not state.estop:
        return replace(state, estop=True, estop_cause="range")
    return state


def _clear(nearest: float, settings: ExecutorSettings) -> bool:
    return nearest >= settings.stop_distance_m + settings.estop_clear_margin_m


def protect(twist: Twist, state: SafetyState, settings: ExecutorSettings) -> Twist:
    """The part of ``twist`` a protective stop allows: no motion toward the obstacle ahead;
    rotating in place is allowed (a round base sweeps no new floor), backing off only while the
    rear sensors are clear. A forward command is stopped whole (not turned into a rotation)."""
    if twist.vx < 0.0 and not (settings.back_sensors and state.rear_m >= settings.stop_distance_m):
        return STOP
    if state.blocked and (twist.vx > 0.0 or twist.vy != 0.0):
        return STOP
    return twist


def clears(state: SafetyState, settings: ExecutorSettings) -> bool:
    """Whether the range would let a range e-stop go (ignoring the operator reset)."""
    return _clear(state.nearest_m, settings)


def try_clear(state: SafetyState, settings: ExecutorSettings, *, reset: bool) -> tuple[SafetyState, bool]:
    """Clear the e-stop if the rules allow; returns (state, whether a reset was ignored)."""
    if not state.estop:
        return state, False
    if state.estop_cause in ("decision", "operator"):
        if reset and clears(state, settings):
            return replace(state, estop=False, estop_cause=""), False
        return state, reset
    if not clears(state, settings):
        return state, reset  # a reset while the obstacle is still there does nothing
    if settings.estop_requires_reset and not reset:
        return state, False
    return replace(state, estop=False, estop_cause=""), False


def latch_decision_estop(state: SafetyState) -> SafetyState:
    return replace(state, estop=True, estop_cause="decision")


def latch_operator_estop(state: SafetyState) -> SafetyState:
    """An operator or hardware e-stop input: latches until an operator reset."""
    return replace(state, estop=True, estop_cause="operator")


def _fresh(at: float | None, now: float, timeout: float) -> bool:
    return at is not None and now - at <= timeout


def verdict(state: SafetyState, now: float, settings: ExecutorSettings) -> Verdict:
    """What the base may do now."""
    if state.estop:
        if state.estop_cause == "decision":
            return Verdict("estop", "e-stop decision: waiting for an operator reset")
        if state.estop_cause == "operator":
            return Verdict("estop", "operator e-stop: waiting for an operator reset (iros estop-reset)")
        if clears(state, settings):
            return Verdict("estop", "e-stop: range clear, waiting for an operator reset")
        return Verdict(
            "estop", f"e-stop: obstacle at {state.nearest_m:.2f} m < {settings.stop_distance_m:g} m"
        )
    if settings.range_timeout_s is not None and not _fresh(state.range_at, now, settings.range_timeout_s):
        return Verdict("stop", f"no ultrasonic range for {settings.range_timeout_s:g} s")
    missing = sorted(set(settings.required_services) - state.alive)
    if missing:
        return Verdict("stop", f"required service(s) not alive: {', '.join(missing)}")
    watched = {"decision": state.decision_at, "scene": state.scene_at}
    fresh = {name: _fresh(watched[name], now, settings.deadman_s) for name in settings.deadman_inputs}
    ok = any(fresh.values()) if settings.deadman_mode == "any" else all(fresh.values())
    if not ok:
        silent = ", ".join(sorted(n for n, f in fresh.items() if not f))
        return Verdict("stop", f"deadman: no {silent} for {settings.deadman_s:g} s")
    scale = 1.0
    span = settings.slowdown_distance_m - settings.stop_distance_m
    if span > 0.0 and state.nearest_m < settings.slowdown_distance_m:
        scale = (state.nearest_m - settings.stop_distance_m) / span
        scale = max(settings.slowdown_min_frac, min(1.0, scale))
    if state.turnover:
        if settings.turnover_behaviour == "creep" and not state.blocked:
            return Verdict("creep", "turnover: creeping while System Two thinks", scale)
        return Verdict("stop", "turnover: waiting for System Two")
    if state.blocked:
        return Verdict(
            "protect",
            f"protective stop: obstacle at {state.nearest_m:.2f} m < {settings.stop_distance_m:g} m",
            scale,
        )
    return Verdict("go", "", scale)
