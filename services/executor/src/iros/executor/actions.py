"""The built-in behaviours of the paper's action set (paper §4.3).

- Forward: steer onto the oldest stable VP with the PID and drive; it never ends by itself.
- CW(N) / CCW(N): for a turn into a side corridor (N >= 60°, side sensors configured), first
  drive on until that side's sensor has read open for ``turn_entry_m``; then rotate by
  commanded-yaw integration; near N, pick the rightmost (CW) or leftmost (CCW) stable VP and
  align onto it; succeed once aligned for ``pid.settle_s``.
- TurnBack: the same around 180° ± 20°, picking a VP first seen after the halfway point.
- Idle (arrived) and Hold: stand still.
- Recovery (started by the controller when a protective stop has blocked forward motion for
  ``recovery_after_s``): back off ``recovery_backoff_m``, rotate ``recovery_rotate_deg``
  toward the more open side, then Hold for a new decision.

A turn reconciles where it was decided with where the robot is (odometry): a junction it has
already passed (the turn's side sensor read an opening since that scene and reads a wall now)
is backed up to, and so is the branch's centre line when the turn starts past it (the
decision came late, inside the mouth); with no fresh side ranges it holds; an opening that
never comes fails the turn into Hold (a new decision) instead of a turn into the wall.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Literal

from iros.executor.fsm import ActionRegistry, ActionRequest, Outcome, Status, StepContext
from iros.executor.limits import STOP, Twist
from iros.executor.pid import PidGains, PidState, SettleTimer, pid_step
from iros.executor.safety import nearest_of
from iros.executor.vp_tracker import SelectionRule, VpTrack, select_track
from iros.shared.config.executor import ExecutorSettings


def gains(settings: ExecutorSettings) -> PidGains:
    p = settings.pid
    return PidGains(p.kp, p.ki, p.kd, p.integral_limit, settings.max_turn_rate_rps)


def _usable(track: VpTrack | None, ctx: StepContext) -> bool:
    return track is not None and track.misses <= ctx.settings.vp.max_misses


def steering_error(track: VpTrack, max_abs: float) -> float | None:
    """The bearing to steer out, or None when it is not a usable number (counted upstream)."""
    if not math.isfinite(track.bearing) or abs(track.bearing) > max_abs:
        return None
    return track.bearing


RECOVER = "recover"  # the controller's own action for a lasting protective stop (not on the wire)

# Bearings beyond this are not steerable whatever the camera (a VP behind the robot).
MAX_STEER_RAD = math.radians(80.0)


class StandStill:
    """Idle (arrived) and Hold: zero velocity, never finishes by itself."""

    def __init__(self, state: str) -> None:
        self.state = state

    def start(self, request: ActionRequest, ctx: StepContext) -> None:
        return None

    def step(self, memory: None, request: ActionRequest, ctx: StepContext) -> Outcome:
        return Outcome(None, STOP, Status.RUNNING, 1.0 if self.state == "Idle" else 0.0)


@dataclass(frozen=True)
class ForwardMemory:
    track_id: int | None = None
    pid: PidState = field(default_factory=PidState)


class Forward:
    state = "Forward"

    def start(self, request: ActionRequest, ctx: StepContext) -> ForwardMemory:
        return ForwardMemory()

    def step(self, memory: ForwardMemory, request: ActionRequest, ctx: StepContext) -> Outcome:
        s = ctx.settings
        track = ctx.tracker.get(memory.track_id)
        if not _usable(track, ctx):
            track = select_track(ctx.tracker, "oldest", s.vp)
        if track is None:
            note = (
                f"forward {ctx.distance:.1f} m, no stable VP: straight at {s.forward_blind_speed_mps:g} m/s"
            )
            return Outcome(ForwardMemory(), Twist(s.forward_blind_speed_mps, 0.0, 0.0), note=note)
        error = steering_error(track, MAX_STEER_RAD)
        if error is None:
            return Outcome(ForwardMemory(), STOP, note="VP bearing out of range", rejects=("bad_steering",))
        if ctx.lateral is not None and math.isfinite(ctx.lateral):
            # Aim at the centre line a look-ahead in front rather than at the VP itself: heading
            # alone keeps the robot parallel to the walls, this brings it back to the middle.
            lateral = max(-1.0, min(1.0, ctx.lateral))
            error += math.atan2(lateral, s.centring_lookahead_m)
        pid, wz = pid_step(gains(s), memory.pid if memory.track_id == track.id else PidState(), error, ctx.dt)
        slow = max(0.0, 1.0 - abs(error) / math.radians(s.forward_slowdown_deg))
        vx = s.forward_speed_mps * slow
        note = f"forward {ctx.distance:.1f} m on VP {track.id} ({math.degrees(error):+.1f}°)"
        return Outcome(ForwardMemory(track.id, pid), Twist(vx, 0.0, wz), note=note)


Phase = Literal["enter", "rotate", "capture", "align"]
ENTRY_MIN_DEG = 60.0  # turns this large go into a side corridor; smaller ones are heading corrections
STARTING_M = 0.3  # a turn driven less than this is still starting: reconciling with its decision is due


@dataclass(frozen=True)
class TurnMemory:
    phase: Phase = "rotate"
    back_limit_m: float | None = None  # backing up to a passed junction: at most this far
    overshoot_m: float | None = None  # started past the opening's centre line: back this far first
    yaw0: float = 0.0  # ctx.yaw when the rotation began (the entry drive may steer a little)
    drive: ForwardMemory = field(default_factory=ForwardMemory)
    track_id: int | None = None
    pid: PidState = field(default_factory=PidState)
    settle: SettleTimer = field(default_factory=SettleTimer)
    halfway_at: float | None = None
    align_started: float | None = None


class Turn:
    """Rotate toward a target angle, then close the loop on a VP chosen by ``rule``."""

    def __init__(
        self, state: str, direction: int, rule: SelectionRule, fixed_deg: float | None = None
    ) -> None:
        if direction not in (1, -1):
            raise ValueError("direction is +1 (counter-clockwise) or -1 (clockwise)")
        self.state = state
        self.direction = direction
        self.rule = rule
        self.fixed_deg = fixed_deg

    def target_deg(self, request: ActionRequest, settings: ExecutorSettings) -> float:
        if self.fixed_deg is not None:
            return self.fixed_deg
        if request.degrees is None:
            raise ValueError(f"{request.name} needs degrees")
        return request.degrees

    def tolerance_deg(self, settings: ExecutorSettings) -> float:
        if self.rule == "newest":
            return settings.turn_back_tolerance_deg
        return settings.capture_window_deg

    def start(self, request: ActionRequest, ctx: StepContext) -> TurnMemory:
        s = ctx.settings
        enters = (
            self.rule != "newest"
            and s.turn_entry_m > 0.0
            and len(s.centring_sensors) == 2
            and self.target_deg(request, s) >= ENTRY_MIN_DEG
        )
        return TurnMemory(phase="enter" if enters else "rotate", yaw0=ctx.yaw)

    def _turned(self, ctx: StepContext, memory: TurnMemory) -> float:
        return math.degrees(self.direction * (ctx.yaw - memory.yaw0))

    def _enter(self, memory: TurnMemory, ctx: StepContext) -> Outcome | None:
        """Drive on until the opening on the turn's side is beside the robot (its side sensor
        has read open for ``turn_entry_m``), so the turn happens on the branch's centre line
        and not at the mouth's edge, facing the wall; back up to it when it was passed since
        the turn was decided. None once it is time to rotate."""
        s = ctx.settings
        side = "left" if self.direction == 1 else "right"
        sensor = s.centring_sensors[0 if self.direction == 1 else 1]
        if ctx.side_open_m is None:
            return Outcome(memory, STOP, note=f"entering: no fresh {sensor} range, holding")
        opened = ctx.side_open_m.get(sensor)
        if opened is not None and opened >= s.turn_entry_m:
            return self._centre_line(memory, opened, ctx, side)
        if memory.overshoot_m is not None:
            return None  # backed to the mouth's near edge already (not expected within the bound)
        if memory.back_limit_m is not None:
            backed = -ctx.distance
            if not can_back(ctx):
                if opened is not None:
                    return None
                return self._no_opening(memory, f"cannot back up to the {side} opening (rear blocked)")
            if backed >= memory.back_limit_m:
                if opened is not None:
                    return None  # inside the opening, if not yet on its centre line
                return self._no_opening(memory, f"backed {backed:.1f} m and found no opening on the {side}")
            where = "wall" if opened is None else f"open for {opened:.2f} m"
            note = f"backing to the passed {side} opening: {sensor} side {where}, backed {backed:.1f} m"
            return Outcome(memory, Twist(-s.reverse_speed_mps, 0.0, 0.0), note=note)
        since = ctx.since_decision_m
        seen = ctx.opened_since_decision
        behind = since is not None and since > s.reconcile_tolerance_m
        passed = opened is None and seen is not None and sensor in seen
        unknown = opened is None and seen is None and behind
        # only as the turn starts: a late decision, not an opening the entry drive went by
        starting = ctx.distance < STARTING_M
        if (passed or unknown) and s.reconcile_max_backup_m > 0.0 and starting and can_back(ctx):
            assert since is not None or passed
            limit = min(s.reconcile_max_backup_m, (since or 0.0) + s.turn_entry_m)
            backing = replace(memory, back_limit_m=limit)
            why = "passed since it was decided" if passed else f"decided {since:.1f} m back"
            note = f"backing to the {side} opening ({why}), at most {limit:.1f} m"
            return Outcome(backing, Twist(-s.reverse_speed_mps, 0.0, 0.0), note=note)
        if passed and not can_back(ctx):  # driving on would not find it either
            return self._no_opening(memory, f"the {side} opening is behind and the rear is blocked")
        if front_blocked(ctx):
            # The entry drive cannot go on (a wall or an obstacle ahead): the protective stop
            # would hold it for good. Rotate here when the side is open (in place is allowed
            # while blocked), otherwise there is no opening to reach this way.
            if opened is not None:
                return None
            return self._no_opening(memory, f"blocked ahead before any opening on the {side}")
        approach = since if since is not None else ctx.distance  # from where the turn was decided
        if approach >= s.turn_approach_max_m:
            if opened is not None:
                return None  # in the opening, short of its centre line: turn here
            return self._no_opening(
                memory, f"no opening on the {side} within {approach:.1f} m of where the turn was decided"
            )
        drive = Forward().step(memory.drive, ActionRequest("forward", None, None), ctx)
        where = "wall" if opened is None else f"open for {opened:.2f} m"
        note = f"entering: {sensor} side {where}, driven {ctx.distance:.1f} m"
        return Outcome(replace(memory, drive=drive.memory), drive.twist, note=note, rejects=drive.rejects)

    def _centre_line(self, memory: TurnMemory, opened: float, ctx: StepContext, side: str) -> Outcome | None:
        """Inside the opening: rotate here, unless the turn starts past the branch's centre line
        (the decision came late: the side has read open for more than ``turn_entry_m``). Then
        back up first, to the centre line but never behind where the turn was decided (a wide
        opening beside the robot for a while is no reason to go back), at most
        ``reconcile_max_backup_m``; up to ``turn_centre_tolerance_m`` past it is on it. None
        once it is time to rotate."""
        s = ctx.settings
        if memory.overshoot_m is None:
            since = ctx.since_decision_m
            starting = ctx.distance < STARTING_M  # the entry drive's own stop is on the line already
            if since is None or not starting:
                return None
            over = min(opened - s.turn_entry_m, since, s.reconcile_max_backup_m)
            if over <= s.turn_centre_tolerance_m:
                return None
            memory = replace(memory, overshoot_m=over)
        backed = -ctx.distance
        if backed >= memory.overshoot_m or not can_back(ctx):
            return None
        note = f"backing to the {side} opening's centre line: {backed:.2f}/{memory.overshoot_m:.2f} m"
        return Outcome(memory, Twist(-s.reverse_speed_mps, 0.0, 0.0), note=note)

    def _no_opening(self, memory: TurnMemory, why: str) -> Outcome:
        return Outcome(memory, STOP, Status.FAILED, 0.0, f"{why}: not turning into a wall; asking again")

    def _pick(self, memory: TurnMemory, target: float, ctx: StepContext) -> VpTrack | None:
        """A stable track that ends the turn within tolerance of the target, by the rule."""
        s = ctx.settings
        turned = self._turned(ctx, memory)
        tol = self.tolerance_deg(s)
        tracker = ctx.tracker
        feasible = tuple(
            t
            for t in tracker.tracks
            if math.isfinite(t.bearing)
            and abs(turned + self.direction * math.degrees(t.bearing) - target) <= tol
        )
        born_after = memory.halfway_at if self.rule == "newest" else None
        if self.rule == "newest" and born_after is None:
            return None
        return select_track(replace(tracker, tracks=feasible), self.rule, s.vp, born_after=born_after)

    def step(self, memory: TurnMemory, request: ActionRequest, ctx: StepContext) -> Outcome:
        s = ctx.settings
        target = self.target_deg(request, s)
        if memory.phase == "enter":
            entering = self._enter(memory, ctx)
            if entering is not None:
                return entering
            memory = replace(memory, phase="rotate", yaw0=ctx.yaw)
        turned = self._turned(ctx, memory)
        progress = max(0.0, min(1.0, turned / target))
        if memory.halfway_at is None and turned >= target / 2.0:
            memory = replace(memory, halfway_at=ctx.now)
        rate = self.direction * s.turn_rate_rps
        if memory.phase == "rotate":
            if turned < target - s.capture_window_deg:
                return Outcome(
                    memory,
                    Twist(0.0, 0.0, rate),
                    progress=progress,
                    note=f"rotating {turned:.0f}°/{target:g}°",
                )
            memory = replace(memory, phase="capture")
        if memory.phase == "capture":
            track = self._pick(memory, target, ctx)
            if track is None:
                if turned >= target and not s.vp_required:
                    return Outcome(
                        memory,
                        STOP,
                        Status.SUCCEEDED,
                        1.0,
                        f"turned {turned:.0f}° by yaw integration, no VP seen",
                    )
                if turned >= target + s.turn_overshoot_deg:
                    return Outcome(memory, STOP, Status.FAILED, progress, f"no VP found by {turned:.0f}°")
                capture = Twist(0.0, 0.0, rate * s.capture_rate_frac)
                return Outcome(memory, capture, progress=progress, note=f"looking for a VP at {turned:.0f}°")
            memory = replace(
                memory,
                phase="align",
                track_id=track.id,
                pid=PidState(),
                settle=SettleTimer(),
                align_started=ctx.now,
            )
        track = ctx.tracker.get(memory.track_id)
        if not _usable(track, ctx):
            lost = replace(memory, phase="capture", track_id=None)
            return Outcome(
                lost,
                Twist(0.0, 0.0, rate * s.capture_rate_frac),
                progress=progress,
                note="VP lost, searching",
            )
        assert track is not None
        error = steering_error(track, MAX_STEER_RAD)
        if error is None:
            bad = replace(memory, phase="capture", track_id=None)
            return Outcome(
                bad, STOP, progress=progress, note="VP bearing out of range", rejects=("bad_steering",)
            )
        pid, wz = pid_step(gains(s), memory.pid, error, ctx.dt)
        wz = max(-s.turn_rate_rps, min(s.turn_rate_rps, wz))
        settle = memory.settle.update(error, math.radians(s.pid.align_tolerance_deg), ctx.now)
        memory = replace(memory, pid=pid, settle=settle)
        final = turned + self.direction * math.degrees(error)
        note = f"aligning on VP {track.id} ({math.degrees(error):+.1f}°), turned {turned:.0f}°"
        if settle.held_for(ctx.now) >= s.pid.settle_s and abs(final - target) <= self.tolerance_deg(s):
            return Outcome(
                memory, STOP, Status.SUCCEEDED, 1.0, f"aligned on VP {track.id} after {turned:.0f}°"
            )
        if memory.align_started is not None and ctx.now - memory.align_started > s.pid.align_timeout_s:
            # Never settled (oscillating, or a VP that keeps jumping): decide on the yaw alone.
            if abs(turned - target) <= self.tolerance_deg(s) and not s.vp_required:
                return Outcome(memory, STOP, Status.SUCCEEDED, 1.0, f"turned {turned:.0f}°, VP never settled")
            return Outcome(memory, STOP, Status.FAILED, progress, f"VP {track.id} never settled")
        return Outcome(memory, Twist(0.0, 0.0, wz), progress=progress, note=note)


RecoveryPhase = Literal["back", "rotate", "aside", "unrotate"]


@dataclass(frozen=True)
class RecoveryMemory:
    phase: RecoveryPhase = "back"
    direction: int = 1  # +1: rotate counter-clockwise (left is more open)
    yaw0: float = 0.0
    backed_m: float = 0.0
    turned_deg: float = 0.0
    aside_from: float = 0.0  # ctx.distance when the side step began
    aside_m: float = 0.0


def more_open_side(ranges: Mapping[str, float] | None) -> int:
    """+1 (left) or -1 (right): the side whose sensors read more free space in total."""
    if not ranges:
        return 1
    left = sum(v for k, v in ranges.items() if "left" in k)
    right = sum(v for k, v in ranges.items() if "right" in k)
    return 1 if left >= right else -1


def front_blocked(ctx: StepContext) -> bool:
    """Fresh ranges with a front sensor under the stop distance: the protective stop's own test
    (a corner passing at the hysteresis margin only slows the drive)."""
    if ctx.ranges is None:
        return False
    return nearest_of(ctx.ranges, ctx.settings.estop_sensors) < ctx.settings.stop_distance_m


def front_clear(ctx: StepContext) -> bool:
    """Fresh ranges and every front sensor past the stop distance and its hysteresis."""
    s = ctx.settings
    if ctx.ranges is None or not ctx.ranges:
        return False
    return nearest_of(ctx.ranges, s.estop_sensors) >= s.stop_distance_m + s.estop_clear_margin_m


class Recover:
    """Blocked ahead: back off, rotate toward the more open side, step aside ``recovery_aside_m``
    (only while the front is clear) and rotate back, then succeed (Hold for a new decision). A
    robot that cannot step aside ends facing the open side. Backing stops early when the rear
    sensors read under the stop distance."""

    state = "Recovery"

    def start(self, request: ActionRequest, ctx: StepContext) -> RecoveryMemory:
        return RecoveryMemory(direction=more_open_side(ctx.ranges), yaw0=ctx.yaw)

    def step(self, memory: RecoveryMemory, request: ActionRequest, ctx: StepContext) -> Outcome:
        s = ctx.settings
        side = "left" if memory.direction == 1 else "right"
        if memory.phase == "back":
            backed = -ctx.distance
            if backed < s.recovery_backoff_m and can_back(ctx):
                note = f"recovery: backing off {backed:.2f}/{s.recovery_backoff_m:g} m"
                return Outcome(memory, Twist(-s.reverse_speed_mps, 0.0, 0.0), progress=0.0, note=note)
            memory = replace(memory, phase="rotate", yaw0=ctx.yaw, backed_m=backed)
        turned = math.degrees(memory.direction * (ctx.yaw - memory.yaw0))
        if memory.phase == "rotate":
            if turned < s.recovery_rotate_deg:
                note = f"recovery: rotating toward the open {side} {turned:.0f}/{s.recovery_rotate_deg:g}°"
                rate = memory.direction * s.turn_rate_rps
                return Outcome(memory, Twist(0.0, 0.0, rate), progress=0.4, note=note)
            memory = replace(memory, phase="aside", turned_deg=turned, aside_from=ctx.distance)
        if memory.phase == "aside":
            stepped = ctx.distance - memory.aside_from
            if stepped < s.recovery_aside_m and front_clear(ctx):
                note = f"recovery: stepping aside {stepped:.2f}/{s.recovery_aside_m:g} m"
                return Outcome(memory, Twist(s.reverse_speed_mps, 0.0, 0.0), progress=0.6, note=note)
            if stepped <= 0.0:  # could not step aside: stay facing the open side
                return Outcome(memory, STOP, Status.SUCCEEDED, 1.0, self._report(memory, side))
            memory = replace(memory, phase="unrotate", aside_m=stepped, yaw0=ctx.yaw)
        back = math.degrees(-memory.direction * (ctx.yaw - memory.yaw0))
        if back < memory.turned_deg:
            note = f"recovery: turning back {back:.0f}/{memory.turned_deg:.0f}°"
            return Outcome(
                memory, Twist(0.0, 0.0, -memory.direction * s.turn_rate_rps), progress=0.8, note=note
            )
        return Outcome(memory, STOP, Status.SUCCEEDED, 1.0, self._report(memory, side))

    @staticmethod
    def _report(memory: RecoveryMemory, side: str) -> str:
        aside = f", stepped {memory.aside_m:.2f} m aside and turned back" if memory.aside_m > 0.0 else ""
        return (
            f"backed off {memory.backed_m:.2f} m, rotated {memory.turned_deg:.0f}° toward the open "
            f"{side}{aside}; waiting for a new decision"
        )


def can_back(ctx: StepContext) -> bool:
    """Backing off is allowed: rear sensors configured, fresh ranges, none under the stop distance
    (the same rule :func:`iros.executor.safety.protect` applies to the command)."""
    s = ctx.settings
    if not s.back_sensors or ctx.ranges is None:
        return False
    return all(v >= s.stop_distance_m for k, v in ctx.ranges.items() if k in s.back_sensors)


def default_registry(settings: ExecutorSettings) -> ActionRegistry:
    """The paper's action set, minus ``settings.disabled_actions``."""
    registry = ActionRegistry()
    registry.register("idle", StandStill("Idle"), then="idle")
    registry.register("hold", StandStill("Hold"), then="hold")
    registry.register("forward", Forward(), then="forward")
    after = settings.after_turn
    registry.register("cw", Turn("CW", -1, "rightmost"), then=after)
    registry.register("ccw", Turn("CCW", 1, "leftmost"), then=after)
    registry.register(
        "turn_back", Turn("TurnBack", 1, "newest", fixed_deg=settings.turn_back_deg), then=after
    )
    registry.register(RECOVER, Recover(), then="hold")
    return registry


def apply_disabled(registry: ActionRegistry, disabled: list[str]) -> None:
    for name in disabled:
        if name in ("hold", RECOVER):
            raise ValueError(
                f"executor.disabled_actions cannot contain {name!r}: failures, stops and blocks land there"
            )
        registry.unregister(name)
