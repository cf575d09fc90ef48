"""Ground-truth labels agree with the geometry of the route."""

from __future__ import annotations

import math

import pytest

from iros.camera.sim.building import PRESETS, make_building
from iros.camera.sim.export import default_goals, route_poses
from iros.camera.sim.geometry import Pose
from iros.camera.sim.truth import PoseOutsideError, label
from iros.camera.sim.world import CameraRig
from iros.shared.messages import ActionKind

pytestmark = pytest.mark.unit


def _bends(route: list[tuple[float, float]]) -> list[tuple[tuple[float, float], float]]:
    """(node, signed turn in degrees, left positive) at each bend of a centre-line route."""
    out = []
    for a, b, c in zip(route, route[1:], route[2:], strict=False):
        h1 = math.atan2(b[1] - a[1], b[0] - a[0])
        h2 = math.atan2(c[1] - b[1], c[0] - b[0])
        turn = math.degrees(math.remainder(h2 - h1, 2 * math.pi))
        if abs(turn) > 1.0:
            out.append((b, turn))
    return out


def test_tiny_trip_to_306_is_forward_then_left_then_idle() -> None:
    b = make_building("tiny")
    actions = [str(label(b, p, "306").action) for p in route_poses(b, "306")]
    collapsed = [a for i, a in enumerate(actions) if i == 0 or actions[i - 1] != a]
    assert collapsed == ["Forward", "CCW(90)", "Forward", "Idle"]


@pytest.mark.parametrize("preset", PRESETS)
def test_labels_agree_with_route_geometry(preset: str) -> None:
    building = make_building(preset)
    half = building.width / 2
    for goal in default_goals(building, 3):
        route = label(building, building.start_pose, goal).route[1:]
        bends = _bends(route)
        poses = route_poses(building, goal)
        labels = [label(building, p, goal) for p in poses]
        for pose, truth in zip(poses, labels, strict=True):
            near_bend = any(math.dist((pose.x, pose.y), node) <= half + 1e-6 for node, _ in bends)
            if truth.distance_to_goal > 1.0 and not near_bend:
                # in a straight stretch, facing along the route: Forward
                assert truth.action.kind == ActionKind.FORWARD, (goal, pose, truth.reason)
        for node, turn in bends:
            # within the junction, still facing the old way, the label is the route's turn
            at_node = [
                t for p, t in zip(poses, labels, strict=True)
                if math.dist((p.x, p.y), node) <= half and t.action.kind != ActionKind.FORWARD
            ]  # fmt: skip
            assert at_node, f"no turn label at bend {node} to {goal}"
            expected = ActionKind.CCW if turn > 0 else ActionKind.CW
            assert {t.action.kind for t in at_node} == {expected}
            assert all(t.action.degrees == pytest.approx(abs(turn)) for t in at_node)
        assert labels[-1].action.kind == ActionKind.IDLE


def test_turn_back_when_facing_away_and_idle_at_the_door() -> None:
    b = make_building("tiny")
    door = b.rooms["302"]
    assert label(b, Pose(door.approach[0] - 3.0, 0.0, math.pi), "302").action.kind == ActionKind.TURN_BACK
    assert label(b, Pose(door.approach[0] + 0.5, 0.0, math.pi), "302").action.kind == ActionKind.IDLE
    assert label(b, Pose(door.approach[0] - 3.0, 0.0, 0.0), "302").action.kind == ActionKind.FORWARD


def test_turnover_near_branching_junctions_only() -> None:
    b = make_building("tiny")
    jx, jy = b.graph.nodes["J"]
    assert label(b, Pose(jx - 2.0, jy, 0.0), "306").turnover  # branch in sight ahead
    assert label(b, Pose(jx, jy, 0.0), "306").turnover  # inside the junction
    assert not label(b, Pose(3.0, 0.0, 0.0), "306").turnover  # long straight corridor
    assert not label(b, Pose(jx, jy + 6.0, math.pi / 2), "306").turnover  # dead-end branch, far in
    # at the goal there is nothing left to decide
    door = b.rooms["306"]
    assert not label(b, Pose(door.approach[0], door.approach[1], math.pi / 2), "306").turnover


def test_vanishing_points_of_visible_corridors() -> None:
    b = make_building("tiny")
    rig = CameraRig.default(320, 240)
    front = rig.camera("front")
    truth = label(b, Pose(2.0, 0.0, 0.0), "306", rig)
    assert truth.vanishing_points["front"] == [pytest.approx((front.width / 2, front.height / 2))]
    assert truth.vanishing_points["left"] == []  # the corridor axis is 60 deg off its axis, outside 45
    # yawed 10 deg left, the corridor's VP moves right by fx * tan(10 deg)
    yawed = label(b, Pose(2.0, 0.0, math.radians(10)), "306", rig).vanishing_points["front"][0]
    assert yawed[0] == pytest.approx(160 + front.pinhole().fx * math.tan(math.radians(10)))
    # inside the junction the branch (+y) is open: the left camera sees its VP
    at_j = label(b, Pose(14.0, 0.0, 0.0), "306", rig).vanishing_points
    assert at_j["left"], "left camera should see the branch's vanishing point"


def test_pose_outside_the_corridors_is_an_error() -> None:
    with pytest.raises(PoseOutsideError, match="not inside any corridor"):
        label(make_building("tiny"), Pose(5.0, 5.0, 0.0), "306")


def _drive_by_labels(building, goal: str, max_s: float = 200.0) -> tuple[bool, float]:
    """Follow the ground-truth actions with the kinematic base, like a perfect System One."""
    from iros.camera.sim.world import SimWorld
    from iros.shared.messages import VelocityCommand

    world = SimWorld(building)
    t, dt = 0.0, 0.1
    while t < max_s:
        truth = label(building, world.pose, goal)
        kind = truth.action.kind
        if kind == ActionKind.IDLE:
            return True, t
        if kind == ActionKind.FORWARD:
            # keep to the centre line, as the executor's vanishing-point steering does
            place = building.graph.locate((world.pose.x, world.pose.y), world.pose.yaw)
            dx, dy = building.graph.direction(place.a, place.b)
            cx, cy = dy * place.offset, -dx * place.offset  # world vector back to the centre
            vy = -math.sin(world.pose.yaw) * cx + math.cos(world.pose.yaw) * cy
            world.apply(VelocityCommand(seq=0, stamp=t, vx=0.8, vy=vy, ttl_s=0.3))
            world.advance(dt, t + dt)
            t += dt
        else:
            degrees = 180.0 if kind == ActionKind.TURN_BACK else truth.action.degrees
            sign = -1.0 if kind == ActionKind.CW else 1.0
            duration = math.radians(degrees)  # at 1 rad/s
            world.apply(VelocityCommand(seq=0, stamp=t, wz=sign, ttl_s=2.0))
            world.advance(duration, t + duration)
            world.apply(VelocityCommand(seq=0, stamp=t + duration, ttl_s=0.1))
            world.advance(0.0, t + duration)
            t += duration
        assert not world.collided, (goal, world.pose)
    return False, t


@pytest.mark.parametrize("preset", ["tiny", "office", "textureless_b"])
def test_following_the_labels_reaches_the_goal(preset: str) -> None:
    building = make_building(preset)
    for goal in default_goals(building, 3):
        arrived, _ = _drive_by_labels(building, goal)
        assert arrived, f"never arrived at {goal}"
