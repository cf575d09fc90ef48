"""The trip, as a pure state machine: goal -> awaiting table -> matching (-> arrived).

Every input (a goal, a table reply, a scene, a System Two reply, the passing of time) goes
in as a method call with the current time where it matters; what the service must do comes
out as a list of effects. No Zenoh, no clock, no files: the service shell executes the
effects, and tests drive the machine directly.

Rules it keeps:

- a new goal replaces the trip (its table request, pending turnovers and arrival);
- without a table (reasoner down or still thinking) every scene is a turnover, and the
  health says why; the table is asked for again on a back-off, forever, so a reasoner that
  comes back mid-trip is used without an operator;
- a stale scene (seq not newer than the last one decided), an empty scene, a table with an
  action the robot cannot take or for another goal are rejected with a counted reason;
- one System Two request is in flight at a time, the newest turnover waits behind it, and a
  reply for a scene older than the newest final decision is dropped: a slow reasoner never
  overrides System One, and never blocks the next frame's matching.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from iros.matcher.arrival import destination_from_goal
from iros.matcher.decide import IDLE, Verdict, system_one
from iros.matcher.embedding import TextEmbedder
from iros.matcher.matching import CompiledTable, MatchResult, compile_table
from iros.matcher.memory import Junction, JunctionMemory, TripMemory, relative_way, sign_keys
from iros.shared import openings, signs
from iros.shared import text as grammar
from iros.shared.config import MatcherSettings
from iros.shared.doors import door_geometry
from iros.shared.messages import (
    Action,
    ActionKind,
    ConditionActionTable,
    Decision,
    ExecutorState,
    FrameSet,
    Goal,
    OcrText,
    Pose2D,
    SceneDescription,
    TableRequest,
    ThinkRequest,
)
from iros.shared.signs import goal_behind
from iros.shared.text import Room, parse_room

# What a Condition-to-Action table may map conditions to (the paper's action set + Idle).
TABLE_ACTIONS = frozenset(
    {ActionKind.FORWARD, ActionKind.CW, ActionKind.CCW, ActionKind.TURN_BACK, ActionKind.IDLE}
)
HOLD = Action(kind=ActionKind.HOLD)
TURN_STATES = frozenset({"CW", "CCW", "TurnBack"})  # the executor FSM's atomic turns
# A recovery rotates and side-steps too: its views are not along a corridor (a side camera's
# plate would place its door wrongly), and the executor refuses moves until it ends. It ends
# where it began, so it does not start a new leg.
VIEW_IN_MOTION = TURN_STATES | {"Recovery"}


class Phase(str, enum.Enum):
    NO_GOAL = "no_goal"
    AWAITING_TABLE = "awaiting_table"
    MATCHING = "matching"
    ARRIVED = "arrived"


@dataclass(frozen=True)
class RequestTable:
    request: TableRequest
    attempt: int  # 1 for the first try


@dataclass(frozen=True)
class PublishDecision:
    decision: Decision
    final: bool = True  # False for the Hold that marks a turnover's wait


@dataclass(frozen=True)
class SendThink:
    request: ThinkRequest


@dataclass(frozen=True)
class Rejected:
    reason: str  # counted: stale_scene, empty_scene, unknown_action, …
    detail: str


Effect = RequestTable | PublishDecision | SendThink | Rejected


@dataclass
class Speedometer:
    """The robot's speed from the executor's odometry poses (executor/state): the distance
    between the oldest and newest pose of the last ``window_s``, over their time apart."""

    window_s: float = 0.5
    samples: list[tuple[float, float, float]] = field(default_factory=list)  # (stamp, x, y)

    def on_pose(self, stamp: float, pose: Pose2D) -> None:
        if self.samples and stamp < self.samples[-1][0]:
            self.samples.clear()  # the clock went back (a restart): start over
        self.samples.append((stamp, pose.x, pose.y))
        while len(self.samples) > 2 and stamp - self.samples[1][0] >= self.window_s:
            del self.samples[0]

    @property
    def speed_mps(self) -> float | None:
        if len(self.samples) < 2:
            return None
        (t0, x0, y0), (t1, x1, y1) = self.samples[0], self.samples[-1]
        if t1 - t0 <= 1e-6:
            return None
        return math.hypot(x1 - x0, y1 - y0) / (t1 - t0)


@dataclass(frozen=True)
class _Turnover:
    request: ThinkRequest
    scene: SceneDescription
    why: str
    match: MatchResult | None
    junction: Junction | None = None  # the junction memory's place of this turnover


@dataclass(frozen=True)
class _Settled:
    """System Two's Forward at a junction: the answer its later turnovers take while the robot
    crosses it, as long as they show no sign line System Two was not shown
    (matcher.settle_signless_junctions, matcher.settle_unchanged_signs)."""

    answer: Decision
    junction: Junction
    leg: int
    plates: frozenset[str]  # room ids of the plates System Two was shown
    signs: frozenset[tuple[str, ...]] = frozenset()  # the sign lines it was shown (sign_keys)
    offered: frozenset[ActionKind] = frozenset()  # the actions the turnover's scene matched


@dataclass(frozen=True)
class _GoalDoor:
    """Where the goal's door is in the executor's odometry, placed by its plate on scene ``seq``."""

    x: float
    y: float
    leg: int
    seq: int
    reads: int = 1  # key frames whose placements agreed (matcher.remembered_door_agreement_m)


@dataclass(frozen=True)
class _Plan:
    """System Two's Forward with a turn to follow once that side opens beside the robot
    (Decision.then): carried out at the turnovers after it, within matcher.plan_reach_m,
    without asking again."""

    answer: Decision
    then: Action
    leg: int
    signs: frozenset[tuple[str, ...]] = frozenset()  # the goal's sign lines it was shown (sign_keys)
    at_m: float = 0.0  # the odometer when it was planned (matcher.plan_reach_m)
    shown: tuple[OcrText, ...] = ()  # the texts System Two was shown (for a note naming the lines)


def _remembered(
    answer: Decision, scene: SceneDescription, match: MatchResult, reason: str, **update: object
) -> Decision:
    """System Two's earlier ``answer`` as the decision for ``scene``: decided here from memory,
    so System One's (System Two was not asked about this scene)."""
    fields = {
        "seq": scene.seq,
        "stamp": scene.stamp,
        "reason": reason[:2048],
        "request_id": None,
        "matched": match.matched_conditions(),
        "source": "system1",
    }
    return answer.model_copy(update=fields | update)


def _way(action: Action) -> str:
    return {ActionKind.CW: "right", ActionKind.CCW: "left"}.get(action.kind, "forward")


def _sign_lines(texts: list[OcrText]) -> bool:
    """Whether any text reads as a sign line: an arrow, or a room range whose arrow was lost."""
    return any((r := grammar.read(t.text)).arrow is not None or r.ranges for t in texts)


def _plate_rooms(texts: list[OcrText], goal: Room | None) -> frozenset[str]:
    """The door plates among ``texts`` that could tell System Two something of the goal: read
    at eye height (not a sign line's fragment, '01-A302' of 'A301-A302 ->') and, for a room
    number goal, a possible neighbour of it (iros.shared.signs.comparable: not OCR's '4385').
    office A310 s5 asked three times at one junction a metre apart for such 'new plates'."""
    out: set[str] = set()
    for t in texts:
        r = grammar.read(t.text)
        if r.kind != "plate" or not signs.at_eye_height(t):
            continue
        out.update(str(room) for room in r.rooms if goal is None or signs.comparable(room, goal))
    return frozenset(out)


def answer_for_held(answer: Decision, scene: SceneDescription) -> Decision:
    """System Two's ``answer`` again, for a scene seen while the robot held for it (the same
    place): under that scene's seq, so the executor, waiting on its newest turnover, takes it."""
    reason = f"seen while holding for scene {answer.seq}: {answer.reason}"[:2048]
    return answer.model_copy(update={"seq": scene.seq, "stamp": scene.stamp, "reason": reason})


def _short(prefix: str, number: int, goal_id: str) -> str:
    return f"{prefix}{number}-{goal_id}"[:64]


class Trip:
    """One robot's trip: the goal, its table, and the decisions taken on the way."""

    def __init__(self, settings: MatcherSettings, embedder: TextEmbedder) -> None:
        self.settings = settings
        self.embedder = embedder
        self.phase = Phase.NO_GOAL
        self.goal: Goal | None = None
        self.table: ConditionActionTable | None = None
        self.compiled: CompiledTable | None = None
        self.health = "ok"
        self.frames: dict[int, FrameSet] = {}
        self._requests = 0
        self._table_request: RequestTable | None = None
        self._table_in_flight = False
        self._table_attempts = 0
        self._table_due: float | None = None
        self._last_scene_seq: int | None = None
        self._last_scene_stamp = 0.0
        self._last_final_seq = -1
        self._inflight: _Turnover | None = None
        self._pending: _Turnover | None = None
        self.executor_turning = False  # from executor/state: a CW, CCW or TurnBack is running
        self.view_in_motion = False  # ... or a recovery: scenes are not decided on
        self.blocked_ahead = False  # the executor is in a protective stop (told to System Two)
        self.range_ahead_m: float | None = None  # the executor's ultrasonic range straight ahead
        self.openings_ahead: list[str] | None = None  # sides its diagonal sensors see open ahead
        self.walls: dict[str, float] = {}  # side walls' distances from the cameras, by side
        self._goal_door: _GoalDoor | None = None  # the goal's door placed by a plate, in odometry
        self.odometer_m = 0.0  # the way driven: the sum of its steps between poses
        self.memory = self._new_memory()
        self.junctions = JunctionMemory(radius_m=settings.junction_radius_m)
        self.pose: Pose2D | None = None  # the executor's odometry (executor/state)
        self.speedometer = Speedometer()  # scales the arrival lead (matcher.arrival_lead_speed_mps)
        self._numbers_leg = -1  # the leg on which the plates passed last asked System Two
        self._settled: _Settled | None = None
        self._plan: _Plan | None = None
        self._sign_turn: _Plan | None = None  # the same, kept whatever follow_planned_turns says
        self._turn_from_yaw: float | None = None  # the heading when the executor's turn began
        self._plan_ended = False  # told to System Two with the next turnover
        self._side_missing: str | None = None  # ... and why, when its sign was another traffic's
        self._other_side_at_m: float | None = None  # where the other side opened beside (plan)
        self._plan_side_seen = False  # the planned side was seen open since the plan

    def _new_memory(self) -> TripMemory:
        memory = TripMemory(
            keep_s=self.settings.memory_s,
            keep_m=self.settings.memory_m,
            door=door_geometry(self.settings),
            leg_start_m=self.odometer_m,
            entered_within_m=self.settings.junction_radius_m,
        )
        memory.on_odometry(self.odometer_m)
        return memory

    # -- inputs

    def on_frames(self, frames: FrameSet) -> None:
        self.frames[frames.seq] = frames
        while len(self.frames) > self.settings.frame_history:
            del self.frames[min(self.frames)]

    def on_executor_state(self, state: ExecutorState) -> None:
        """What the executor is doing: scenes are not decided while it runs an atomic turn."""
        turning = state.state in TURN_STATES
        if state.pose is not None:
            if self.pose is not None:
                self.odometer_m += math.hypot(state.pose.x - self.pose.x, state.pose.y - self.pose.y)
                self.memory.on_odometry(self.odometer_m)
            self.pose = state.pose
            self.junctions.on_pose(state.pose)
            self.speedometer.on_pose(state.stamp, state.pose)
        if turning and not self.executor_turning:
            self._turn_from_yaw = self.pose.yaw if self.pose is not None else None
        if self.executor_turning and not turning:
            # a new leg: what was read before is about another corridor
            way = None
            if self._turn_from_yaw is not None and self.pose is not None:
                way = relative_way(self.pose.yaw, self._turn_from_yaw)
            self.memory.on_turn_done(way, parse_room(self.destination_text or ""))
        self.executor_turning = turning
        self.view_in_motion = state.state in VIEW_IN_MOTION
        self.blocked_ahead = state.safety == "protect"
        self.range_ahead_m = state.range_ahead_m
        self.openings_ahead = state.openings_ahead
        walls = {"left": state.wall_left_m, "right": state.wall_right_m}
        self.walls = {side: m for side, m in walls.items() if m is not None}
        plan = self._plan
        if plan is not None and not self._within_reach(plan):
            self._plan, self._plan_ended = None, True  # turned (by it or otherwise), or passed by

    def on_goal(self, goal: Goal, now: float) -> list[Effect]:
        if self.goal is not None and goal == self.goal:
            return [Rejected("duplicate_goal", f"goal {goal.id} is already the trip")]
        self.goal = goal
        self.phase = Phase.AWAITING_TABLE
        self.table = None
        self.compiled = None
        self._table_attempts = 0
        self._table_due = None
        self._last_scene_seq = None
        self._last_scene_stamp = 0.0
        self._last_final_seq = -1
        self._inflight = None
        self._pending = None
        self.memory = self._new_memory()
        self.junctions = JunctionMemory(radius_m=self.settings.junction_radius_m)
        self._numbers_leg = -1
        self._settled = None
        self._plan = None
        self._sign_turn = None
        self._plan_ended = False
        self._side_missing = None
        self.health = f"degraded: waiting for the condition-action table of goal {goal.id}; turnovers only"
        return [self._request_table()]

    def restore(self, goal: Goal, table: ConditionActionTable | None, now: float) -> list[Effect]:
        """Resume a trip saved before a restart: its goal, and its table when it had one.

        With the table the trip goes on matching at once (no new table for 30 s of VLM);
        without it the table is asked for, as after a new goal.
        """
        effects = self.on_goal(goal, now)
        if table is None or table.goal_id != goal.id:
            return effects
        self._table_in_flight = False
        self._table_request = None
        self.table = table
        self.compiled = compile_table(table, self.embedder)
        self.phase = Phase.MATCHING
        self.health = "ok"
        return []

    def due(self, now: float) -> list[Effect]:
        """Effects whose time has come (table retries)."""
        if self._table_due is not None and now >= self._table_due and not self._table_in_flight:
            self._table_due = None
            return [self._request_table()]
        return []

    def on_table_reply(
        self, request_id: str, table: ConditionActionTable | None, error: str | None, now: float
    ) -> list[Effect]:
        current = self._table_request
        if current is None or request_id != current.request.request_id:
            return [Rejected("stale_table", f"table reply {request_id} is not for the current trip")]
        self._table_in_flight = False
        effects: list[Effect] = []
        problem = error
        if table is not None and self.goal is not None:
            unknown = [str(e.action) for e in table.entries if e.action.kind not in TABLE_ACTIONS]
            if table.goal_id != self.goal.id:
                effects.append(
                    Rejected("wrong_goal", f"table for goal {table.goal_id}, trip is {self.goal.id}")
                )
                problem = f"table for goal {table.goal_id}, not {self.goal.id}"
            elif unknown:
                allowed = ", ".join(sorted(k.value for k in TABLE_ACTIONS))
                effects.append(
                    Rejected("unknown_action", f"table maps conditions to {unknown}; allowed: {allowed}")
                )
                problem = f"table had actions {unknown} a table may not use"
            else:
                self.table = table
                self.compiled = compile_table(table, self.embedder)
                self.phase = Phase.MATCHING if self.phase is Phase.AWAITING_TABLE else self.phase
                self.health = "ok"
                return effects
        tries = 1 + self.settings.table_retries
        if self._table_attempts < tries:
            wait = self.settings.table_retry_backoff_s
            when = f"retry {self._table_attempts + 1}/{tries} in {wait:g} s"
        else:
            wait = self.settings.table_retry_interval_s
            when = f"{tries} tries spent, asking again every {wait:g} s"
        self._table_due = now + wait
        self.health = f"degraded: no condition-action table ({problem}); turnovers only; {when}"
        return effects

    def on_scene(self, scene: SceneDescription) -> list[Effect]:
        if self.goal is None:
            return [Rejected("no_goal", f"scene {scene.seq} before any goal")]
        if self.phase is Phase.ARRIVED:
            return [Rejected("arrived", f"scene {scene.seq} after arrival at {self.goal.id}")]
        if self._last_scene_seq is not None and scene.seq <= self._last_scene_seq:
            if scene.stamp <= self._last_scene_stamp:
                return [
                    Rejected("stale_scene", f"scene {scene.seq} is not newer than {self._last_scene_seq}")
                ]
            # Seq went back but time went on: the camera source restarted and counts from
            # 0 again. Older turnovers belong to the old numbering; forget them.
            self._last_final_seq = -1
            self._inflight = None
            self._pending = None
        self._last_scene_stamp = scene.stamp
        if not scene.spatial and not scene.texts:
            return [Rejected("empty_scene", f"scene {scene.seq} has no spatial facts and no text")]
        self._last_scene_seq = scene.seq
        if not self.view_in_motion:
            self._check_plan_side(scene)
            scene = self.memory.consistent(scene)  # another way's board: left out (memory.py)
            self.memory.on_scene(scene, self.walls)
        if self.view_in_motion and self.settings.pause_while_turning:
            # A view in motion: the executor finishes the turn before it takes another action,
            # and a turnover would stop the turn half-way for a System Two latency.
            return [Rejected("turning", f"scene {scene.seq} arrived while the executor turns")]

        verdict = system_one(
            scene,
            self.compiled,
            self.destination_text,
            self.embedder,
            self.settings,
            speed_mps=self.speedometer.speed_mps,
            walls=self.walls,
        )
        if verdict.source != "arrival":
            verdict = self._door_remembered(scene, verdict)
        if verdict.source == "arrival":
            self.phase = Phase.ARRIVED
        if verdict.action is None:
            why = verdict.reason if self.compiled is not None else f"no table yet ({self.health})"
            settled = self._planned(scene, verdict.match) or self._settled_answer(scene, verdict.match)
            if settled is not None:
                return self._final(settled)
            return self._turnover(scene, why, verdict.match)
        behind = self._numbers_behind(verdict.action)
        if behind is not None:
            return self._turnover(scene, f"{verdict.reason}, but {behind}", verdict.match)
        if verdict.source != "arrival" and verdict.match is not None:
            against = self._turn_against_memory(scene, verdict.action, verdict.reason, verdict.match)
            if against is not None:
                return against
        action, reason = self._up_to_the_wall(verdict.action, verdict.reason)
        return self._final(
            Decision(
                seq=scene.seq,
                stamp=scene.stamp,
                action=action,
                source="arrival" if verdict.source == "arrival" else "system1",
                reason=reason,
                matched=verdict.match.matched_conditions() if verdict.match is not None else [],
            )
        )

    def on_think_reply(
        self, request_id: str, decision: Decision | None, error_code: str | None, error_text: str | None
    ) -> list[Effect]:
        turnover = self._inflight
        if turnover is None or turnover.request.request_id != request_id:
            return [Rejected("stale_think_reply", f"think reply {request_id} is not the one in flight")]
        self._inflight = None
        effects: list[Effect] = []
        scene = turnover.scene
        matched = turnover.match.matched_conditions() if turnover.match is not None else []
        if scene.seq <= self._last_final_seq:
            effects.append(
                Rejected(
                    "superseded_think",
                    f"System Two answered scene {scene.seq} after decision {self._last_final_seq}",
                )
            )
        elif decision is not None:
            action = decision.action
            reason = f"turnover ({turnover.why}); System Two: {decision.reason}"
            if action.kind is ActionKind.ESTOP:  # only the executor's safety logic may latch an e-stop
                action, reason = HOLD, f"{reason}; EStop from System Two turned into Hold"
            if action.kind is ActionKind.IDLE:  # System Two judged the goal reached: the trip ends
                self.phase = Phase.ARRIVED
            self._settle(turnover, action, decision)
            effects += self._final(
                Decision(
                    seq=scene.seq,
                    stamp=scene.stamp,
                    action=action,
                    # The reasoner answers a think it could not finish in time with a Hold of its own.
                    source="timeout" if decision.source == "timeout" else "system2",
                    reason=reason[:2048],
                    matched=matched,
                    request_id=request_id,
                    reasoning=decision.reasoning,
                    stats=decision.stats,
                )
            )
        else:
            effects += self._final(
                Decision(
                    seq=scene.seq,
                    stamp=scene.stamp,
                    action=HOLD,
                    source="timeout",
                    reason=f"turnover ({turnover.why}); System Two: {error_code}: {error_text}"[:2048],
                    matched=matched,
                    request_id=request_id,
                )
            )
        if self._pending is not None:
            pending, self._pending = self._pending, None
            answer = next((e.decision for e in effects if isinstance(e, PublishDecision)), None)
            held = self.settings.hold_on_turnover and self.settings.drop_held_turnovers
            if held and answer is not None and answer.source == "system2" and pending.scene.seq > answer.seq:
                # Captured while the robot stood still for this very reply: the same place, now
                # answered. The answer goes out again under its seq (the executor waits on the
                # newest turnover); asking again would stop the robot for another System Two latency.
                effects += self._final(answer_for_held(answer, pending.scene))
            elif pending.scene.seq > self._last_final_seq:
                self._inflight = pending
                effects.append(SendThink(pending.request))
        return effects

    # -- state

    @property
    def destination_text(self) -> str | None:
        if self.table is not None:
            return self.table.destination_text
        if self.goal is None:
            return None
        return self.goal.destination_text or destination_from_goal(self.goal.text)

    @property
    def think_in_flight(self) -> bool:
        return self._inflight is not None

    # -- helpers

    def _numbers_behind(self, action: Action) -> str | None:
        """Why the door numbers passed say the goal is behind while System One walks on (once
        a leg: System Two decides, and a turn starts a new leg); None otherwise."""
        if (
            not self.settings.turnover_on_numbers
            or action.kind is not ActionKind.FORWARD
            or self._numbers_leg == self.memory.leg
        ):
            return None
        goal = parse_room(self.destination_text or "")
        if goal is None:
            return None
        placed = [(r, at) for p, at in self.memory.placed_plates_now() if (r := parse_room(p)) is not None]
        why = goal_behind([r for r, _ in placed], goal, [at for _, at in placed])
        if why is not None:
            self._numbers_leg = self.memory.leg
        return why

    def _door_remembered(self, scene: SceneDescription, verdict: Verdict) -> Verdict:
        """Arrival at the goal's door placed by an earlier scene (its plate's bearing and the
        side wall, executor odometry), once the robot is beside it: a plate on the right wall
        behind its door leaves the side camera ~0.5 m before the door is reached, and the key
        frame after it has the door beside or just passed. The same leg only (a turn is another
        corridor). The door is placed from the pose of the latest executor/state, which runs
        ahead of the scene's capture by System One's latency: it is remembered that much (~0.3 m
        at cruise speed) farther on, inside the tolerance."""
        pose, door = self.pose, door_geometry(self.settings)
        if pose is None or door is None:
            return verdict
        heading = (math.cos(pose.yaw), math.sin(pose.yaw))
        placed = verdict.arrival.door_ahead_m
        if placed is not None:
            x, y = pose.x + placed * heading[0], pose.y + placed * heading[1]
            g = self._goal_door
            reads = 1  # another door (or the first read): counted anew
            if (
                g is not None
                and g.leg == self.memory.leg
                and math.hypot(g.x - x, g.y - y) <= self.settings.remembered_door_agreement_m
            ):
                reads = g.reads + 1  # the same door again
            self._goal_door = _GoalDoor(x, y, self.memory.leg, scene.seq, reads)
            return verdict  # the plate in view decides: check_arrival said not yet
        g = self._goal_door
        if g is None or g.leg != self.memory.leg or g.reads < self.settings.remembered_door_reads:
            return verdict
        along = (g.x - pose.x) * heading[0] + (g.y - pose.y) * heading[1]
        behind = door.tolerance_m + door.lead_m
        if not -behind <= along <= door.tolerance_m:
            return verdict
        why = (
            f"arrived at the door (odometry): the goal's door, placed by its plate at scene {g.seq}, "
            f"is {along:+.2f} m along the corridor"
        )
        return Verdict(IDLE, "arrival", why, verdict.arrival, verdict.match)

    def _up_to_the_wall(self, action: Action, reason: str) -> tuple[Action, str]:
        """System One's TurnBack (the dead-end row) is taken at the wall: with the wall ahead
        within matcher.dead_end_approach_m, or within matcher.dead_end_confirm_m while neither
        diagonal ultrasonic sensor sees a side opening ahead (executor/state openings_ahead).
        Farther, or with a side opening ahead, Forward: a corner's mouth shows on the side
        cameras only once the robot is in it, and the dead-end row matches 2-3 m before."""
        s, ahead = self.settings, self.range_ahead_m
        if action.kind is not ActionKind.TURN_BACK or s.dead_end_approach_m is None or ahead is None:
            return action, reason
        if ahead <= s.dead_end_approach_m:
            return action, reason
        opening = self.openings_ahead or []
        limit = s.dead_end_approach_m if opening or s.dead_end_confirm_m is None else s.dead_end_confirm_m
        if ahead <= limit:
            return action, f"{reason}; the wall {ahead:.1f} m ahead, no side opening before it"[:2048]
        seen = f"an opening on the {' and '.join(opening)} ahead, " if opening else ""
        why = f"{reason}; {seen}the wall is {ahead:.1f} m ahead (> {limit:g} m): up to it"
        return Action(kind=ActionKind.FORWARD), why[:2048]

    def _settle(self, turnover: _Turnover, action: Action, decision: Decision) -> None:
        """Remember System Two's Forward for a junction (where no sign was in sight or memory,
        or, with signs, an answer with no turn to follow), and a turn it planned for when that
        side opens (Decision.then)."""
        self._settled = None
        self._plan = None
        self._sign_turn = None
        then = decision.then
        shown = turnover.request.scene.texts  # with the signs the trip memory recalled
        goal = parse_room(self.destination_text or "")
        if (
            then is not None
            and action.kind is ActionKind.FORWARD
            and then.kind in (ActionKind.CW, ActionKind.CCW)
            and turnover.junction is not None
        ):
            answer = decision.model_copy(update={"action": action})
            keys = sign_keys(shown, goal)
            self._sign_turn = _Plan(answer, then, self.memory.leg, keys, self.odometer_m, tuple(shown))
            self._other_side_at_m, self._plan_side_seen = None, False
            if self.settings.follow_planned_turns:
                self._plan = self._sign_turn
        signed = _sign_lines(shown)
        settles = (
            self.settings.settle_unchanged_signs and then is None
            if signed
            else self.settings.settle_signless_junctions
        )
        if (
            settles
            and decision.source != "timeout"
            and action.kind is ActionKind.FORWARD
            and turnover.junction is not None
        ):
            self._settled = _Settled(
                decision.model_copy(update={"action": action}), turnover.junction, self.memory.leg,
                _plate_rooms(shown, goal), sign_keys(shown, goal),
                frozenset(a.kind for a in turnover.match.actions) if turnover.match else frozenset(),
            )  # fmt: skip

    def _check_plan_side(self, scene: SceneDescription) -> None:
        """End a sign's planned turn whose side did not open at the junction the robot crossed
        (matcher.plan_side_missing_m): the other side opened beside the robot, it drove that far
        on from there, the side closed again, and the planned side never opened. A board hung
        across from a side corridor's mouth is for the traffic coming out of it, and its arrows
        are not this corridor's (office A307 s19: 'A301-A307 ->' on the wall across from a
        left-only junction's mouth was followed through it, and the plan carried on to the next
        junction's right). The lines that sent the goal that way are left out on this leg, the
        plan ends, and the next turnover says why."""
        p, limit = self._sign_turn, self.settings.plan_side_missing_m
        if p is None or limit is None or self._plan_side_seen or not self._within_reach(p):
            return
        way = _way(p.then)
        other = "left" if way == "right" else "right"
        floor = openings.floor_by_direction(scene.spatial)
        if floor[way] >= openings.OPEN_FLOOR[way]:
            self._plan_side_seen = True  # its junction: the turn is System One's and the plan's
            return
        if floor[other] >= openings.OPEN_FLOOR[other]:
            if not openings.opening_ahead(scene.spatial, other) and self._other_side_at_m is None:
                self._other_side_at_m = self.odometer_m
            return  # ahead or beside: not crossed yet
        if self._other_side_at_m is None or self.odometer_m - self._other_side_at_m < limit:
            return
        lines = frozenset(k for k in p.signs if k[-1] == way)
        self.memory.dismiss(lines)
        named = [t.text for t in p.shown if sign_keys([t], None) & lines]
        self._side_missing = grammar.side_missing_note(
            named or ["-".join(k[:-1]) for k in sorted(lines)], way, other
        )
        self._sign_turn, self._plan_ended = None, True  # a reasoner keeping the plan drops it
        if self._plan is p:
            self._plan = None

    def _planned(self, scene: SceneDescription, match: MatchResult | None) -> Decision | None:
        """The turn System Two planned (within _within_reach), once its side is open beside the robot
        (as the offline reasoner judges it: iros.shared.openings), or Forward up to it while the
        mouth is still ahead (System One matching straight on and not yet the turn, the side not
        open: residential 513 s22 asked again for each such key frame, 20 s each); None (ask) at
        another place (out of reach), after a turn, in a protective stop, or when System One sees
        neither."""
        p = self._plan
        if p is None or self.pose is None or self.blocked_ahead or p.leg != self.memory.leg:
            return None
        if not self._within_reach(p) or match is None:
            return None
        if self._goal_plate(scene):
            return None  # the goal's door in sight: System Two judges the arrival
        way = _way(p.then)
        if self._sign_elsewhere(scene.texts, way, p.signs):
            return None  # a sign line in view, not shown then, sends the goal another way: ask
        floor = openings.floor_by_direction(scene.spatial)
        ahead = openings.floor_ahead(scene.spatial)
        still_ahead = openings.opening_ahead(scene.spatial, way) and ahead >= openings.APPROACH_FLOOR
        if p.then not in match.actions:
            on = any(a.kind is ActionKind.FORWARD for a in match.actions)
            if not on or floor[way] >= openings.OPEN_FLOOR[way]:
                return None
            action, what = Action(kind=ActionKind.FORWARD), f"the {way} opening not in view yet: on up to it"
        elif floor[way] < openings.OPEN_FLOOR[way] or still_ahead:
            action, what = Action(kind=ActionKind.FORWARD), f"the {way} opening is still ahead: up to it"
        else:
            action, what = p.then, f"the {way} is open beside the robot now"
        reason = f"{what}, as System Two planned at scene {p.answer.seq}: {p.answer.reason}"
        return _remembered(
            p.answer, scene, match, reason, action=action, then=None if action == p.then else p.then
        )

    def _turn_against_memory(
        self, scene: SceneDescription, action: Action, why: str, match: MatchResult
    ) -> list[Effect] | None:
        """System One's lone turn (one row matched, no turnover) where the trip knows better
        (matcher.system_one_turns_follow_memory): at the junction where System Two answered
        Forward with the other turn to follow (a sign's), Forward on to it, System Two's answer
        again; into a way already taken from this junction (the way the robot came by, or a
        branch that led back here), a turnover, so System Two hears it. textureless_a 207 s5:
        a T's board said right, the table's "opening on the left" row turned left, and a second
        lone left at the T's mouth sent the robot back down the corridor it came by. At a
        junction System Two settled Forward with this turn offered, and nothing new in view
        since, its Forward again (textureless_a 209 s14: a lone left 2.8 s after "the corridor
        goes on ahead" turned into a dead end). None: the turn stands."""
        if (
            not self.settings.system_one_turns_follow_memory
            or action.kind not in (ActionKind.CW, ActionKind.CCW)
            or self.pose is None
        ):
            return None
        here = self.junctions.near(self.pose)
        p = self._sign_turn
        if p is not None and self._within_reach(p) and p.then.kind is not action.kind:
            reason = (
                f"{why}, but System Two answered at scene {p.answer.seq} to go on and turn "
                f"{_way(p.then)}: on up to it ({p.answer.reason})"
            )
            return self._final(_remembered(p.answer, scene, match, reason))
        s = self._unchanged_since_settled(scene)
        if s is not None and action.kind in s.offered:  # a settled answer is always a Forward
            reason = (
                f"{why}, but System Two answered Forward at this junction at scene {s.answer.seq} "
                f"with the {_way(action)} in view, and no sign or new plate since: {s.answer.reason}"
            )
            return self._final(_remembered(s.answer, scene, match, reason))
        way = _way(action)
        if here is not None and any(relative_way(h, self.pose.yaw) == way for h in here.taken):
            return self._turnover(scene, f"{why}, but the {way} was taken from here before", match)
        return None

    def _within_reach(self, plan: _Plan) -> bool:
        """A planned turn holds on the leg it was planned on, for matcher.plan_reach_m of
        odometry: the sign that asked for it is read 3-6 m before the side opens, farther than
        the junction memory's radius from that turnover (office A308 s21 planned its left 4.3 m
        before the mouth, lost the plan at 3 m and stopped twice more for System Two)."""
        return plan.leg == self.memory.leg and self.odometer_m - plan.at_m <= self.settings.plan_reach_m

    def _goal_plate(self, scene: SceneDescription) -> bool:
        """The goal's door plate is read in the scene (where it is, System Two decides)."""
        goal = self.destination_text
        return goal is not None and any(grammar.names_room(t.text, goal) for t in scene.texts)

    def _sign_elsewhere(
        self, texts: list[OcrText], way: str, shown: frozenset[tuple[str, ...]] = frozenset()
    ) -> bool:
        """A sign line in view lists the goal with an arrow other than ``way``, and it is not
        one System Two was ``shown`` (its sign_keys) when it planned: residential 513 s22 asked
        four times in 3 m (20 s each) on the approach to one turn, twice for a line it had seen."""
        goal = parse_room(self.destination_text or "")
        if goal is None:
            return False
        return any(key[-1] != way for key in sign_keys(texts, goal) - shown)

    def _settled_answer(self, scene: SceneDescription, match: MatchResult | None) -> Decision | None:
        """System Two's Forward again for a turnover at the junction it settled: the same place
        (junction memory), no turn since, Forward still matched (or nothing matched, with the
        range ahead clear: "on up to the end before turning back" took six 20 s answers half a
        metre apart in textureless_a 205 s6), no sign line it was not shown (in view or
        recalled), no new plate; a person who decided to go straight on does not stop again a
        metre further. None: ask."""
        s = self._unchanged_since_settled(scene)
        if s is None or match is None:
            return None
        if match.actions and s.answer.action not in match.actions:
            return None
        if not match.actions and not self._clear_ahead():
            return None  # nothing matched (a dead end's approach): on only while the range is clear
        reason = (
            f"the junction System Two answered at scene {s.answer.seq}, no sign or new plate since: "
            f"{s.answer.reason}"
        )
        return _remembered(s.answer, scene, match, reason)

    def _unchanged_since_settled(self, scene: SceneDescription) -> _Settled | None:
        """System Two's settled Forward, while nothing it was not shown has come up: the same
        junction (junction memory) on the same leg, the way ahead not blocked, no goal plate, no
        sign line (in view or recalled) and no plate it was not shown (where it answered on a sign:
        matcher.plates_reopen_signed_answers). None: ask again."""
        s = self._settled
        if s is None or self.pose is None or self.blocked_ahead or s.leg != self.memory.leg:
            return None
        if self.junctions.near(self.pose) is not s.junction or self._goal_plate(scene):
            return None
        goal = parse_room(self.destination_text or "")
        if sign_keys([*scene.texts, *self.memory.recalled_signs(scene)], goal) - s.signs:
            return None
        signed_only = s.signs and not self.settings.plates_reopen_signed_answers
        if not signed_only and _plate_rooms(scene.texts, goal) - s.plates:
            return None
        return s

    def _clear_ahead(self) -> bool:
        """The executor's range straight ahead is farther than matcher.dead_end_approach_m (where a
        dead end is turned back from); an unknown range, or no approach distance, is not clear."""
        limit, ahead = self.settings.dead_end_approach_m, self.range_ahead_m
        return limit is not None and ahead is not None and ahead > limit

    def _request_table(self) -> RequestTable:
        assert self.goal is not None
        self._requests += 1
        self._table_attempts += 1
        frames = self.frames[max(self.frames)] if self.frames else None
        request = TableRequest(
            request_id=_short("t", self._requests, self.goal.id), goal=self.goal, frames=frames
        )
        self._table_request = RequestTable(request, self._table_attempts)
        self._table_in_flight = True
        return self._table_request

    def _final(self, decision: Decision) -> list[Effect]:
        self._last_final_seq = max(self._last_final_seq, decision.seq)
        if self._pending is not None and self._pending.scene.seq <= decision.seq:
            self._pending = None  # System One moved on; that turnover no longer matters
        return [PublishDecision(decision)]

    def _safety_notes(self, scene: SceneDescription) -> SceneDescription:
        """The executor's protective stop or its range straight ahead, the side walls' distances
        (to place a door plate), and a planned turn that ended, as notes for System Two."""
        notes = list(scene.notes)
        if self._plan_ended:
            notes.append(grammar.PLAN_ENDED_NOTE)
            self._plan_ended = False
        if self._side_missing is not None:
            notes.append(self._side_missing)
            self._side_missing = None
        if self.blocked_ahead:
            notes.append(grammar.BLOCKED_NOTE)
        elif self.range_ahead_m is not None:
            notes.append(grammar.range_note(self.range_ahead_m))
        if self.walls:
            notes.append(grammar.walls_note(self.walls))
        if len(notes) == len(scene.notes):
            return scene
        return scene.model_copy(update={"notes": [n[:512] for n in notes][-32:]})

    def _turnover(self, scene: SceneDescription, why: str, match: MatchResult | None) -> list[Effect]:
        assert self.goal is not None
        self._requests += 1
        frames = self.frames.get(scene.seq) or (self.frames[max(self.frames)] if self.frames else None)
        request = ThinkRequest(
            request_id=_short("k", self._requests, self.goal.id),
            goal=self.goal,
            # with the signs and plates read before it, and the ways taken from this junction
            scene=self._safety_notes(self.junctions.recall(self.memory.recall(scene), self.pose)),
            frames=frames,
            table=self.table,
            deadline_s=min(self.settings.think_deadline_s, 600.0),
        )
        turnover = _Turnover(request, scene, why, match, self.junctions.current)
        effects: list[Effect] = []
        if self.settings.hold_on_turnover:
            effects.append(
                PublishDecision(
                    Decision(
                        seq=scene.seq,
                        stamp=scene.stamp,
                        action=HOLD,
                        source="system1",
                        reason=f"turnover to System Two: {why}"[:2048],
                        matched=match.matched_conditions() if match is not None else [],
                        request_id=request.request_id,
                        turnover=True,  # the executor waits (stops or creeps) until a final decision
                    ),
                    final=False,
                )
            )
        if self._inflight is None:
            self._inflight = turnover
            effects.append(SendThink(request))
        else:
            if self._pending is not None:
                effects.append(
                    Rejected(
                        "superseded_turnover", f"scene {self._pending.scene.seq} replaced by {scene.seq}"
                    )
                )
            self._pending = turnover
        return effects
