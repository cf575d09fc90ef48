"""Where a door is, from its plate in a side camera's image (pure geometry).

One model of "the door beside the robot", used by the matcher's arrival check and by the
rule reasoner alike, so System Two never declares arrival where System One would not (a
plate read large is ~2 m before its door when the door is on the far side of it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from iros.shared.messages import OcrText


@dataclass(frozen=True)
class DoorGeometry:
    """How a side camera sees a door plate, and where the plate hangs beside its door."""

    hfov_deg: float = 90.0
    side_yaw_deg: float = 60.0
    aspect: float = 4.0 / 3.0  # image width / height
    plate_height_m: float = 0.2
    plate_door_offset_m: float = 0.75
    plate_side: Literal["right", "left", "none"] = "right"
    tolerance_m: float = 0.65
    lead_m: float = 0.6
    max_lateral_m: float = 1.8  # a plate beside the robot farther aside is on another wall


def door_geometry(settings: object) -> DoorGeometry | None:
    """The matcher settings' DoorGeometry, or None when arrival at the door is off."""
    if not getattr(settings, "arrival_at_door", False):
        return None
    s: object = settings
    return DoorGeometry(
        hfov_deg=s.side_camera_hfov_deg,  # type: ignore[attr-defined]
        side_yaw_deg=s.side_camera_yaw_deg,  # type: ignore[attr-defined]
        aspect=s.side_camera_aspect,  # type: ignore[attr-defined]
        plate_height_m=s.plate_height_m,  # type: ignore[attr-defined]
        plate_door_offset_m=s.plate_door_offset_m,  # type: ignore[attr-defined]
        plate_side=s.plate_side,  # type: ignore[attr-defined]
        tolerance_m=s.arrival_door_tolerance_m,  # type: ignore[attr-defined]
        lead_m=s.arrival_lead_m,  # type: ignore[attr-defined]
        max_lateral_m=s.arrival_max_plate_lateral_m,  # type: ignore[attr-defined]
    )


MIN_WALL_BEARING_DEG = 8.0  # a plate this close to straight ahead (or behind) is placed by its size
# The size's depth and the wall's disagree more than this: the plate is not on the wall the side
# sensor measures (a side arm's wall at a crossing, seen through its mouth): placed by its size.
WALL_AGREEMENT = 1.5


@dataclass(frozen=True)
class DoorPlacement:
    offset_m: float  # along the robot's heading, + ahead
    by_wall: bool  # placed by the plate's bearing and the side wall (a few cm), else by its size
    lateral_m: float = 0.0  # to the camera's side: the side wall's distance, else by its size


def door_placement(
    text: OcrText, geometry: DoorGeometry, wall_m: float | None = None
) -> DoorPlacement | None:
    """Where the door of the plate ``text`` is, in metres along the robot's heading (+ ahead),
    from the plate's box on a side camera. With ``wall_m``, the distance from the cameras to
    that side's wall (the side ultrasonic sensor), the plate's bearing alone places it: wall /
    tan(bearing), a few cm off where the plate's size (the OCR box, a few pixels tall at 3 m)
    was up to 1 m off, as long as the size's depth agrees within WALL_AGREEMENT (else the plate
    hangs on another wall); without it, its height gives the depth (a plate of known size) and
    its x the bearing. The plate hangs on the ``plate_side`` of its door as one faces the door: on
    the left wall (facing left) its right is ahead, so the door is behind the plate; on the
    right wall the other way round. None for the front camera (no bearing to a side wall)."""
    if text.camera not in ("left", "right"):
        return None
    _, y0, _, y1 = text.box
    tan_h = math.tan(math.radians(geometry.hfov_deg) / 2.0)
    to_right = _to_right(text, geometry)
    # from the heading, towards the camera's side: the left camera's image right is forward
    bearing = abs(math.radians(bearing_deg(text, geometry)))
    height = max(y1 - y0, 1e-3)
    depth = geometry.plate_height_m / (height * 2.0 * tan_h / geometry.aspect)  # on the optical axis
    plate_s = depth * math.cos(bearing) / math.cos(to_right)
    lateral = depth * math.sin(bearing) / math.cos(to_right)
    by_wall = False
    if wall_m is not None and math.radians(MIN_WALL_BEARING_DEG) < bearing < math.radians(
        180.0 - MIN_WALL_BEARING_DEG
    ):
        on_wall = wall_m / math.sin(bearing) * math.cos(to_right)  # the depth if it hangs on that wall
        if 1.0 / WALL_AGREEMENT <= depth / on_wall <= WALL_AGREEMENT:
            plate_s, by_wall, lateral = wall_m / math.tan(bearing), True, wall_m
    if geometry.plate_side == "none":
        return DoorPlacement(plate_s, by_wall, lateral)
    behind = (text.camera == "left") == (geometry.plate_side == "right")
    shift = -geometry.plate_door_offset_m if behind else geometry.plate_door_offset_m
    return DoorPlacement(plate_s + shift, by_wall, lateral)


def _to_right(text: OcrText, geometry: DoorGeometry) -> float:
    """The box centre's angle right of its camera's optical axis, radians (pinhole)."""
    x0, _, x1, _ = text.box
    return math.atan(((x0 + x1) / 2.0 - 0.5) * 2.0 * math.tan(math.radians(geometry.hfov_deg) / 2.0))


def bearing_deg(text: OcrText, geometry: DoorGeometry) -> float:
    """Where a text is seen from the robot's heading, degrees, + to the left: the camera's mount
    yaw (front 0, left +side_yaw_deg, right -side_yaw_deg) less the box's angle right of that
    camera's axis. Every camera shares the one field of view (camera.hfov_deg)."""
    mount = {"left": geometry.side_yaw_deg, "right": -geometry.side_yaw_deg}.get(text.camera, 0.0)
    return mount - math.degrees(_to_right(text, geometry))


def door_offset_m(text: OcrText, geometry: DoorGeometry, wall_m: float | None = None) -> float | None:
    """door_placement's offset alone."""
    placed = door_placement(text, geometry, wall_m)
    return None if placed is None else placed.offset_m


def at_door(
    text: OcrText,
    geometry: DoorGeometry,
    moving: bool = True,
    lead_share: float = 1.0,
    wall_m: float | None = None,
) -> tuple[bool, float | None]:
    """Whether the door of plate ``text`` is beside the robot (within tolerance plus, while the
    robot ``moving``, the lead System One's latency will drive), and its offset. System Two
    answers a stopped robot (the matcher holds it through a turnover): no lead, or it would
    stop up to the lead short of the door. ``lead_share`` (0..1): the share of the lead ahead
    the robot will really drive (its speed over cruise speed: just after a turn it is slow,
    and a full lead would stop it up to the lead short). ``wall_m``: as door_offset_m. A plate
    placed farther aside than ``max_lateral_m`` hangs on another wall (a side arm's, seen
    through its mouth: textureless_b 106 s4 stopped 4.7 m short of the door): not beside."""
    placed = door_placement(text, geometry, wall_m)
    if placed is None:
        return False, None
    offset = placed.offset_m
    if placed.lateral_m > geometry.max_lateral_m:
        return False, offset
    # The lead counts behind too, whole: a door just passed between two key frames (the side
    # camera still sees its plate) is a stop ~1 m late, where missing it would send the robot on.
    behind = geometry.tolerance_m + (geometry.lead_m if moving else 0.0)
    share = min(1.0, max(0.0, lead_share))
    ahead = geometry.tolerance_m + (geometry.lead_m * share if moving else 0.0)
    return -behind <= offset <= ahead, offset
