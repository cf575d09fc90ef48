"""Closed loop in the simulator: the executor's core drives the simulated base in lockstep."""

from __future__ import annotations

import math

import pytest

from iros.shared.config.executor import ExecutorSettings

from .sim_loop import Pose, run_lockstep, wrap_deg

pytestmark = pytest.mark.integration


def test_forward_keeps_the_robot_centred_for_20_m() -> None:
    # Start 0.3 m off the centre line and 8° off the corridor's axis (tiny: 2 m wide, along +x).
    world, trace = run_lockstep(
        Pose(0.0, 0.3, math.radians(8.0)), "Forward", 90.0, stop_when=lambda w, r: w.pose.x >= 20.0
    )
    assert world.pose.x >= 20.0 and not world.collided
    after_settling = [p for p in trace.poses if p.x > 4.0]
    assert max(abs(p.y) for p in after_settling) < 0.15
    assert max(abs(wrap_deg(p.yaw)) for p in after_settling) < 3.0
    assert abs(world.pose.y) < 0.1
    assert all(r.status.state == "Forward" for r in trace.results[2:])
    elapsed = len(trace.results) * 0.05
    assert 20.0 / elapsed > 0.3  # it cruised, not crawled (m/s)


def test_ccw_90_at_a_junction_ends_aligned_with_the_new_corridor() -> None:
    # The tiny building's junction J at (14, 0): the branch to N runs along +y (yaw 90°).
    hold = ExecutorSettings(required_services=[], after_turn="hold")
    world, trace = run_lockstep(Pose(14.0, 0.0, 0.0), "CCW(90)", 15.0, redecide_s=None, settings=hold)
    assert trace.last.status.state == "Hold"
    assert "ccw succeeded: aligned on VP" in trace.last.status.reason
    assert abs(wrap_deg(world.pose.yaw) - 90.0) < 3.0
    # ground truth: the new corridor's vanishing point sits on the optical centre
    view = world.render()["front"]
    assert view.vanishing_point is not None
    assert abs(view.vanishing_point[0] - view.camera.width / 2) < 0.05 * view.camera.width
    # the default (after_turn: forward) walks on into the branch it turned to
    world, trace = run_lockstep(Pose(14.0, 0.0, 0.0), "CCW(90)", 15.0, redecide_s=None)
    assert trace.last.status.state == "Forward" and not world.collided
    assert world.pose.y > 2.0 and abs(world.pose.x - 14.0) < 0.3


def test_turn_back_in_a_corridor_lands_within_180_plus_minus_20() -> None:
    hold = ExecutorSettings(required_services=[], after_turn="hold")
    world, trace = run_lockstep(Pose(8.0, 0.0, 0.0), "TurnBack", 20.0, redecide_s=None, settings=hold)
    assert trace.last.status.state == "Hold"
    assert abs(abs(wrap_deg(world.pose.yaw)) - 180.0) <= 20.0
    assert abs(abs(wrap_deg(world.pose.yaw)) - 180.0) <= 3.0  # aligned on the corridor's other end


def test_a_dead_end_is_a_protective_stop_at_the_line_with_bounded_recoveries_no_latch() -> None:
    # Drive at the dead end E (24, 0): the end wall is the obstacle; System One keeps saying Forward.
    settings = ExecutorSettings(required_services=[], recovery_after_s=2.0)
    world, trace = run_lockstep(Pose(20.0, 0.0, 0.0), "Forward", 75.0, settings=settings)
    assert not world.collided
    assert not any(r.status.estop for r in trace.results)  # nothing latched: no operator needed
    stopped_at = next(i for i, r in enumerate(trace.results) if r.safety == "protect")
    front = trace.ranges[stopped_at // 4 + 1]["front"]
    assert front > settings.stop_distance_m - 0.05  # it stopped at the line, not after a long coast
    # never pushed further toward the wall than one range period past the line
    assert min(r["front"] for r in trace.ranges) > settings.stop_distance_m - 0.05
    events = [e for r in trace.results for e in r.events]
    assert events.count("recovery") == settings.recovery_max_attempts and "blocked_hold" in events
    assert any(r.status.state == "Recovery" for r in trace.results)
    assert trace.last.command.vx <= 0.0
    assert (
        "after 2 recovery attempts" in trace.last.status.reason
        or "recoveries spent" in trace.last.status.reason
    )


def test_a_turn_decided_before_the_mouth_drives_up_to_the_branch_centre_first() -> None:
    # 2 m before the left branch's mouth (x 13..15): the side camera sees it, the robot is not there
    hold = ExecutorSettings(required_services=[], after_turn="hold")
    world, trace = run_lockstep(Pose(11.0, 0.0, 0.0), "CCW(90)", 20.0, redecide_s=None, settings=hold)
    assert trace.last.status.state == "Hold" and not world.collided
    assert abs(world.pose.x - 14.0) < 0.35, world.pose  # turned on the branch's centre line
    assert abs(wrap_deg(world.pose.yaw) - 90.0) < 5.0
    assert any("entering: left side" in r.status.reason for r in trace.results)
    # on the spot (turn_entry_m: 0) it turns where it stands, facing the corridor's wall
    spot = hold.model_copy(update={"turn_entry_m": 0.0})
    world, _ = run_lockstep(Pose(11.0, 0.0, 0.0), "CCW(90)", 20.0, redecide_s=None, settings=spot)
    assert abs(world.pose.x - 11.0) < 0.1


@pytest.mark.parametrize(
    ("where", "pose", "expected"),
    [
        ("3 m before the L corner's end wall", Pose(-2.5, 0.0, 0.0), ["left"]),
        ("5 m before it: the mouth is beyond the diagonals' reach", Pose(-4.0, 0.0, 0.0), []),
        ("facing the start's dead end, 2.5 m from it", Pose(-6.5, 0.0, math.pi), []),
    ],
)
def test_the_simulators_ranges_tell_a_corner_from_a_dead_end(where: str, pose: Pose, expected: list) -> None:
    """glass seed 1 begins in a corridor whose far end is an L corner (the way on opens to the
    left at x = -1..1) and whose near end, behind the start, is a dead end: the two scenes
    System One's dead-end row confused (session 7: the corridor walked three times)."""
    from iros.executor.safety import openings_ahead

    from .sim_loop import sim_building, sim_world

    building = sim_building.make_building("glass", 1)
    world = sim_world.SimWorld(building, pose=pose, rig=sim_world.CameraRig(()))
    assert openings_ahead(world.ranges(0.0).ranges_m, ExecutorSettings()) == expected, where
