"""The executor's pure step: (state, inputs, now) -> (state, VelocityCommand, ExecutorState).

No Zenoh, no clock: the service (or an in-process harness running the simulator in
lockstep) passes time in. One step:

1. bookkeeping: dt, heartbeats, liveliness, ranges, operator reset, frame-seq restarts;
2. decisions, oldest first: unknown/disabled action, stale (older than the one executing,
   or decided on a view from before the last completed turn), duplicate, over the rate
   budget (a burst) -> rejected and counted; an EStop decision latches the e-stop;
   a turnover decision pauses the current action (stop or creep);
3. the VP tracker: predicted by the yaw commanded since the last step, updated with the
   front frame's candidates when one arrived;
4. safety verdict; the FSM steps its behaviour only when moving is allowed; under a protective
   stop only motion away from the obstacle passes (:func:`safety.protect`), and an action
   blocked for ``recovery_after_s`` gives way to a recovery (bounded by
   ``recovery_max_attempts``, then Hold with a report);
5. limits (NaN refused, speed/accel/turn rate clamped, the obstacle slow-down applied);
   the commanded twist is integrated (for at most ``cmd_ttl_s``: the base stops a command
   after its TTL) into the action's yaw and distance and the run's odometry pose
   (recorded per frame seq, so a decision is reconciled with where its scene was captured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from iros.executor import safety
from iros.executor.actions import MAX_STEER_RAD, RECOVER, apply_disabled, default_registry, gains
from iros.executor.fsm import (
    ESTOP_STATE,
    HOLD,
    ActionRegistry,
    ActionRequest,
    FsmState,
    Surroundings,
    enter,
    integrate,
    load_plugins,
    on_clear,
    on_decision,
    on_estop,
    step_behaviour,
)
from iros.executor.limits import STOP, LimitError, MotionLimits, Twist, apply_limits
from iros.executor.pid import PidState, pid_step
from iros.executor.vp_tracker import (
    TrackerState,
    VpCandidate,
    predict,
    rotate_candidates,
    select_track,
    update_tracks,
    wrap_angle,
)
from iros.shared.config.executor import ExecutorSettings
from iros.shared.messages import ActionKind, Decision, ExecutorState, Pose2D, RangeReading, VelocityCommand

TURNS = ("cw", "ccw", "turn_back", RECOVER)  # atomic: finished before another move
MAX_DT_S = 0.5
PACE_SMOOTHING = 0.3  # weight of the newest heartbeat interval in the running mean
YAW_HISTORY = 128  # steps of (time, yaw) kept to correct late frames (6.4 s at 20 Hz)


def _turned_since(history: tuple[tuple[float, float], ...], at: float | None, oldest: float) -> float:
    """Yaw turned from time ``at`` (clamped to ``oldest``) to the newest entry; 0 when unknown."""
    if at is None or not history:
        return 0.0
    at = max(at, oldest)
    then = history[0][1]
    for t, yaw in history:
        if t > at:
            break
        then = yaw
    return wrap_angle(history[-1][1] - then)


SEQ_POSES_KEPT = 256  # frame seq -> odometry, for decisions that arrive late


@dataclass(frozen=True)
class Odometry:
    """Dead-reckoned from the commands sent (the executor's own frame: it starts at 0, 0, 0)."""

    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0
    travelled_m: float = 0.0  # arc length, forward and backward

    def moved(self, twist: Twist, dt: float) -> Odometry:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = twist.vx * dt, twist.vy * dt
        yaw = math.atan2(math.sin(self.yaw + twist.wz * dt), math.cos(self.yaw + twist.wz * dt))
        return Odometry(
            self.x + c * dx - s * dy, self.y + s * dx + c * dy, yaw, self.travelled_m + math.hypot(dx, dy)
        )

    def pose(self) -> Pose2D:
        return Pose2D(x=self.x, y=self.y, yaw=self.yaw)


def metres_ahead_of(now: Odometry, then: Pose2D) -> float:
    """How far the robot is now ahead of ``then`` along ``then``'s heading (negative: behind)."""
    return (now.x - then.x) * math.cos(then.yaw) + (now.y - then.y) * math.sin(then.yaw)


@dataclass(frozen=True)
class FrontObservation:
    """VP candidates of one front frame (from :func:`iros.executor.vp_tracker.analyse_front`)."""

    seq: int
    candidates: tuple[VpCandidate, ...]
    captured_at: float | None = None  # the caller's clock at capture (None: now); bearings are then
    # corrected by the yaw turned since, so a frame late by a second mid-turn does not steer wrong


@dataclass(frozen=True)
class Inputs:
    """Everything that arrived since the previous step."""

    decisions: tuple[Decision, ...] = ()
    front: FrontObservation | None = None
    frame_seq: int | None = None  # newest frame-set seq seen on camera/frames
    ranges: RangeReading | None = None
    scene: bool = False  # a perception heartbeat (SceneDescription) arrived
    alive: frozenset[str] | None = None  # services holding a token now; None: unchanged
    reset: bool = False  # an operator reset arrived
    estop: bool = False  # an operator / hardware e-stop input arrived (latches)


@dataclass(frozen=True)
class ControllerState:
    fsm: FsmState = field(default_factory=FsmState)
    tracker: TrackerState = field(default_factory=TrackerState)
    safety: safety.SafetyState = field(default_factory=safety.SafetyState)
    last_twist: Twist = STOP
    last_now: float | None = None
    cmd_seq: int = 0
    tokens: float = 0.0
    min_decision_seq: int = 0  # decisions for older frames are stale (the view changed)
    latest_frame_seq: int = -1
    creep_pid: PidState = field(default_factory=PidState)
    reason: str = ""
    odom_m: float = 0.0  # commanded forward distance over the whole run (m)
    opened_at_m: tuple[tuple[str, float], ...] = ()  # side sensor -> odom_m when it read open (side_openings)
    odometry: Odometry = field(default_factory=Odometry)
    seq_odom: tuple[tuple[int, float], ...] = ()  # frame seq -> odom_m when it arrived (newest last)
    ranges_from_m: float | None = None  # odom_m of the first range reading (history starts there)
    last_open_m: tuple[tuple[str, float], ...] = ()  # side sensor -> odom_m when it last read open
    decided_m: float | None = None  # odom_m where the running action's scene was captured
    blocked_since: float | None = None  # a protective stop has held the action back since
    recoveries: int = 0  # recovery attempts at this blocked place
    blocked_at: tuple[float, float] | None = (
        None  # odometry x, y of the last block (``recoveries`` is per place)
    )
    heartbeat_period_s: float | None = None  # running mean of perception heartbeat intervals
    yaw_history: tuple[tuple[float, float], ...] = ()  # (now, odometry yaw) per step, newest last


@dataclass(frozen=True)
class StepResult:
    state: ControllerState
    command: VelocityCommand
    status: ExecutorState
    rejected: tuple[str, ...] = ()  # one reject kind per rejected input, for node.counters
    accepted: tuple[int, ...] = ()  # seqs of the decisions applied
    safety: str = "go"  # the safety verdict's mode: go, creep, protect, stop or estop
    events: tuple[str, ...] = ()  # counted by the service: protective_stop, recovery, blocked_hold


def decision_action_name(decision: Decision) -> str:
    return decision.custom_action or decision.action.kind.value


class Controller:
    """Holds the immutable parts (settings, registry, limits); :meth:`step` is pure."""

    def __init__(self, settings: ExecutorSettings, registry: ActionRegistry | None = None) -> None:
        self.settings = settings
        if registry is None:
            registry = default_registry(settings)
            load_plugins(registry, settings.plugins)
        apply_disabled(registry, settings.disabled_actions)
        registry.validate()
        self.registry = registry
        self.limits = MotionLimits(
            settings.max_speed_mps,
            settings.max_accel_mps2,
            settings.max_turn_rate_rps,
            settings.max_turn_accel_rps2,
        )

    def initial(self) -> ControllerState:
        return ControllerState(tokens=float(self.settings.decision_burst))

    # -- the step

    def step(self, state: ControllerState, inputs: Inputs, now: float) -> StepResult:
        s = self.settings
        rejected: list[str] = []
        accepted: list[int] = []
        dt = 0.0 if state.last_now is None else min(MAX_DT_S, max(0.0, now - state.last_now))
        tokens = min(float(s.decision_burst), state.tokens + dt * s.decision_rate_hz)
        sstate = state.safety
        if inputs.alive is not None:
            sstate = replace(sstate, alive=inputs.alive)
        period = state.heartbeat_period_s
        if inputs.scene:
            if sstate.scene_at is not None:
                gap = now - sstate.scene_at
                period = gap if period is None else (1.0 - PACE_SMOOTHING) * period + PACE_SMOOTHING * gap
            sstate = replace(sstate, scene_at=now)
        # The base drives a command for its TTL at most: a step late by more than that (a loaded
        # CPU) must not count motion the base never made.
        driven = min(dt, s.cmd_ttl_s)
        odom = state.odom_m + abs(state.last_twist.vx) * driven
        odometry = state.odometry.moved(state.last_twist, driven)
        opened_at = state.opened_at_m
        ranges_from, last_open = state.ranges_from_m, state.last_open_m
        events: list[str] = []
        if inputs.ranges is not None:
            was_blocked = sstate.blocked
            sstate = safety.observe_range(sstate, inputs.ranges, now, s)
            if sstate.blocked and not was_blocked:
                events.append("protective_stop")
            opened_at = side_openings(dict(state.opened_at_m), inputs.ranges, odom, s)
            ranges_from = odom if ranges_from is None else ranges_from
            last_open = _last_open(dict(last_open), inputs.ranges, odom, s)
        if inputs.estop:
            sstate = safety.latch_operator_estop(sstate)
        fsm, tracker = state.fsm, state.tracker
        min_seq, latest_seq = state.min_decision_seq, state.latest_frame_seq
        seq_odom = state.seq_odom
        if inputs.frame_seq is not None:
            if inputs.frame_seq < latest_seq:
                # The camera source restarted and counts from 0 again: old seqs mean nothing now.
                rejected.append("seq_restart")
                min_seq = 0
                fsm = replace(fsm, request=replace(fsm.request, seq=None))
                seq_odom = ()
            latest_seq = inputs.frame_seq
            if not seq_odom or seq_odom[-1][0] != latest_seq:
                seq_odom = (*seq_odom, (latest_seq, odom))[-SEQ_POSES_KEPT:]
        decided_m = state.decided_m

        # decisions, oldest first
        for decision in sorted(inputs.decisions, key=lambda d: d.seq):
            sstate = replace(sstate, decision_at=now)  # any decision proves the source alive
            name = decision_action_name(decision)
            current = fsm.request.seq
            if not self.registry.knows(name) and decision.action.kind is not ActionKind.ESTOP:
                rejected.append("unknown_action")
            elif (current is not None and decision.seq < current) or decision.seq < min_seq:
                rejected.append("stale")
            elif (
                current is not None
                and decision.seq == current
                and not (sstate.turnover and not decision.turnover)
            ):
                # System Two's answer carries the seq of the turnover it resolves: not a duplicate
                rejected.append("duplicate")
            elif tokens < 1.0:
                rejected.append("burst")
            elif self._busy(fsm, name, decision):
                rejected.append("busy")
                if sstate.turnover:  # System Two answered: the paused turn goes on
                    sstate = replace(sstate, turnover=False)
            else:
                tokens -= 1.0
                if decision.action.kind is ActionKind.ESTOP and decision.custom_action is None:
                    sstate = safety.latch_decision_estop(sstate)
                    fsm = replace(fsm, request=replace(fsm.request, seq=decision.seq))
                    accepted.append(decision.seq)
                    continue
                if decision.turnover:
                    sstate = replace(sstate, turnover=True)
                    fsm = replace(fsm, request=replace(fsm.request, seq=decision.seq))
                    accepted.append(decision.seq)
                    continue
                sstate = replace(sstate, turnover=False)
                request = ActionRequest(name, decision.action, decision.seq)
                before_request = fsm.request
                fsm, ok = on_decision(fsm, request, self.registry, now, tracker, s)
                if ok:
                    accepted.append(decision.seq)
                    if fsm.request.name != before_request.name or fsm.request.action != before_request.action:
                        decided_m = _decided_at(decision, seq_odom, odom, odometry)
                else:
                    rejected.append("estop_override")

        # e-stop latch and release
        sstate, ignored = safety.try_clear(sstate, s, reset=inputs.reset)
        if ignored:
            rejected.append("reset_ignored")
        if sstate.estop:
            fsm = on_estop(fsm, sstate.estop_cause)
        elif fsm.state == ESTOP_STATE:
            fsm = on_clear(fsm, self.registry, now, tracker, s, resume=s.after_estop == "resume")

        # VP tracker: follow the commanded rotation, then take this frame's candidates
        tracker = predict(tracker, state.last_twist.wz * driven)
        yaw_history = (*state.yaw_history, (now, odometry.yaw))[-YAW_HISTORY:]
        if inputs.front is not None:
            good = [c for c in inputs.front.candidates if _candidate_ok(c)]
            if len(good) < len(inputs.front.candidates):
                rejected.append("bad_vp")
            turned = _turned_since(yaw_history, inputs.front.captured_at, now - s.frame_age_max_s)
            if turned:  # where those VPs are now, after the rotation since the capture
                good = rotate_candidates(good, turned)
            tracker = update_tracks(tracker, good, now, s.vp)

        verdict = safety.verdict(sstate, now, s)
        target = STOP
        creep_pid = state.creep_pid
        reason = verdict.reason
        blocked_since, recoveries, blocked_at = state.blocked_since, state.recoveries, state.blocked_at
        if verdict.mode in ("go", "protect"):
            before = fsm
            fresh = self._fresh_ranges(sstate, now)
            seen: frozenset[str] | None = None
            if decided_m is not None and ranges_from is not None and ranges_from <= decided_m:
                seen = frozenset(k for k, at in last_open if at >= decided_m)
            around = Surroundings(
                self._lateral(sstate, now),
                self._side_open(sstate, opened_at, odom, now),
                dict(sstate.side_ranges) if fresh else None,
                None if decided_m is None else max(0.0, odom - decided_m),
                seen,
            )
            fsm, outcome = step_behaviour(fsm, self.registry, now, dt, tracker, s, around)
            rejected.extend(outcome.rejects)
            target = safety.protect(outcome.twist, sstate, s)
            reason = outcome.note or fsm.last_result
            pushing = sstate.blocked and outcome.twist.vx > 0.0
            if pushing:
                blocked_since = now if blocked_since is None else blocked_since
                blocked_at = (odometry.x, odometry.y)
                waited = now - blocked_since
                if recoveries < s.recovery_max_attempts:
                    reason = f"{verdict.reason}; recovery in {max(0.0, s.recovery_after_s - waited):.1f} s"
                else:
                    spent = min(recoveries, s.recovery_max_attempts)
                    reason = f"{verdict.reason}; {spent} recoveries spent, holding until it clears"
                if waited >= s.recovery_after_s:
                    blocked_since = None
                    if recoveries < s.recovery_max_attempts:
                        recoveries += 1
                        events.append("recovery")
                        fsm = enter(
                            fsm,
                            ActionRequest(RECOVER, None, fsm.request.seq),
                            self.registry,
                            now,
                            tracker,
                            s,
                            why="blocked",
                            around=around,
                        )
                        reason = f"recovery {recoveries}/{s.recovery_max_attempts}: {verdict.reason}"
                    else:
                        # Every later push ends in Hold too (an action left pushing would sit
                        # there for good, and Hold asks for a new decision); counted once per place.
                        if recoveries == s.recovery_max_attempts:
                            events.append("blocked_hold")
                        recoveries = s.recovery_max_attempts + 1
                        report = (
                            f"blocked: obstacle at {sstate.nearest_m:.2f} m ahead after "
                            f"{s.recovery_max_attempts} recovery attempts; holding until it clears or a "
                            "decision turns away"
                        )
                        fsm = enter(
                            fsm,
                            ActionRequest(HOLD, None, fsm.request.seq),
                            self.registry,
                            now,
                            tracker,
                            s,
                            why="blocked",
                        )
                        fsm = replace(fsm, note=report, last_result=report)
                        reason = report
                    fsm = replace(fsm, note=reason)
                    target = STOP
            else:
                blocked_since = None
                here = (odometry.x, odometry.y)
                if blocked_at is not None and math.dist(blocked_at, here) >= s.recovery_reset_m:
                    # got past it (or well away from it): a new place
                    recoveries, blocked_at = 0, None
            if fsm.request.name != before.request.name and before.request.name in TURNS[:3]:
                # decisions on frames from before a turn ended are stale; not after a recovery, which
                # ends where it began (a slow perception's answer for the blocked view still counts)
                min_seq = max(min_seq, latest_seq)
            if fsm.request.name != before.request.name and fsm.request.name in (RECOVER, HOLD):
                decided_m = None
        elif verdict.mode == "creep":
            target, creep_pid = self._creep(tracker, creep_pid, dt)
        try:
            if target.vx > 0.0:  # the obstacle slow-down is for approaching it, not for backing off
                scale = min(verdict.speed_scale, self._pace(target.vx, period, sstate.scene_at, now))
                target = Twist(target.vx * scale, target.vy * scale, target.wz)
            twist = apply_limits(target, state.last_twist, dt, self.limits)
        except LimitError as exc:
            rejected.append("bad_steering")
            twist, reason = STOP, f"refused command: {exc}"
        fsm = integrate(fsm, twist, driven)
        new_state = ControllerState(
            fsm,
            tracker,
            sstate,
            twist,
            now,
            state.cmd_seq + 1,
            tokens,
            min_seq,
            latest_seq,
            creep_pid,
            reason,
            odom,
            opened_at,
            odometry,
            seq_odom,
            ranges_from,
            last_open,
            decided_m,
            blocked_since,
            recoveries,
            blocked_at,
            period,
            yaw_history,
        )
        command = VelocityCommand(
            seq=state.cmd_seq, stamp=max(0.0, now), vx=twist.vx, vy=twist.vy, wz=twist.wz, ttl_s=s.cmd_ttl_s
        )
        return StepResult(
            new_state,
            command,
            self.status(new_state, now, verdict.mode),
            tuple(rejected),
            tuple(accepted),
            verdict.mode,
            tuple(events),
        )

    def _pace(self, vx: float, period: float | None, last: float | None, now: float) -> float:
        """The share of ``vx`` that keeps the drive between two perception heartbeats within
        ``pace_m`` (1: no limit)."""
        if self.settings.pace_m <= 0.0 or period is None or last is None:
            return 1.0
        looks_every = max(period, now - last)
        if looks_every <= 0.0:
            return 1.0
        return min(1.0, self.settings.pace_m / looks_every / vx)

    def _fresh_ranges(self, sstate: safety.SafetyState, now: float) -> bool:
        return sstate.range_at is not None and now - sstate.range_at <= self.settings.range_fresh_s

    def _lateral(self, sstate: safety.SafetyState, now: float) -> float | None:
        if not self._fresh_ranges(sstate, now):
            return None
        return safety.lateral_offset(dict(sstate.side_ranges), self.settings)

    def _side_open(
        self,
        sstate: safety.SafetyState,
        opened_at: tuple[tuple[str, float], ...],
        odom: float,
        now: float,
    ) -> dict[str, float] | None:
        """Per side sensor reading an opening: metres driven since; None without fresh ranges."""
        if not self._fresh_ranges(sstate, now):
            return None
        return {name: odom - at for name, at in opened_at if not math.isnan(at)}

    def _busy(self, fsm: FsmState, name: str, decision: Decision) -> bool:
        """A running turn is finished first: only stops and the same turn get through."""
        if self.settings.interrupt_turns or fsm.request.name not in TURNS or decision.turnover:
            return False
        return name not in ("hold", "idle", fsm.request.name) and decision.action.kind is not ActionKind.ESTOP

    def _creep(self, tracker: TrackerState, pid: PidState, dt: float) -> tuple[Twist, PidState]:
        """Creep forward only in a straight corridor: a stable VP close to the centre."""
        s = self.settings
        track = select_track(tracker, "oldest", s.vp, max_abs_bearing=math.radians(s.creep_max_bearing_deg))
        if track is None or s.creep_speed_mps == 0.0:
            return STOP, PidState()
        pid, wz = pid_step(gains(s), pid, track.bearing, dt)
        return Twist(min(s.creep_speed_mps, s.max_speed_mps), 0.0, wz), pid

    def status(self, state: ControllerState, now: float, mode: str = "go") -> ExecutorState:
        fsm = state.fsm
        request = fsm.request
        return ExecutorState(
            safety=mode,  # type: ignore[arg-type]
            pose=state.odometry.pose(),
            stamp=max(0.0, now),
            state=fsm.state,
            action=request.action,
            decision_seq=request.seq,
            progress=max(0.0, min(1.0, fsm.progress)),
            estop=state.safety.estop,
            reason=(state.reason or fsm.note or fsm.state.lower())[:512],
            **self._ranges_report(state.safety, now),
        )

    def _ranges_report(self, sstate: safety.SafetyState, now: float) -> dict[str, Any]:
        """What executor/state tells of the fresh ranges (none when they are stale): the range
        straight ahead, the side openings ahead, the side walls."""
        if not self._fresh_ranges(sstate, now):
            return {}
        ranges = dict(sstate.side_ranges)
        ahead = ranges.get(self.settings.ahead_sensor) if self.settings.ahead_sensor else None
        opening = safety.openings_ahead(ranges, self.settings)
        walls = safety.side_walls(ranges, self.settings, opening or [])
        return {
            "range_ahead_m": None if ahead is None else max(0.0, min(100.0, ahead)),
            "openings_ahead": opening,
            "wall_left_m": walls.get("left"),
            "wall_right_m": walls.get("right"),
        }


def side_openings(
    opened_at: dict[str, float], reading: RangeReading, odom: float, settings: ExecutorSettings
) -> tuple[tuple[str, float], ...]:
    """Where (odometry) each side sensor began to read an opening (beyond centring_max_range_m):
    NaN while it reads a wall, -inf when it read open from the first reading on (open since
    before anyone knew: the robot starts, or restarts, inside the opening). A sensor missing
    from the reading is forgotten."""
    out: dict[str, float] = {}
    for name in settings.centring_sensors:
        value = reading.ranges_m.get(name)
        if value is None:
            continue
        if value <= settings.centring_max_range_m:
            out[name] = math.nan
            continue
        before = opened_at.get(name)
        out[name] = -math.inf if before is None else (odom if math.isnan(before) else before)
    return tuple(sorted(out.items()))


def _last_open(
    last: dict[str, float], reading: RangeReading, odom: float, settings: ExecutorSettings
) -> tuple[tuple[str, float], ...]:
    """Side sensor -> odom_m of its latest reading of an opening (kept while it reads a wall)."""
    for name in settings.centring_sensors:
        value = reading.ranges_m.get(name)
        if value is not None and value > settings.centring_max_range_m:
            last[name] = odom
    return tuple(sorted(last.items()))


def _decided_at(
    decision: Decision, seq_odom: tuple[tuple[int, float], ...], odom: float, odometry: Odometry
) -> float:
    """odom_m where the decision's scene was captured: its pose when it carries one, else the
    odometry recorded when that frame seq arrived, else here."""
    if decision.pose is not None:
        return odom - max(0.0, metres_ahead_of(odometry, decision.pose))
    for seq, at in reversed(seq_odom):
        if seq == decision.seq:
            return at
        if seq < decision.seq:
            break
    return odom


def _candidate_ok(candidate: VpCandidate) -> bool:
    values = (candidate.x, candidate.y, candidate.bearing, candidate.elevation, candidate.score)
    return all(math.isfinite(v) for v in values) and abs(candidate.bearing) <= MAX_STEER_RAD
