"""The trip state machine: goal, table, matching, turnovers, arrival, bad input."""

from __future__ import annotations

import pytest

from iros.matcher.embedding import CachedEmbedder
from iros.matcher.trip import Phase, PublishDecision, Rejected, RequestTable, SendThink, Speedometer, Trip
from iros.shared.config import MatcherSettings
from iros.shared.messages import (
    Action,
    ActionKind,
    Decision,
    ExecutorState,
    Goal,
    OcrText,
    Pose2D,
    SceneDescription,
)
from tests.matcher.samples import frame_set
from tests.matcher.scenes import (
    BACK,
    FORWARD,
    LEFT,
    RIGHT,
    TURNS,
    corridor,
    dead_end,
    fact,
    left_corner,
    ocr,
    scene,
    t_junction,
    table,
    walls,
)
from tests.plates import plate

pytestmark = pytest.mark.unit
GOAL = Goal(id="g-1", text="go to room 306", destination_text="306")
SETTINGS = MatcherSettings(table_retries=1, table_retry_backoff_s=2.0, table_retry_interval_s=30.0)


def decisions(effects: list) -> list[Decision]:
    return [e.decision for e in effects if isinstance(e, PublishDecision) and e.final]


def thinks(effects: list) -> list[SendThink]:
    return [e for e in effects if isinstance(e, SendThink)]


def started(minilm: CachedEmbedder, settings: MatcherSettings = SETTINGS) -> tuple[Trip, RequestTable]:
    trip = Trip(settings, minilm)
    trip.on_frames(frame_set(0))
    (request,) = trip.on_goal(GOAL, now=0.0)
    assert isinstance(request, RequestTable)
    return trip, request


def test_goal_requests_a_table_with_the_start_images(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    assert trip.phase is Phase.AWAITING_TABLE and request.attempt == 1
    assert request.request.goal == GOAL and request.request.frames is not None
    assert request.request.frames.seq == 0
    assert trip.on_goal(GOAL, now=1.0)[0] == Rejected("duplicate_goal", "goal g-1 is already the trip")


def test_unique_match_is_a_system_one_decision(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    assert trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0) == []
    assert trip.phase is Phase.MATCHING and trip.health == "ok"
    (decision,) = decisions(trip.on_scene(corridor(seq=5)))
    assert decision.action == FORWARD and decision.source == "system1" and decision.seq == 5
    assert decision.matched and decision.matched[0].score == 1.0
    (decision,) = decisions(trip.on_scene(left_corner(seq=6)))
    assert decision.action == LEFT


def test_no_table_means_turnovers_only_with_a_health_reason(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(
        request.request.request_id, None, "unavailable: nothing serves reasoner/table", now=1.0
    )
    assert trip.health.startswith("degraded: no condition-action table (unavailable")
    assert "retry 2/2 in 2 s" in trip.health
    effects = trip.on_scene(corridor(seq=1))
    (think,) = thinks(effects)
    assert think.request.table is None and think.request.scene.seq == 1
    hold = next(e for e in effects if isinstance(e, PublishDecision))
    assert (
        not hold.final
        and hold.decision.action.kind is ActionKind.HOLD
        and "no table yet" in hold.decision.reason
    )
    # retries on the back-off, then on the slow interval, and recovers when a table comes
    assert trip.due(now=2.0) == []
    (retry,) = trip.due(now=3.1)
    assert isinstance(retry, RequestTable) and retry.attempt == 2
    trip.on_table_reply(retry.request.request_id, None, "timeout: no reply", now=4.0)
    assert "asking again every 30 s" in trip.health
    assert trip.due(now=10.0) == []
    (late,) = trip.due(now=34.5)
    assert isinstance(late, RequestTable)
    trip.on_table_reply(late.request.request_id, TURNS, None, now=35.0)
    assert trip.health == "ok" and trip.phase is Phase.MATCHING


def test_bad_tables_are_rejected_with_a_counted_reason(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    holds = table(("There is a floor on the front side.", Action(kind=ActionKind.HOLD)))
    (rejected,) = trip.on_table_reply(request.request.request_id, holds, None, now=1.0)
    assert rejected.reason == "unknown_action" and "Hold" in rejected.detail
    assert trip.table is None and "degraded" in trip.health
    (retry,) = trip.due(now=5.0)
    other = table(("There is a floor on the front side.", FORWARD), goal_id="someone-else")
    (rejected,) = trip.on_table_reply(retry.request.request_id, other, None, now=6.0)
    assert rejected.reason == "wrong_goal"
    (stale,) = trip.on_table_reply("t-old", TURNS, None, now=7.0)
    assert stale.reason == "stale_table"


def test_stale_empty_and_goalless_scenes_are_rejected(minilm: CachedEmbedder) -> None:
    trip = Trip(SETTINGS, minilm)
    assert trip.on_scene(corridor(seq=1))[0].reason == "no_goal"
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    assert decisions(trip.on_scene(corridor(seq=10)))
    (stale,) = trip.on_scene(corridor(seq=9))
    assert stale.reason == "stale_scene"
    assert trip.on_scene(corridor(seq=10))[0].reason == "stale_scene"
    (empty,) = trip.on_scene(scene(11, []))
    assert empty.reason == "empty_scene"


def test_turnover_reply_becomes_a_system_two_decision(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    trip.on_frames(frame_set(3))
    effects = trip.on_scene(t_junction(seq=3))
    (think,) = thinks(effects)
    assert think.request.frames is not None and think.request.frames.seq == 3  # the scene's own images
    assert think.request.table == TURNS and think.request.deadline_s == SETTINGS.think_deadline_s
    answer = Decision(
        seq=3, stamp=1.0, action=LEFT, source="system2", reason="sign points left", reasoning="…"
    )
    (decision,) = decisions(trip.on_think_reply(think.request.request_id, answer, None, None))
    assert decision.source == "system2" and decision.action == LEFT and decision.seq == 3
    assert "2 actions matched" in decision.reason and decision.reasoning == "…"
    assert {m.action for m in decision.matched} == {LEFT, Action.parse("CW(90)")}


def test_timeout_is_hold_and_a_slow_reasoner_never_overrides_system_one(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (first,) = thinks(trip.on_scene(t_junction(seq=1)))
    # while System Two thinks, the next frames are still matched; a second turnover waits
    assert thinks(trip.on_scene(t_junction(seq=2))) == []
    (hold,) = decisions(
        trip.on_think_reply(first.request.request_id, None, "timeout", "no reply within 25 s")[:1]
    )
    assert hold.action.kind is ActionKind.HOLD and hold.source == "timeout" and hold.seq == 1
    # the waiting turnover went out when the first one ended
    assert trip.think_in_flight
    (decision,) = decisions(trip.on_scene(corridor(seq=3)))
    assert decision.source == "system1"
    late = Decision(seq=2, stamp=1.0, action=LEFT, source="system2")
    effects = trip.on_think_reply(trip._inflight.request.request_id, late, None, None)  # type: ignore[union-attr]
    assert decisions(effects) == [] and effects[0].reason == "superseded_think"


def test_estop_from_system_two_becomes_hold(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (think,) = thinks(trip.on_scene(t_junction(seq=1)))
    estop = Decision(seq=1, stamp=1.0, action=Action(kind=ActionKind.ESTOP), source="system2")
    (decision,) = decisions(trip.on_think_reply(think.request.request_id, estop, None, None))
    assert decision.action.kind is ActionKind.HOLD and "EStop" in decision.reason


def test_system_two_answering_idle_ends_the_trip(minilm: CachedEmbedder) -> None:
    """System Two judging the goal reached (Idle) is an arrival too: later scenes are not
    decided, so the robot is not sent on from the door it stopped at."""
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (think,) = thinks(trip.on_scene(t_junction(seq=1)))
    idle = Action(kind=ActionKind.IDLE)
    here = Decision(seq=1, stamp=1.0, action=idle, source="system2", reason="plate 306")
    (decision,) = decisions(trip.on_think_reply(think.request.request_id, here, None, None))
    assert decision.action.kind is ActionKind.IDLE and decision.source == "system2"
    assert trip.phase is Phase.ARRIVED
    assert trip.on_scene(corridor(seq=2))[0].reason == "arrived"


def test_arrival_is_idle_and_ends_the_trip(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    # read ahead on the front camera, close: not yet (the plate hangs beside the door)
    ahead = scene(3, walls(), [ocr("306", region="immediate")])
    assert all(d.source != "arrival" for d in decisions(trip.on_scene(ahead)))
    # on the left camera, the door beside the robot (plate 0.75 m ahead, 1 m to the left)
    beside = OcrText(text="306", camera="left", box=(0.53, 0.45, 0.59, 0.557), confidence=0.9)
    plate = scene(4, walls(), [beside])
    (decision,) = decisions(trip.on_scene(plate))
    assert decision.action.kind is ActionKind.IDLE and decision.source == "arrival"
    assert "OCR text alone" in decision.reason and "its door +0.0" in decision.reason
    assert trip.phase is Phase.ARRIVED
    assert trip.on_scene(corridor(seq=5))[0].reason == "arrived"


def test_new_goal_replaces_the_trip(minilm: CachedEmbedder) -> None:
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (think,) = thinks(trip.on_scene(t_junction(seq=7)))
    (second,) = trip.on_goal(Goal(id="g-2", text="go to room 410"), now=2.0)
    assert isinstance(second, RequestTable) and second.request.goal.id == "g-2"
    assert trip.table is None and trip.phase is Phase.AWAITING_TABLE and trip.destination_text == "410"
    assert (
        trip.on_think_reply(think.request.request_id, None, "timeout", "x")[0].reason == "stale_think_reply"
    )
    assert trip.on_table_reply(request.request.request_id, TURNS, None, now=3.0)[0].reason == "stale_table"
    # seq numbering starts afresh with the new trip
    assert thinks(trip.on_scene(corridor(seq=1)))


def test_a_turnover_seen_while_holding_is_answered_by_the_reply(minilm: CachedEmbedder) -> None:
    """The robot stands still for System Two; re-described frames of the same place must not
    stop it there for another think once the reply has come."""
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (first,) = thinks(trip.on_scene(t_junction(seq=1)))
    assert thinks(trip.on_scene(t_junction(seq=2))) == []  # waits behind the first
    answer = Decision(seq=1, stamp=1.0, action=LEFT, source="system2", reason="sign points left")
    effects = trip.on_think_reply(first.request.request_id, answer, None, None)
    # the answer goes out for the held scene too: the executor waits on its newest turnover
    assert [(d.seq, d.action) for d in decisions(effects)] == [(1, LEFT), (2, LEFT)]
    assert thinks(effects) == [] and not trip.think_in_flight
    # without holding (the executor creeps), the waiting turnover is a new place and goes out
    creeping = SETTINGS.model_copy(update={"drop_held_turnovers": False})
    trip, request = started(minilm, creeping)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (first,) = thinks(trip.on_scene(t_junction(seq=1)))
    trip.on_scene(t_junction(seq=2))
    (again,) = thinks(trip.on_think_reply(first.request.request_id, answer, None, None))
    assert again.request.scene.seq == 2


@pytest.mark.parametrize("moving", ["CCW", "Recovery"])
def test_scenes_are_not_decided_while_the_executor_turns(minilm: CachedEmbedder, moving: str) -> None:
    """A view in motion during an atomic turn or a recovery (it rotates 45° and steps aside): no
    decision (the executor would drop it; seen under load: a side camera's plate read mid-recovery
    placed its door 1 m away from 8 m off and ended the trip), and no turnover that would stop
    the turn half-way for a System Two latency."""
    from iros.shared.messages import ExecutorState

    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    action = LEFT if moving == "CCW" else None
    trip.on_executor_state(ExecutorState(stamp=1.0, state=moving, action=action, progress=0.4))
    (paused,) = trip.on_scene(t_junction(seq=1))
    assert isinstance(paused, Rejected) and paused.reason == "turning"
    assert trip.on_scene(corridor(seq=2))[0].reason == "turning"
    trip.on_executor_state(ExecutorState(stamp=2.0, state="Forward", action=FORWARD))
    (decision,) = decisions(trip.on_scene(corridor(seq=3)))
    assert decision.action == FORWARD
    assert thinks(trip.on_scene(t_junction(seq=4)))


def test_system_two_is_told_when_the_executor_is_blocked_ahead(minilm: CachedEmbedder) -> None:
    """A protective stop (a wall at arm's length after a recovery) goes to System Two as a note,
    so it does not answer Forward into it again (the VLM gets the same sentence)."""
    from iros.shared import text as grammar
    from iros.shared.messages import ExecutorState

    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    (free,) = thinks(trip.on_scene(t_junction(seq=1)))
    assert not grammar.blocked_from_notes(free.request.scene.notes)
    trip.on_think_reply(free.request.request_id, None, None, None)
    trip.on_executor_state(ExecutorState(stamp=2.0, state="Hold", safety="protect", reason="blocked: ..."))
    (blocked,) = thinks(trip.on_scene(t_junction(seq=2)))
    assert grammar.blocked_from_notes(blocked.request.scene.notes)
    assert grammar.range_from_notes(blocked.request.scene.notes) is None
    # moving, the range straight ahead goes with the question instead
    trip.on_think_reply(blocked.request.request_id, None, None, None)
    trip.on_executor_state(ExecutorState(stamp=3.0, state="Forward", range_ahead_m=3.4))
    (ranged,) = thinks(trip.on_scene(t_junction(seq=3)))
    assert grammar.range_from_notes(ranged.request.scene.notes) == 3.4
    assert not grammar.blocked_from_notes(ranged.request.scene.notes)
    assert grammar.walls_from_notes(ranged.request.scene.notes) == {}
    # the side walls' distances go too: the rule reasoner places a door plate by them
    trip.on_think_reply(ranged.request.request_id, None, None, None)
    trip.on_executor_state(ExecutorState(stamp=4.0, state="Forward", wall_left_m=1.0, wall_right_m=None))
    (walled,) = thinks(trip.on_scene(t_junction(seq=4)))
    assert grammar.walls_from_notes(walled.request.scene.notes) == {"left": 1.0}


def test_speedometer_from_odometry() -> None:
    meter = Speedometer(window_s=0.5)
    assert meter.speed_mps is None
    for k in range(10):  # 0.4 m/s
        meter.on_pose(k * 0.1, Pose2D(x=0.04 * k, y=0.0, yaw=0.0))
    assert meter.speed_mps == pytest.approx(0.4, abs=1e-6)
    for k in range(10, 20):  # standing after a stop
        meter.on_pose(k * 0.1, Pose2D(x=0.36, y=0.0, yaw=0.0))
    assert meter.speed_mps == pytest.approx(0.0, abs=1e-6)


def test_arrival_lead_follows_the_odometry_speed(minilm: CachedEmbedder) -> None:
    # the door 1.09 m ahead (plate on the left wall): arrival at cruise speed, not crawling
    door = plate("left", 1.09 + 0.75)
    for speed, arrives in ((0.4, True), (0.1, False)):
        trip, request = started(minilm)
        trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
        for k in range(6):
            pose = Pose2D(x=speed * 0.1 * k, y=0.0, yaw=0.0)
            trip.on_executor_state(ExecutorState(stamp=2.0 + 0.1 * k, state="Forward", pose=pose))
        found = decisions(trip.on_scene(scene(3, walls(), [door])))
        assert any(d.source == "arrival" for d in found) is arrives, speed


def test_the_goals_door_placed_by_its_plate_is_arrived_at_by_odometry(minilm: CachedEmbedder) -> None:
    """A plate on the right wall hangs behind its door (as one faces it): the side camera loses
    it ~0.5 m before the door, and the next key frame has the door beside the robot with no
    plate in view (signless crossing: the robot drove past its door). Placed by the side wall on
    two key frames that agree, the door is arrived at by the executor's odometry; a turn forgets
    it, and so does one read alone (textureless_b 105 s5: a sign line's fragment '105' on a wall
    farther on, placed as if a plate, stopped the robot 3.3 m short)."""
    door = plate("right", 0.55)  # door 1.3 m ahead, placed by the right wall (1.0 m)
    earlier = plate("right", 1.15)  # the same door from 0.6 m before

    def drive(trip: Trip, x: float, stamp: float) -> None:
        pose = Pose2D(x=x, y=0.0, yaw=0.0)
        trip.on_executor_state(
            ExecutorState(stamp=stamp, state="Forward", pose=pose, wall_left_m=1.0, wall_right_m=1.0)
        )

    def past_the_plate(reads: list) -> list[Decision]:
        trip, request = started(minilm)
        trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
        for i, (x, text) in enumerate(reads):
            drive(trip, x, 1.5 + i * 0.2)
            (seen,) = decisions(trip.on_scene(scene(2 + i, corridor().spatial, [text])))
            assert seen.source == "system1" and seen.action == FORWARD  # 1.3 m ahead: not yet
        drive(trip, 0.6, 3.0)
        (still,) = decisions(trip.on_scene(corridor(4)))  # the plate out of view; the door 0.7 m ahead
        assert still.source == "system1"
        drive(trip, 1.2, 4.0)
        return decisions(trip.on_scene(corridor(5)))

    (arrived,) = past_the_plate([(-0.6, earlier), (0.0, door)])
    assert arrived.source == "arrival" and arrived.action.kind is ActionKind.IDLE
    assert "odometry" in arrived.reason and "+0.10 m" in arrived.reason
    (alone,) = past_the_plate([(0.0, door)])
    assert alone.source == "system1"
    far_apart = plate("right", 0.55 + 0.6 + 1.5)  # 1.5 m off the other read: not one door
    (apart,) = past_the_plate([(-0.6, far_apart), (0.0, door)])
    assert apart.source == "system1"
    # the same, but a turn between: another corridor, the door is not beside the robot there
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    drive(trip, -0.6, 1.5)
    trip.on_scene(scene(2, corridor().spatial, [earlier]))
    drive(trip, 0.0, 2.0)
    trip.on_scene(scene(3, corridor().spatial, [door]))
    trip.on_executor_state(ExecutorState(stamp=3.0, state="CW", pose=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    trip.on_executor_state(ExecutorState(stamp=4.0, state="Forward", pose=Pose2D(x=1.2, y=0.0, yaw=0.0)))
    assert all(d.source != "arrival" for d in decisions(trip.on_scene(corridor(5))))


def test_plates_passed_running_away_ask_system_two_once(minilm: CachedEmbedder) -> None:
    # dead_end_behind: walking away from 306 past 311, 312: System One would walk on to the end
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def beside(label: str, camera: str) -> OcrText:
        return OcrText(text=label, camera=camera, box=(0.4, 0.4, 0.45, 0.46), confidence=0.9)

    ahead = corridor().spatial
    seq = 10
    effects: list = []
    reads = [("311", "left"), ("311", "left"), ("312", "right"), ("312", "right"), ("313", "left")]
    for label, camera in [*reads, ("313", "left")]:
        seq += 1
        effects = trip.on_scene(scene(seq, ahead, [beside(label, camera)]))
    (think,) = thinks(effects)
    held = [e.decision for e in effects if isinstance(e, PublishDecision) and not e.final]
    assert held and "it is behind" in held[0].reason
    # answered, the same corridor does not ask again
    trip.on_think_reply(think.request.request_id, None, "timeout", "x")
    again = trip.on_scene(scene(seq + 1, ahead, [beside("314", "right")]))
    assert not thinks(again) and decisions(again)[0].action == FORWARD
    # toward the goal: no question
    trip2, request2 = started(minilm)
    trip2.on_table_reply(request2.request.request_id, TURNS, None, now=1.0)
    for k, label in enumerate(("301", "301", "302", "302", "303", "303")):
        out = trip2.on_scene(scene(20 + k, ahead, [beside(label, "left")]))
        assert not thinks(out)


def side_branch(seq: int, texts: list[OcrText] | None = None) -> SceneDescription:
    """The corridor goes on and a hallway opens on the left: Forward and CCW both match."""
    return scene(
        seq,
        [
            *walls(left=False),
            fact("floor", "front", "front", "distant", 0.25),
            fact("floor", "left", "front", "distant", 0.3),
        ],
        texts,
    )


def test_a_signless_junction_answered_forward_is_crossed_without_asking_again(minilm: CachedEmbedder) -> None:
    """A crossing with no sign: System Two said straight on; the next key frames a metre on are
    turnovers again (the side opening is still in view), and each used to stop the robot for
    another System Two latency: three asks at every signless crossing of session 7's failing
    episodes (textureless_a 209, office A313, both out of time)."""
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    at(-1.0, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1, [plate("left", 3.0, text="302")])))
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="no sign; goes on ahead")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    at(0.0, 4.0)
    effects = trip.on_scene(side_branch(2, [plate("left", 2.0, text="302")]))  # the plate System Two saw
    assert thinks(effects) == [] and not [
        e for e in effects if isinstance(e, PublishDecision) and not e.final
    ]
    (again,) = decisions(effects)
    assert again.action == FORWARD and again.source == "system1" and again.seq == 2  # not asked
    assert "answered at scene 1" in again.reason
    # a new door plate is new evidence (the numbers may say turn): asked
    at(0.5, 5.0)
    assert thinks(trip.on_scene(side_branch(3, [ocr("304", "left", "left")])))
    trip.on_think_reply(trip._inflight.request.request_id, answer, None, None)


@pytest.mark.parametrize("case", ["sign", "signs_off", "far", "turned", "blocked", "timeout", "off"])
def test_a_junction_stays_unsettled_where_a_person_would_look_again(
    minilm: CachedEmbedder, case: str
) -> None:
    """A sign line System Two was not shown, a signed junction with matcher.settle_unchanged_signs
    off, another place, a turn since, a protective stop, an answer that was only a timeout, or
    the setting off: System Two is asked."""
    settings = SETTINGS.model_copy(
        update={"settle_signless_junctions": case != "off", "settle_unchanged_signs": case != "signs_off"}
    )
    trip, request = started(minilm, settings)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    trip.on_executor_state(ExecutorState(stamp=2.0, state="Hold", pose=Pose2D(x=-1.0, y=0.0, yaw=0.0)))
    first = [ocr("301-310 ->", "front", "right")] if case == "signs_off" else None
    (think,) = thinks(trip.on_scene(side_branch(1, first)))
    if case == "timeout":
        answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="timeout", reason="deadline")
    else:
        answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="on ahead")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    x = 5.0 if case == "far" else 0.0
    state = "Hold" if case == "blocked" else "Forward"
    safety = "protect" if case == "blocked" else "go"
    if case == "turned":
        trip.on_executor_state(ExecutorState(stamp=3.0, state="CCW", pose=Pose2D(x=-1.0, y=0.0, yaw=0.5)))
    trip.on_executor_state(
        ExecutorState(stamp=4.0, state=state, safety=safety, pose=Pose2D(x=x, y=0.0, yaw=0.0))
    )
    later = [ocr("301-310 <-", "front", "left")] if case == "sign" else None  # a line read anew
    assert thinks(trip.on_scene(side_branch(2, later))), case


@pytest.mark.parametrize("reopen", [False, True])
def test_new_plates_do_not_reopen_a_junction_settled_on_a_sign(minilm: CachedEmbedder, reopen: bool) -> None:
    """office A307 s19: 'A301-307 ↑' answered Forward, and door plates seen through the side
    mouth while crossing (none the goal's) asked four times in 2 m, 20 s each, for the same
    answer: a sign listing the goal decides before door numbers. With
    matcher.plates_reopen_signed_answers the new plate asks again."""
    settings = SETTINGS.model_copy(
        update={"follow_planned_turns": False, "plates_reopen_signed_answers": reopen}
    )
    trip, request = started(minilm, settings)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    trip.on_executor_state(ExecutorState(stamp=2.0, state="Hold", pose=Pose2D(x=-1.0, y=0.0, yaw=0.0)))
    board = [ocr("301-310 ↑", "front", "front")]
    (think,) = thinks(trip.on_scene(side_branch(1, board)))
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="sign: forward")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    trip.on_executor_state(ExecutorState(stamp=3.0, state="Forward", pose=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    effects = trip.on_scene(side_branch(2, [plate("left", 2.0, text="304")]))
    assert bool(thinks(effects)) is reopen
    if not reopen:
        (again,) = decisions(effects)
        assert again.action == FORWARD and "answered at scene 1" in again.reason


def test_a_signed_junction_answered_forward_is_crossed_while_no_new_line_is_read(
    minilm: CachedEmbedder,
) -> None:
    """office A313 s2: System Two answered 'A302-315 ↑ lists A313: forward', and the key frames
    a metre on each stopped the robot for another 20 s answer on the same board. The same lines
    again (OCR's '(-' for '<-', the board now out of view and recalled, or lines that do not
    list the goal) take that answer; a line naming the goal's way anew asks, and so does an
    answer with a turn to follow (Forward up to a mouth, then the turn), where the matcher does
    not carry planned turns out itself (matcher.follow_planned_turns off)."""
    trip, request = started(minilm, SETTINGS.model_copy(update={"follow_planned_turns": False}))
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    trip.on_executor_state(ExecutorState(stamp=2.0, state="Hold", pose=Pose2D(x=-1.0, y=0.0, yaw=0.0)))
    board = [ocr("301-310 ↑", "front", "front"), ocr("311-320 <-", "front", "left")]
    (think,) = thinks(trip.on_scene(side_branch(1, board)))
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="sign: forward")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    trip.on_executor_state(ExecutorState(stamp=3.0, state="Forward", pose=Pose2D(x=0.0, y=0.0, yaw=0.0)))
    same = [ocr("301-310 ↑", "front", "front"), ocr("311-320 (-", "front", "left"), ocr("EXIT ->")]
    effects = trip.on_scene(side_branch(2, same))
    assert thinks(effects) == []
    (again,) = decisions(effects)
    assert again.action == FORWARD and "answered at scene 1" in again.reason
    trip.on_executor_state(ExecutorState(stamp=4.0, state="Forward", pose=Pose2D(x=0.5, y=0.0, yaw=0.0)))
    assert thinks(trip.on_scene(side_branch(3))) == []  # out of view now: recalled, the same lines
    trip.on_executor_state(ExecutorState(stamp=5.0, state="Forward", pose=Pose2D(x=1.0, y=0.0, yaw=0.0)))
    (asked,) = thinks(trip.on_scene(side_branch(4, [ocr("305-309 <-", "left", "left")])))
    # an answer with a turn to follow is no settled Forward: the next turnover asks
    planned = answer.model_copy(update={"seq": 4, "then": LEFT})
    trip.on_think_reply(asked.request.request_id, planned, None, None)
    trip.on_executor_state(ExecutorState(stamp=6.0, state="Forward", pose=Pose2D(x=1.5, y=0.0, yaw=0.0)))
    assert thinks(trip.on_scene(side_branch(5, [ocr("305-309 <-", "left", "left")])))


def test_a_dead_end_is_turned_back_from_at_its_wall_not_metres_short(minilm: CachedEmbedder) -> None:
    """The dead-end row matches a corner's end wall from 2-3 m before its mouth, where the side
    cameras do not see the opening yet: session 7's glass 304 and textureless_b 103 turned back
    there and walked the first corridor 3 and 5 times. The robot drives on while the wall is
    farther than matcher.dead_end_confirm_m, or than dead_end_approach_m while a diagonal sensor
    sees a side opening ahead (executor/state openings_ahead); a real dead end is turned back
    from at dead_end_confirm_m, not walked to its wall."""
    dead = table(
        ("There is a floor on the front side, distant.", FORWARD),
        ("A wall is on the front side, immediate, and no hallway on the left or right.", BACK),
    )
    trip, request = started(minilm)  # the defaults: 1.0 m, 2.5 m
    trip.on_table_reply(request.request.request_id, dead, None, now=1.0)
    seen = []
    readings = [
        (3.1, []),
        (2.2, ["left"]),
        (1.6, ["left"]),
        (0.9, ["left"]),
        (2.2, []),
        (2.2, None),
        (None, None),
    ]
    for seq, (ahead, opening) in enumerate(readings, start=1):
        state = ExecutorState(stamp=float(seq), state="Forward", range_ahead_m=ahead, openings_ahead=opening)
        trip.on_executor_state(state)
        (decision,) = decisions(trip.on_scene(dead_end(seq)))
        seen.append(str(decision.action))
    # None: no diagonal sensors (the confirm distance alone), no range sensor (as the row says)
    assert seen == ["Forward", "Forward", "Forward", "TurnBack", "TurnBack", "TurnBack", "TurnBack"]
    anywhere = SETTINGS.model_copy(update={"dead_end_approach_m": None})
    trip, request = started(minilm, anywhere)
    trip.on_table_reply(request.request.request_id, dead, None, now=1.0)
    trip.on_executor_state(ExecutorState(stamp=1.0, state="Forward", range_ahead_m=3.1))
    assert decisions(trip.on_scene(dead_end(1)))[0].action == BACK


def test_a_turn_system_two_planned_is_carried_out_when_its_side_opens(minilm: CachedEmbedder) -> None:
    """A sign asked for the left before it was open: System Two answered Forward, then CCW
    (Decision.then). The junction's next turnovers used to stop the robot for System Two each
    (three 20 s asks to cover 1.5 m: residential 510 and textureless_a 209 ran out of time); now
    the matcher drives on while the mouth is ahead and turns once it is beside the robot."""
    planning = SETTINGS.model_copy(update={"follow_planned_turns": True})
    trip, request = started(minilm, planning)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    sign = [ocr("301-310 <-", "right", "right")]
    at(-2.0, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1, sign)))
    plan = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="approach", then=LEFT)
    trip.on_think_reply(think.request.request_id, plan, None, None)
    mouth_ahead = side_branch(2, sign)
    mouth_ahead = mouth_ahead.model_copy(
        update={"spatial": [*mouth_ahead.spatial, fact("floor", "front", "left", "immediate", 0.2)]}
    )
    at(-1.0, 3.0)
    effects = trip.on_scene(mouth_ahead)
    assert thinks(effects) == []
    (approach,) = decisions(effects)
    assert approach.action == FORWARD and approach.then == LEFT and "still ahead" in approach.reason
    at(0.0, 4.0)
    effects = trip.on_scene(side_branch(3, sign))  # the left camera looks down the branch now
    (turn,) = decisions(effects)
    assert thinks(effects) == [] and turn.action == LEFT and turn.source == "system1"  # not asked
    assert "planned at scene 1" in turn.reason
    # the turn done, the next question tells System Two the plan is over (a reasoner that
    # keeps it would turn left again at the next junction), once
    from iros.shared import text as grammar

    trip.on_executor_state(ExecutorState(stamp=5.0, state="CCW", pose=Pose2D(x=0.0, y=0.0, yaw=0.7)))
    trip.on_executor_state(ExecutorState(stamp=6.0, state="Forward", pose=Pose2D(x=0.0, y=5.0, yaw=1.57)))
    (next_junction,) = thinks(trip.on_scene(side_branch(4)))
    assert grammar.PLAN_ENDED_NOTE in next_junction.request.scene.notes
    trip.on_think_reply(next_junction.request.request_id, None, None, None)
    (later,) = thinks(trip.on_scene(side_branch(5)))
    assert grammar.PLAN_ENDED_NOTE not in later.request.scene.notes

    def planned_then_at_the_mouth(settings: MatcherSettings, texts: list[OcrText]) -> list:
        nonlocal trip
        trip, request = started(minilm, settings)
        trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
        at(-2.0, 2.0, "Hold")
        (think,) = thinks(trip.on_scene(side_branch(1, sign)))
        trip.on_think_reply(think.request.request_id, plan, None, None)
        at(0.0, 4.0)
        return thinks(trip.on_scene(side_branch(3, texts)))

    # a sign line in view that sends the goal another way is new evidence: asked
    assert planned_then_at_the_mouth(planning, [ocr("305-309 ->", "front", "front")])
    # without the setting System Two is asked as before
    assert planned_then_at_the_mouth(SETTINGS.model_copy(update={"follow_planned_turns": False}), sign)


@pytest.mark.parametrize(("planned_at", "asked"), [(-4.3, False), (-9.0, True)])
def test_a_planned_turn_holds_by_odometry_not_by_the_junction_radius(
    minilm: CachedEmbedder, planned_at: float, asked: bool
) -> None:
    """office A308 s21: its sign's left was planned 4.3 m before the mouth, beyond the junction
    memory's 3 m, and the plan was dropped there: two more 20 s asks, and the time ran out 4.6 m
    from the door. A plan holds for matcher.plan_reach_m (8 m) of the way driven on its leg; a
    mouth farther on than that is asked about, and System Two hears the plan is over."""
    from iros.shared import text as grammar

    planning = SETTINGS.model_copy(update={"follow_planned_turns": True})
    assert planning.junction_radius_m < 4.3 < planning.plan_reach_m < 9.0
    trip, request = started(minilm, planning)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    sign = [ocr("A308-A328 <-", "right", "right")]
    at(planned_at, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1, sign)))
    plan = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="approach", then=LEFT)
    trip.on_think_reply(think.request.request_id, plan, None, None)
    steps = round(-planned_at / 0.5)
    for i in range(steps):  # driven up to the mouth, half a metre per state
        at(planned_at + 0.5 * i, 3.0 + 0.5 * i)
    at(0.0, 30.0)
    effects = trip.on_scene(side_branch(3, sign))
    if not asked:
        (turn,) = decisions(effects)
        assert thinks(effects) == [] and turn.action == LEFT and "planned at scene 1" in turn.reason
        return
    (again,) = thinks(effects)
    assert grammar.PLAN_ENDED_NOTE in again.request.scene.notes


def test_a_planned_turn_drives_on_until_its_side_is_in_view_and_asks_only_for_new_signs(
    minilm: CachedEmbedder,
) -> None:
    """residential 513 s22: System Two planned the left ('509-518 <-', the left not open yet),
    then was asked three more times in 3 m, 20 s each: key frames where System One matched
    straight on and the right but not yet the left, and a line it had been shown already ('501-520 ->', of
    another traffic's board) counted as new. Straight on matched and the side not open: on up
    to it; a line System Two was shown: no question; a line it was not shown, or straight on no
    longer matched: asked."""
    planning = SETTINGS.model_copy(update={"follow_planned_turns": True})

    def at(trip: Trip, x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    shown = [ocr("309-318 <-", "right", "right"), ocr("301-320 ->", "right", "right")]

    def planned() -> Trip:
        trip, request = started(minilm, planning)
        trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
        at(trip, -3.0, 2.0, "Hold")
        (think,) = thinks(trip.on_scene(side_branch(1, shown)))
        plan = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="approach", then=LEFT)
        trip.on_think_reply(think.request.request_id, plan, None, None)
        at(trip, -2.0, 3.0)
        return trip

    trip = planned()
    right_first = scene(
        2,
        [
            *walls(right=False),
            fact("floor", "front", "front", "distant", 0.25),
            fact("floor", "right", "front", "distant", 0.3),
        ],
    )  # Forward and CW matched, the planned left's mouth not in view yet
    effects = trip.on_scene(right_first)
    (on,) = decisions(effects)
    assert thinks(effects) == [] and on.action == FORWARD and on.then == LEFT
    assert "not in view yet" in on.reason
    effects = trip.on_scene(side_branch(3, shown))  # the same lines again, the left open now
    assert thinks(effects) == [] and decisions(effects)[0].action == LEFT
    new_line = [ocr("301-330 ↑", "right", "right")]
    assert thinks(planned().on_scene(side_branch(4, new_line)))  # not shown: new evidence
    trip = planned()
    at(trip, -2.0, 4.0, "Forward")
    assert thinks(trip.on_scene(scene(5, [*walls(), fact("floor", "front", "front", "distant", 0.02)])))


@pytest.mark.parametrize("limit", [1.5, None])
def test_a_planned_turn_whose_side_the_junction_lacks_was_another_traffics_board(
    minilm: CachedEmbedder, limit: float | None
) -> None:
    """office A307 s19: 'A301-A307 ->' hung on the right wall across from a left-only junction's
    mouth (the board of those coming out of it); System Two planned the right, the robot crossed
    that junction (the left opened and closed again, the right never did), and the plan, then the
    recalled line, turned it into the next junction's right, away from the goal. With
    matcher.plan_side_missing_m the crossing ends the plan: the next junction is asked about,
    with the line left out and a note saying why; without it, the plan turns there."""
    from iros.shared import text as grammar

    settings = SETTINGS.model_copy(update={"follow_planned_turns": True, "plan_side_missing_m": limit})
    trip, request = started(minilm, settings)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    board = [ocr("301-307 ->", "right", "right")]
    at(-3.0, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1, board)))
    plan = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="approach", then=RIGHT)
    trip.on_think_reply(think.request.request_id, plan, None, None)
    for seq, x in ((2, 0.0), (3, 1.0)):  # beside the left mouth: on, as planned
        at(x, 2.0 + seq)
        effects = trip.on_scene(side_branch(seq, board))
        assert thinks(effects) == [] and decisions(effects)[0].action == FORWARD
    at(2.2, 6.0)
    trip.on_scene(corridor(4))  # the left closed again, the right never opened: crossed
    at(4.0, 7.0)
    right_branch = scene(
        5,
        [
            *walls(right=False),
            fact("floor", "front", "front", "distant", 0.25),
            fact("floor", "right", "front", "distant", 0.3),
        ],
        board,
    )
    effects = trip.on_scene(right_branch)
    if limit is None:
        (turn,) = decisions(effects)
        assert thinks(effects) == [] and turn.action == RIGHT and "planned at scene 1" in turn.reason
        return
    (asked,) = thinks(effects)
    notes = asked.request.scene.notes
    assert grammar.PLAN_ENDED_NOTE in notes
    assert any("'301-307 ->' sent the goal right" in n and "opened on the left only" in n for n in notes)
    assert [t.text for t in asked.request.scene.texts] == []  # neither in view nor recalled
    trip.on_think_reply(asked.request.request_id, None, None, None)
    at(4.5, 8.0)
    (again,) = thinks(trip.on_scene(right_branch.model_copy(update={"seq": 6, "stamp": 106.0})))
    assert not any("sent the goal" in n for n in again.request.scene.notes)  # told once


@pytest.mark.parametrize("on", [True, False])
def test_system_one_does_not_turn_against_what_the_trip_knows(minilm: CachedEmbedder, on: bool) -> None:
    """textureless_a 207 s5: a T's board said right ('206-207 ->'), System Two answered Forward
    (the right not open yet), and the table's lone 'opening on the left' row turned left; at the
    T's mouth a second lone left sent the robot back down the corridor it came by (3 walks, out
    of time). With matcher.system_one_turns_follow_memory, System One's lone turn against System
    Two's sign turn is Forward, and one into a way taken from this junction asks System Two;
    without it, both turns are taken as before."""
    settings = SETTINGS.model_copy(
        update={"system_one_turns_follow_memory": on, "follow_planned_turns": False}
    )  # System Two answers each turnover here (a planned turn carried out: the planned-turn tests)
    trip, request = started(minilm, settings)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, y: float, yaw: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=y, yaw=yaw)))

    at(-8.0, 0.0, 0.0, 1.0)  # the trip began down the corridor: the way behind was driven
    at(-2.0, 0.0, 0.0, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1, [ocr("301-310 ->", "front", "front")])))
    plan = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="not open yet", then=RIGHT)
    trip.on_think_reply(think.request.request_id, plan, None, None)
    at(-1.5, 0.0, 0.0, 3.0)
    effects = trip.on_scene(left_corner(2))  # System One: the left opens, nothing else matched
    assert thinks(effects) == []
    (decision,) = decisions(effects)
    if on:
        assert decision.action == FORWARD and "turn right" in decision.reason and "scene 1" in decision.reason
    else:
        assert decision.action == LEFT
    # the turn it does take (System Two's own answer here), then a lone left at the junction's
    # mouth: that is back down the corridor the robot came by
    at(-1.0, 0.0, 0.0, 4.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(3)))
    turn = Decision(seq=3, stamp=4.0, action=LEFT, source="system2", reason="left")
    trip.on_think_reply(think.request.request_id, turn, None, None)
    at(-1.0, 0.0, 0.8, 5.0, "CCW")
    at(-1.0, 1.0, 1.57, 6.0)
    effects = trip.on_scene(left_corner(4))
    if on:
        assert thinks(effects) and decisions(effects) == []
        (hold,) = [e.decision for e in effects if isinstance(e, PublishDecision)]
        assert hold.turnover and "the left was taken from here before" in hold.reason
    else:
        assert thinks(effects) == [] and decisions(effects)[0].action == LEFT


@pytest.mark.parametrize("case", ["settled", "plate", "not_offered", "off"])
def test_a_lone_turn_does_not_undo_system_twos_forward_at_the_junction(
    minilm: CachedEmbedder, case: str
) -> None:
    """textureless_a 209 s14: System Two answered Forward at a crossing it saw open ahead, left
    and right ("no sign for the goal; the corridor goes on ahead"); 2.8 s later one key frame
    matched only the table's 'floor on the left' row, and System One turned left into a dead
    end (out of time, 55 m for 24.5). That lone turn takes System Two's Forward again while
    nothing new is in view; a plate System Two was not shown, a turnover that did not offer
    that turn, or matcher.system_one_turns_follow_memory off: the turn stands."""
    settings = SETTINGS.model_copy(update={"system_one_turns_follow_memory": case != "off"})
    trip, request = started(minilm, settings)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    at(-8.0, 1.0)
    at(-1.0, 2.0, "Hold")
    right_branch = [
        *walls(right=False),
        fact("floor", "front", "front", "distant", 0.25),
        fact("floor", "right", "front", "distant", 0.3),
    ]  # Forward and CW: the turnover did not offer the left
    crossing = scene(1, right_branch) if case == "not_offered" else side_branch(1)
    (think,) = thinks(trip.on_scene(crossing))
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="goes on ahead")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    at(-0.5, 3.0)
    texts = [plate("left", 2.0, text="304")] if case == "plate" else None
    lone = scene(2, [*walls(left=False), fact("floor", "left", "front", "distant", 0.3)], texts)
    effects = trip.on_scene(lone)
    if case == "plate":  # new evidence: not System Two's answer (asked, or the turn)
        assert not decisions(effects) or decisions(effects)[0].action != FORWARD
        return
    assert thinks(effects) == []
    (decision,) = decisions(effects)
    if case == "settled":
        assert decision.action == FORWARD
        assert "answered Forward at this junction at scene 1" in decision.reason
    else:
        assert decision.action == LEFT


def test_sign_fragments_and_misreads_are_no_new_plates_at_a_settled_junction(minilm: CachedEmbedder) -> None:
    """office A310 s5 asked System Two three times at one junction a metre apart: each key frame
    read 'new plates' that were a sign line's fragments high in the image ('01-A302' of
    'A301-A302 ->') or numbers no neighbour of the goal's ('4385'). Only a plate at eye height
    that could be the goal's neighbour is new evidence."""
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, state: str = "Forward") -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=Pose2D(x=x, y=0.0, yaw=0.0)))

    at(-1.0, 2.0, "Hold")
    (think,) = thinks(trip.on_scene(side_branch(1)))
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="no sign; goes on ahead")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    at(-0.5, 3.0)
    fragment = OcrText(text="01-302", camera="right", box=(0.2, 0.02, 0.3, 0.1), confidence=0.8)
    misread = OcrText(text="4385", camera="left", box=(0.5, 0.4, 0.55, 0.46), confidence=0.8)
    effects = trip.on_scene(side_branch(2, [fragment, misread]))
    assert thinks(effects) == [] and decisions(effects)[0].action == FORWARD
    at(0.0, 4.0)
    assert thinks(trip.on_scene(side_branch(3, [plate("left", 2.0, text="304")])))  # a neighbour: asked


def test_on_up_to_the_end_is_driven_without_asking_again_while_the_range_is_clear(
    minilm: CachedEmbedder,
) -> None:
    """textureless_a 205 s6: walking back to the trip's dead end, no row matched on each key frame
    and System Two answered "the range ahead is clear: on up to the end" six times, half a metre
    apart, 20 s each. Settled, the robot drives on while the executor's range ahead is clearer
    than matcher.dead_end_approach_m; at the wall (or with no range known) it asks again."""
    trip, request = started(minilm)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)

    def at(x: float, stamp: float, ahead: float | None, state: str = "Forward") -> None:
        pose = Pose2D(x=x, y=0.0, yaw=0.0)
        trip.on_executor_state(ExecutorState(stamp=stamp, state=state, pose=pose, range_ahead_m=ahead))

    at(-8.0, 1.5, 5.0)
    at(-1.0, 2.0, 4.0, "Hold")
    (think,) = thinks(trip.on_scene(dead_end(1)))  # no row matched: a turnover
    answer = Decision(seq=1, stamp=2.0, action=FORWARD, source="system2", reason="on up to the end")
    trip.on_think_reply(think.request.request_id, answer, None, None)
    at(-0.5, 3.0, 3.5)
    effects = trip.on_scene(dead_end(2))
    assert thinks(effects) == []
    (again,) = decisions(effects)
    assert again.action == FORWARD and "answered at scene 1" in again.reason
    at(1.0, 4.0, 0.9)  # the wall within dead_end_approach_m: System Two decides the turn
    assert thinks(trip.on_scene(dead_end(3)))
