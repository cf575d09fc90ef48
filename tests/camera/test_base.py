"""The kinematic base: commands with TTL, walls stop it, ultrasonic ranges."""

from __future__ import annotations

import math

import pytest

from iros.camera.sim.building import make_building
from iros.camera.sim.geometry import Pose
from iros.camera.sim.world import ROBOT_RADIUS_M, SimWorld
from iros.shared.messages import VelocityCommand

pytestmark = pytest.mark.unit


def _cmd(t: float, vx: float = 0.0, vy: float = 0.0, wz: float = 0.0, ttl: float = 2.0) -> VelocityCommand:
    return VelocityCommand(seq=0, stamp=t, vx=vx, vy=vy, wz=wz, ttl_s=ttl)


def test_base_integrates_body_frame_velocities() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(3.0, 0.0, 0.0))
    world.apply(_cmd(0.0, vx=0.5, vy=0.2))
    events = world.advance(1.0, now=1.0)
    assert world.pose.x == pytest.approx(3.5) and world.pose.y == pytest.approx(0.2)
    assert [e.kind for e in events] == ["moving"]
    world.apply(_cmd(1.0, wz=math.pi / 2))
    world.advance(1.0, now=2.0)
    assert world.pose.yaw == pytest.approx(math.pi / 2)
    world.apply(_cmd(2.0, vx=0.5))  # forward is now +y
    world.advance(1.0, now=3.0)
    assert world.pose.y == pytest.approx(0.7) and world.pose.x == pytest.approx(3.5)


def test_command_ttl_stops_the_base() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(3.0, 0.0, 0.0))
    world.apply(_cmd(0.0, vx=1.0, ttl=0.3))
    events = world.advance(1.0, now=1.0)
    assert world.pose.x == pytest.approx(3.3, abs=0.021)
    assert [e.kind for e in events] == ["moving", "stopped"]
    assert "ttl" in events[1].reason and events[1].time == pytest.approx(0.32, abs=0.021)


def test_stop_command_stops_at_once() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(3.0, 0.0, 0.0))
    world.apply(_cmd(0.0, vx=1.0))
    world.advance(0.5, now=0.5)
    world.apply(_cmd(0.5))
    events = world.advance(0.5, now=1.0)
    assert world.pose.x == pytest.approx(3.5)
    assert events[0].kind == "stopped" and events[0].reason == "stop command"


def test_base_stops_at_a_wall_and_reports_it() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(2.0, 0.0, math.pi))  # end wall at x = -1
    world.apply(_cmd(0.0, vx=1.5))  # 3 m within the 2 s TTL: it reaches the wall
    events = world.advance(10.0, now=10.0)
    assert world.collided
    assert world.pose.x >= -1.0 + ROBOT_RADIUS_M - 1e-9
    assert world.pose.x == pytest.approx(-1.0 + ROBOT_RADIUS_M, abs=0.031)
    assert [e.kind for e in events] == ["moving", "collision", "stopped"]
    # the bumper dropped the command: nothing moves until a new one arrives
    before = world.pose
    world.advance(1.0, now=11.0)
    assert world.pose == before
    # driving away from the wall works
    world.apply(_cmd(11.0, vx=-0.5))
    world.advance(1.0, now=12.0)
    assert world.pose.x == pytest.approx(before.x + 0.5) and not world.collided


def test_sideways_into_a_side_wall() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(3.0, 0.0, 0.0))
    world.apply(_cmd(0.0, vy=0.5))  # the left wall is at y = +1
    world.advance(5.0, now=5.0)
    assert world.collided and world.pose.y == pytest.approx(1.0 - ROBOT_RADIUS_M, abs=0.011)


def test_ultrasonic_ranges_measure_from_the_body() -> None:
    world = SimWorld(make_building("tiny"), pose=Pose(2.0, 0.3, math.pi))
    ranges = world.ranges(stamp=1.0).ranges_m
    assert ranges["front"] == pytest.approx(3.0 - ROBOT_RADIUS_M)
    assert ranges["right"] == pytest.approx(0.7 - ROBOT_RADIUS_M)  # facing -x, right is +y (wall y=1)
    assert ranges["left"] == pytest.approx(1.3 - ROBOT_RADIUS_M)
    assert ranges["back"] == pytest.approx(5.0)  # capped
