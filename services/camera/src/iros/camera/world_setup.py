"""Building a SimWorld (and its trip) from CameraSettings: the one place both the service
and the CLI turn settings into a simulator."""

from __future__ import annotations

import math

from iros.camera.sim.building import Building, load_building, make_building
from iros.camera.sim.geometry import Pose
from iros.camera.sim.truth import label
from iros.camera.sim.world import CameraRig, SimWorld
from iros.shared.config import CameraSettings


class SetupError(ValueError):
    """Settings that name something the simulator cannot build."""


def building_from(settings: CameraSettings) -> Building:
    if settings.building_file is not None:
        return load_building(settings.building_file, seed=settings.seed)
    return make_building(settings.preset, settings.seed)


def rig_from(settings: CameraSettings) -> CameraRig:
    return CameraRig.default(
        settings.width, settings.height, settings.hfov_deg, settings.side_yaw_deg, settings.camera_height_m
    )


def world_from(settings: CameraSettings) -> SimWorld:
    """The simulator the settings describe; checks the goal room and the start pose."""
    building = building_from(settings)
    pose = building.start_pose
    if settings.start_pose is not None:
        x, y, yaw_deg = settings.start_pose
        pose = Pose(x, y, math.radians(yaw_deg))
        if building.graph.locate((x, y)) is None:
            raise SetupError(f"camera.start_pose ({x:g}, {y:g}) is not inside a corridor of {building.name}")
    world = SimWorld(building, pose=pose, rig=rig_from(settings), noise_seed=settings.seed)
    if settings.goal_room is not None:
        label(building, pose, settings.goal_room)  # raises UnknownRoomError / UnreachableGoalError
    return world
