"""Arrival at the door: the plate's place and size on a side camera say where its door is."""

from __future__ import annotations

import re

import pytest

from iros.matcher.arrival import check_arrival
from iros.shared.doors import DoorGeometry, at_door, door_offset_m
from iros.shared.messages import OcrText, SceneDescription
from tests.plates import plate

pytestmark = pytest.mark.unit

GEOMETRY = (
    DoorGeometry()
)  # 90 degree cameras, sides at 60 degrees, 4:3, plate 0.2 m, 0.75 m right of its door


@pytest.mark.parametrize(("camera", "plate_ahead", "door_ahead"), [
    ("left", 0.75, 0.0),  # left wall: the plate (right of the door as one faces it) is ahead of it
    ("left", 1.5, 0.75),
    ("left", 0.2, -0.55),
    ("right", 0.0, 0.75),  # right wall: the door is ahead of its plate
    ("right", 0.5, 1.25),
])  # fmt: skip
def test_door_offset_from_the_plate_box(camera: str, plate_ahead: float, door_ahead: float) -> None:
    offset = door_offset_m(plate(camera, plate_ahead), GEOMETRY)
    assert offset == pytest.approx(door_ahead, abs=0.02)


def test_door_offset_in_a_wider_corridor_and_no_bearing_on_the_front_camera() -> None:
    assert door_offset_m(plate("left", 2.0, wall_m=1.6), GEOMETRY) == pytest.approx(1.25, abs=0.02)
    front = OcrText(text="306", camera="front", box=(0.7, 0.4, 0.8, 0.45), confidence=0.9)
    assert door_offset_m(front, GEOMETRY) is None


@pytest.mark.parametrize("camera", ["left", "right"])
@pytest.mark.parametrize("plate_ahead", [0.5, 1.2, 2.5, 3.5])
def test_the_wall_distance_places_a_plate_by_its_bearing_whatever_its_box_height(
    camera: str, plate_ahead: float
) -> None:
    """The OCR box is the text's, not the plate's, and a few pixels tall at 3 m: a box 30 %
    too tall put the door 0.5-1 m short (measured on the simulator: 1.2 m at residential 510,
    the robot stopped 2.3 m before the door). With the side wall's distance from the side
    sensor, the bearing alone places it."""
    true_door = plate_ahead + (-0.75 if camera == "left" else 0.75)
    read = plate(camera, plate_ahead, wall_m=1.2)
    x0, y0, x1, y1 = read.box
    tall = read.model_copy(update={"box": (x0, y0, x1, y0 + 1.3 * (y1 - y0))})
    assert door_offset_m(tall, GEOMETRY, wall_m=1.2) == pytest.approx(true_door, abs=0.02)
    if plate_ahead > 2.0:
        assert abs(door_offset_m(tall, GEOMETRY) - true_door) > 0.3  # by its size alone
    ok, _ = at_door(tall, GEOMETRY, moving=False, wall_m=1.2)
    assert ok is (abs(true_door) <= GEOMETRY.tolerance_m)


def test_a_plate_on_another_wall_is_not_placed_on_the_side_wall() -> None:
    """At a crossing the left camera sees a side arm's plate through its mouth, 1.85 m to the
    left while the corridor's left wall is 1 m away: on that wall its bearing would put it 1.1 m
    nearer (signless crossing: arrival 4.1 m from the door). The size's depth disagrees, so
    the size places it."""
    arm = plate("left", 2.5, wall_m=1.85)
    assert door_offset_m(arm, GEOMETRY, wall_m=1.0) == pytest.approx(door_offset_m(arm, GEOMETRY))
    assert door_offset_m(arm, GEOMETRY) == pytest.approx(1.75, abs=0.02)


def test_arrives_beside_the_door_not_where_the_plate_is_read() -> None:
    # Approaching a door on the left: the plate is read 3 m ahead (the old rule arrived here,
    # 2.3 m short), then 2.3 m (door 1.55 m ahead), 1.9 m (door 1.15 m ahead: the robot stops
    # ~0.3 m later, within 1 m), 0.75 m (door abreast).
    readings = [(3.0, False), (2.3, False), (1.9, True), (0.75, True), (0.2, True)]
    for ahead, arrives in readings:
        ok, _ = at_door(plate("left", ahead), GEOMETRY)
        assert ok is arrives, ahead


def test_check_arrival_with_door_geometry() -> None:
    def scene(texts: list[OcrText]) -> SceneDescription:
        return SceneDescription(seq=1, stamp=1.0, texts=texts)

    far = scene([plate("left", 3.0)])
    check = check_arrival(far, "306", threshold=0.8, door=GEOMETRY)
    assert not check.arrived and "along the corridor" in check.reason
    front_only = scene(
        [OcrText(text="306", camera="front", box=(0.7, 0.4, 0.8, 0.5), confidence=0.9, region="immediate")]
    )
    assert not check_arrival(front_only, "306", threshold=0.8, door=GEOMETRY).arrived
    beside = scene([plate("right", -0.1), plate("right", -0.1, text="305")])
    check = check_arrival(beside, "306", threshold=0.8, door=GEOMETRY)
    assert check.arrived and "its door +0.6" in check.reason
    other = scene([plate("right", -0.1, text="305 ->")])
    assert not check_arrival(other, "306", threshold=0.8, door=GEOMETRY).arrived
    # the loaded demo's false arrival 9 m short: '306.' of the junction board's '304-306' line,
    # read large in the top of the left camera's image, is no door plate
    sign_line = OcrText(text="306.", camera="left", box=(0.26, 0.0, 0.55, 0.18), confidence=0.87)
    assert not check_arrival(scene([sign_line]), "306", threshold=0.8, door=GEOMETRY).arrived
    eye = sign_line.model_copy(update={"box": (0.26, 0.3, 0.55, 0.48)})
    assert check_arrival(scene([eye]), "306", threshold=0.8, door=GEOMETRY).arrived
    # read 30 % too tall, the plate 2.2 m ahead on the left looks nearer: its door at +1.2 m
    # would be taken for arrival (with the lead); the wall's distance says +1.45 m: not yet
    x0, y0, x1, y1 = plate("left", 2.2).box
    tall = scene([plate("left", 2.2).model_copy(update={"box": (x0, y0, x1, y0 + 1.3 * (y1 - y0))})])
    assert check_arrival(tall, "306", threshold=0.8, door=GEOMETRY).arrived
    placed = check_arrival(tall, "306", threshold=0.8, door=GEOMETRY, walls={"left": 1.0})
    assert not placed.arrived and re.search(r"at \+1\.[45] m along the corridor", placed.reason)


@pytest.mark.parametrize(("door_ahead", "lead_share", "arrives"), [
    (1.09, 1.0, True),  # at cruise speed the robot drives ~0.6 m on before it stops
    (1.09, 0.25, False),  # just after a turn it is slow and would stop 1.09 m short
    (0.7, 0.25, True),
    (0.5, 0.0, True),  # standing: the tolerance alone
    (-0.8, 0.0, True),  # a door just passed keeps the whole lead behind
])  # fmt: skip
def test_the_lead_ahead_scales_with_the_speed(door_ahead: float, lead_share: float, arrives: bool) -> None:
    ok, offset = at_door(plate("left", door_ahead + 0.75), GEOMETRY, lead_share=lead_share)
    assert offset == pytest.approx(door_ahead, abs=0.02)
    assert ok is arrives


def test_a_plate_on_a_side_arms_wall_is_no_door_beside_the_robot() -> None:
    """textureless_b 106 s4: at a crossing the left camera read 106 on the far wall of the side
    arm, 3 m to the left, with no side wall measured there (the mouth): by its size alone its
    door was 0.8 m along the corridor, 'beside', and the robot stopped 4.7 m from the door. A
    plate beside the robot hangs on this corridor's wall: one placed farther aside than
    max_lateral_m (1.8 m) is not."""
    arm = plate("left", 1.2, wall_m=3.0)  # its door 0.45 m ahead, but 3 m aside
    ok, offset = at_door(arm, GEOMETRY, moving=False)
    assert not ok and offset == pytest.approx(0.45, abs=0.02)
    near = plate("left", 1.2, wall_m=1.0)  # the same place along, on this corridor's wall
    assert at_door(near, GEOMETRY, moving=False)[0]
    wide = plate("right", 0.5, wall_m=1.6)  # a 3 m corridor, the robot 0.1 m off its centre
    assert at_door(wide, GEOMETRY, moving=False) == (False, pytest.approx(1.25, abs=0.02))
    assert at_door(wide, GEOMETRY)[0]  # moving: within tolerance plus lead, and not too far aside
