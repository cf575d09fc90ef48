"""Protective stop, recovery and late decisions (issue 17): pure controller and closed loop.

An obstacle under the stop distance stops motion toward it and nothing else: the robot
rotates and backs off, resumes by itself once the range clears (hysteresis), runs a bounded
recovery when it stays blocked and then holds with a report. Only an operator or EStop
decision latches. A turn decided for a junction the robot has already passed backs up to it;
without fresh side ranges a turn holds, and an opening that never comes is re-decided.
"""

from __future__ import annotations

import math

import pytest

from iros.executor.controller import Controller, Inputs
from iros.shared.config.executor import ExecutorSettings
from iros.shared.messages import Action, Decision, Pose2D, RangeReading

from .helpers import clear_ranges, decision, settings
from .sim_loop import CONTROL_DT, Pose, run_lockstep, wrap_deg
from .test_controller import Loop, forward_loop

# --------------------------------------------------------------------------- pure


@pytest.mark.unit
def test_while_blocked_rotating_and_backing_off_still_move_the_robot() -> None:
    loop = forward_loop()
    blocked = clear_ranges(front=0.2)
    assert loop.step(ranges=blocked).command.is_stop()
    result = loop.run(0.5, lambda k: {"ranges": blocked, "decisions": (decision(2, "TurnBack"),)})
    assert result.safety == "protect" and result.status.state == "TurnBack"
    assert result.command.vx == 0.0 and result.command.wz > 0.0  # rotates away in place
    assert not result.status.estop


@pytest.mark.unit
def test_a_lasting_block_runs_bounded_recoveries_then_holds_with_a_report() -> None:
    loop = forward_loop(recovery_after_s=1.0, recovery_max_attempts=2)
    # the obstacle never moves; the right side is more open
    reading = RangeReading(stamp=0.0, ranges_m={"front": 0.2, "left": 0.6, "right": 1.5, "back": 2.0})
    states, events, moves = [], [], []
    seq = 2
    for _ in range(int(20.0 / 0.05)):
        result = loop.step(ranges=reading, decisions=(decision(seq, "Forward"),) if loop.k % 20 == 0 else ())
        seq += 1
        states.append(result.status.state)
        events.extend(result.events)
        moves.append((result.command.vx, result.command.wz))
        assert not result.status.estop
        assert result.command.vx <= 0.0  # never toward the obstacle
    assert events.count("protective_stop") == 1
    assert events.count("recovery") == 2 and "blocked_hold" in events
    assert "Recovery" in states
    assert any(vx < 0.0 for vx, _ in moves)  # backed off
    assert any(wz < 0.0 for _, wz in moves)  # rotated toward the open right (1.5 m > 0.6 m)
    assert not any(wz > 0.0 for _, wz in moves)
    assert "busy" in loop.rejected  # decisions during a recovery are refused as busy
    report = loop.state.fsm.last_result
    assert report.startswith("blocked: obstacle at 0.20 m ahead after 2 recovery attempts")


@pytest.mark.unit
def test_the_recovery_asks_for_a_new_decision_and_takes_a_late_one() -> None:
    loop = forward_loop(recovery_after_s=0.5)
    reading = clear_ranges(front=0.2)
    for _ in range(int(8.0 / 0.05)):
        result = loop.step(ranges=reading, frame_seq=50)
        if result.status.state == "Hold":
            break
    assert result.status.state == "Hold" and "waiting for a new decision" in result.status.reason
    # a slow perception's answer for a frame from before the recovery ended is still taken
    assert loop.step(decisions=(decision(49, "TurnBack"),), ranges=reading).accepted == (49,)
    assert loop.state.fsm.state == "TurnBack"


@pytest.mark.unit
def test_only_an_operator_or_estop_decision_latches() -> None:
    loop = forward_loop()
    result = loop.step(estop=True)
    assert result.status.estop and result.status.state == "EStop" and result.command.is_stop()
    assert "operator e-stop" in result.status.reason
    result = loop.run(
        1.0, lambda k: {"ranges": clear_ranges(front=3.0), "decisions": (decision(5 + k, "Forward"),)}
    )
    assert result.status.estop and result.command.is_stop()  # clear ranges do not release it
    result = loop.step(reset=True, ranges=clear_ranges(front=3.0))
    assert not result.status.estop
    assert loop.run(1.0).command.vx > 0.0


@pytest.mark.unit
def test_a_turn_without_fresh_side_ranges_holds_instead_of_turning_here() -> None:
    loop = Loop(Controller(settings(turn_entry_m=1.0)))
    loop.step(decisions=(decision(1, "CCW(90)"),), ranges=clear_ranges())
    result = loop.run(2.0)  # the ranges stopped coming
    assert result.command.is_stop() and result.status.state == "CCW"
    assert "no fresh left range, holding" in result.status.reason
    assert loop.state.fsm.yaw == 0.0  # it did not turn blind


@pytest.mark.unit
@pytest.mark.parametrize(("left", "turns"), [(3.0, True), (0.75, False)])
def test_a_turn_whose_entry_drive_is_blocked_rotates_at_the_opening_or_asks_again(
    left: float, turns: bool
) -> None:
    # Seen in `iros demo --load 0.66`: facing a wall at the branch mouth, a CCW's entry drive pushed
    # into it, the protective stop held it, two recoveries later it sat in CCW for good.
    loop = Loop(Controller(settings(turn_entry_m=1.0)))
    walls = RangeReading(stamp=0.0, ranges_m={"front": 3.0, "left": 0.75, "right": 0.75, "back": 2.0})
    loop.step(decisions=(decision(1, "Hold"),), ranges=walls)
    loop.run(1.0, lambda k: {"ranges": walls})
    facing = RangeReading(stamp=0.0, ranges_m={"front": 0.34, "left": left, "right": 0.75, "back": 2.0})
    loop.run(0.5, lambda k: {"ranges": facing})  # the left has just opened: 0 m driven since
    loop.step(decisions=(decision(2, "CCW(90)"),), ranges=facing)
    result = loop.run(0.5, lambda k: {"ranges": facing})
    assert result.command.vx <= 0.0
    if turns:  # in place, which the protective stop allows
        assert result.status.state == "CCW" and result.command.wz > 0.0 and result.safety == "protect"
    else:
        assert result.status.state == "Hold" and result.command.is_stop()
        assert "blocked ahead before any opening on the left" in loop.state.fsm.last_result


@pytest.mark.unit
def test_after_the_recovery_budget_every_push_ends_in_hold_not_a_stalled_action() -> None:
    loop = forward_loop(recovery_after_s=1.0, recovery_max_attempts=1, recovery_backoff_m=0.0)
    reading = RangeReading(stamp=0.0, ranges_m={"front": 0.2, "left": 0.6, "right": 0.6, "back": 0.2})
    events: list[str] = []
    for _ in range(int(12.0 / 0.05)):  # the one recovery, then Hold for a new decision
        result = loop.step(ranges=reading)
        events.extend(result.events)
    assert events == ["protective_stop", "recovery"] and result.status.state == "Hold"
    seq = 2
    for _ in range(3):  # each new Forward into the same block: Hold again, reported once
        loop.step(decisions=(decision(seq, "Forward"),), ranges=reading)
        seq += 1
        for _ in range(int(12.0 / 0.05)):
            result = loop.step(ranges=reading)
            events.extend(result.events)
            if result.status.state == "Hold" and loop.state.fsm.last_result.startswith("blocked"):
                break
        assert result.status.state == "Hold", result.status.reason
        assert "after 1 recovery attempts; holding until it clears" in result.status.reason
    assert events.count("recovery") == 1 and events.count("blocked_hold") == 1


@pytest.mark.unit
def test_decisions_carry_their_scenes_pose_and_the_executor_reports_its_own() -> None:
    c = Controller(settings())
    state = c.initial()
    result = c.step(state, Inputs(decisions=(decision(1, "Forward"),), scene=True), 0.0)
    for k in range(1, 41):
        result = c.step(result.state, Inputs(scene=True, ranges=clear_ranges()), k * 0.05)
    pose = result.status.pose
    assert pose is not None and pose.x > 0.1 and abs(pose.y) < 1e-6
    late = decision(2, "CCW(90)", pose=Pose2D(x=pose.x - 2.0, y=0.0, yaw=0.0))
    assert late.pose is not None and Decision.model_validate(late.model_dump()).pose == late.pose


# --------------------------------------------------------------------------- closed loop


def _obstacle_hook(place_at_x: float, remove_after_s: float | None):
    placed: dict[str, float] = {}

    def hook(k, now, seq, world, core):
        if "at" not in placed and world.pose.x >= place_at_x:
            placed["id"] = world.place_obstacle(world.pose.x + 1.5, 0.0, 0.4)
            placed["at"] = now
        if remove_after_s is not None and "id" in placed and now - placed["at"] >= remove_after_s:
            world.remove_obstacle(int(placed.pop("id")))

    return hook, placed


@pytest.mark.integration
def test_an_obstacle_in_front_stops_the_base_and_it_resumes_by_itself_once_removed() -> None:
    s = ExecutorSettings(required_services=[], recovery_after_s=30.0)  # no recovery in this one
    hook, placed = _obstacle_hook(4.0, remove_after_s=8.0)
    world, trace = run_lockstep(Pose(2.0, 0.0, 0.0), "Forward", 25.0, settings=s, hook=hook)
    assert "at" in placed and not world.collided
    stops = [i for i, r in enumerate(trace.results) if r.safety == "protect"]
    assert stops, "the base never made a protective stop"
    first = stops[0]
    # stopped within the bound: never nearer than the stop distance less one range period of travel
    nearest = min(r["front"] for r in trace.ranges[first // 4 : (stops[-1] // 4) + 1])
    assert nearest >= s.stop_distance_m - s.forward_speed_mps * 4 * CONTROL_DT
    assert all(r.command.vx <= 0.0 for r in trace.results[first : stops[-1] + 1])
    assert not any(r.status.estop for r in trace.results)
    # removed: the robot drives on with no operator input, still on Forward
    x_stop = trace.poses[stops[-1]].x
    assert world.pose.x > x_stop + 2.0
    assert trace.last.status.state == "Forward" and trace.last.safety == "go"


@pytest.mark.integration
def test_an_obstacle_that_stays_gets_bounded_recoveries_then_a_clear_hold() -> None:
    s = ExecutorSettings(required_services=[], recovery_after_s=2.0, recovery_max_attempts=2)
    hook, placed = _obstacle_hook(4.0, remove_after_s=None)
    world, trace = run_lockstep(Pose(2.0, 0.0, 0.0), "Forward", 50.0, settings=s, hook=hook)
    assert "id" in placed and not world.collided
    events = [e for r in trace.results for e in r.events]
    assert 1 <= events.count("recovery") <= 2  # bounded
    assert not any(r.status.estop for r in trace.results)
    assert min(r["front"] for r in trace.ranges) > 0.2  # never pushed into it
    box_x = world.obstacles[placed["id"]][0]
    if world.pose.x > box_x + 0.5:  # the side steps got it past
        assert trace.last.status.state == "Forward" and trace.last.command.vx > 0.0
    else:  # or it holds and says why
        assert "blocked_hold" in events
        reasons = [r.status.reason for r in trace.results]
        assert any(x.startswith("blocked: obstacle at") and "after 2 recovery attempts" in x for x in reasons)


@pytest.mark.integration
def test_a_turn_decided_2_m_behind_at_a_junction_backs_up_to_it_not_into_the_wall() -> None:
    # tiny: the left branch at x 13..15 (centre 14) off the main corridor along +x, 2 m wide
    hold = ExecutorSettings(required_services=[], after_turn="forward")
    captured: dict[str, int] = {}

    def late_turn(k, now, seq, world, core):
        if "seq" not in captured and world.pose.x >= 14.0:
            captured["seq"] = seq  # the scene at the junction...
        if "seq" in captured and "sent" not in captured and world.pose.x >= 16.0:
            # ...decided 2 m later: System Two was slow, the CPU was busy
            core.offer_decision(
                Decision(seq=captured["seq"], stamp=now, action=Action.parse("CCW(90)"), source="system2")
            )
            captured["sent"] = k

    world, trace = run_lockstep(
        Pose(10.0, 0.0, 0.0), "Forward", 45.0, settings=hold, redecide_s=None, hook=late_turn
    )
    assert "sent" in captured and not world.collided
    after = trace.poses[captured["sent"] :]
    assert min(p.x for p in after) < 14.6  # it backed up to the branch
    assert world.pose.y > 2.0 and abs(world.pose.x - 14.0) < 0.4, world.pose  # and went up it
    assert any("backing to the left opening" in r.status.reason for r in trace.results)


@pytest.mark.integration
def test_a_turn_with_a_scene_pose_2_m_behind_and_no_history_backs_up_or_holds_never_the_wall() -> None:
    # The executor starts at x 16 (past the branch): only the decision's pose says where it was made.
    s = ExecutorSettings(required_services=[], after_turn="hold")
    sent: dict[str, bool] = {}

    def late(k, now, seq, world, core):
        if not sent and k >= 5:  # after the first decision's frame: a new seq
            core.offer_decision(
                Decision(
                    seq=seq,
                    stamp=now,
                    action=Action.parse("CCW(90)"),
                    source="system1",
                    pose=Pose2D(x=-2.0, y=0.0, yaw=0.0),
                )
            )
            sent["x"] = True

    world, trace = run_lockstep(Pose(16.0, 0.0, 0.0), "Hold", 30.0, settings=s, redecide_s=None, hook=late)
    assert not world.collided
    turned = [p for p in trace.poses if abs(wrap_deg(p.yaw)) > 20.0]
    assert all(13.0 < p.x < 15.0 for p in turned), "rotated outside the branch's mouth"
    assert abs(wrap_deg(world.pose.yaw) - 90.0) < 5.0 and abs(world.pose.x - 14.0) < 0.4, world.pose


@pytest.mark.unit
@pytest.mark.parametrize(("back", "backs"), [(2.0, True), (0.1, False)])
def test_a_turn_for_a_passed_opening_backs_up_only_with_a_clear_rear(back: float, backs: bool) -> None:
    loop = Loop(Controller(settings(turn_entry_m=1.0)))
    loop.step(decisions=(decision(1, "Forward"),))

    def reading(left: float) -> RangeReading:
        return RangeReading(stamp=0.0, ranges_m={"front": 3.0, "left": left, "right": 0.75, "back": back})

    loop.run(2.0, lambda k: {"ranges": reading(3.0), "frame_seq": 10})  # the left opening beside it
    loop.run(3.0, lambda k: {"ranges": reading(0.75), "frame_seq": 20 + k})  # then a wall again
    result = loop.step(decisions=(decision(10, "CCW(90)"),), ranges=reading(0.75))
    result = loop.run(0.5, lambda k: {"ranges": reading(0.75)})
    if backs:
        assert result.status.state == "CCW" and result.command.vx < 0.0
        assert "backing to the passed left opening" in result.status.reason
    else:  # rear blocked: no backing, no turn into the wall: Hold for a new decision
        assert result.status.state == "Hold" and result.command.is_stop()
        assert "not turning into a wall" in loop.state.fsm.last_result
    assert loop.state.fsm.yaw == 0.0  # it never rotated beside the wall


@pytest.mark.integration
def test_facing_the_main_corridors_wall_a_turn_rotates_there_instead_of_pushing_into_it() -> None:
    # The loaded demo's deadlock replayed: at the branch mouth (tiny, x 13..15) a TurnBack left the
    # robot facing the main corridor's right wall (front 0.34 m); System Two then said CCW(90).
    s = ExecutorSettings(required_services=[], after_turn="hold")
    offered: dict[str, int] = {"n": 0}

    def ccw_once_facing_the_wall(k, now, seq, world, core):
        if offered["n"] < 3 and k > 10 and k % 20 == 0 and abs(wrap_deg(world.pose.yaw) + 90.0) < 15.0:
            core.offer_decision(
                Decision(seq=seq, stamp=now, action=Action.parse("CCW(90)"), source="system2")
            )
            offered["n"] += 1  # refused as busy until the TurnBack is done

    world, trace = run_lockstep(
        Pose(14.7, -0.4, math.radians(90.0)),
        "TurnBack",
        60.0,
        settings=s,
        redecide_s=None,
        hook=ccw_once_facing_the_wall,
        stop_when=lambda w, r: r.status.state == "Hold" and "ccw succeeded" in r.status.reason,
    )
    events = [e for r in trace.results for e in r.events]
    assert "recovery" not in events and not world.collided
    assert "ccw succeeded" in trace.last.status.reason, trace.last.status.reason
    assert abs(wrap_deg(world.pose.yaw)) < 10.0  # facing on down the main corridor (+x)


@pytest.mark.integration
def test_a_robot_facing_the_branch_corner_side_steps_and_goes_up_the_branch() -> None:
    # Seen in `iros demo` under load: a turn at the mouth's edge (x 13.15 of 13..15), facing +y,
    # the branch's corner under the front-left sensor. The old latch held it there for good.
    s = ExecutorSettings(required_services=[])
    world, trace = run_lockstep(
        Pose(13.15, 0.49, math.radians(90.5)),
        "Forward",
        40.0,
        settings=s,
        stop_when=lambda w, r: w.pose.y > 4.0,
    )
    events = [e for r in trace.results for e in r.events]
    assert "protective_stop" in events and 1 <= events.count("recovery") <= s.recovery_max_attempts
    assert not world.collided and not any(r.status.estop for r in trace.results)
    assert world.pose.y > 4.0 and 13.3 < world.pose.x < 14.7, world.pose  # up the branch, off its walls
    assert any("stepping aside" in r.status.reason for r in trace.results)


@pytest.mark.integration
@pytest.mark.parametrize("delivered_at_x", [14.4, 14.75])
def test_a_turn_decided_inside_the_mouth_and_delivered_late_turns_on_the_branchs_centre_line(
    delivered_at_x: float,
) -> None:
    # The idle demo's late CCW replayed (tiny, left branch x 13..15): the key frame at x 13.75 saw
    # the left open and System Two said CCW(90), but perception's latency delivered it with the
    # robot 0.6-1.0 m further on, past the branch's centre line (x 14): rotating there left the
    # robot 0.2 m from the branch's east wall and a protective stop followed.
    s = ExecutorSettings(required_services=[], after_turn="forward")
    captured: dict[str, int] = {}

    def late_turn(k, now, seq, world, core):
        if "seq" not in captured and world.pose.x >= 13.75:
            captured["seq"] = seq
        if "seq" in captured and "sent" not in captured and world.pose.x >= delivered_at_x:
            core.offer_decision(
                Decision(seq=captured["seq"], stamp=now, action=Action.parse("CCW(90)"), source="system2")
            )
            captured["sent"] = k

    world, trace = run_lockstep(
        Pose(10.0, 0.0, 0.0),
        "Forward",
        40.0,
        settings=s,
        redecide_s=None,
        hook=late_turn,
        stop_when=lambda w, r: w.pose.y > 4.0,
    )
    assert "sent" in captured and not world.collided
    turned = [p for p in trace.poses if abs(wrap_deg(p.yaw)) > 20.0]
    assert turned and all(abs(p.x - 14.0) < 0.3 for p in turned[:5]), turned[:5]
    assert not any(r.safety == "protect" for r in trace.results)
    assert any("backing to the left opening's centre line" in r.status.reason for r in trace.results)
    assert world.pose.y > 4.0 and abs(world.pose.x - 14.0) < 0.4, world.pose
