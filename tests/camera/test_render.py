"""The renderer: geometry of label and depth images, FrameSets, readable door plates."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from iros.camera.sim.building import PLATE_W_M, make_building
from iros.camera.sim.geometry import Pose
from iros.camera.sim.world import CameraRig, SimWorld
from iros.shared import ade20k
from iros.shared.codec import decode, encode
from iros.shared.images import decode_camera
from iros.shared.messages import FrameSet

pytestmark = pytest.mark.unit


def test_facing_a_wall_depth_and_labels_match_geometry() -> None:
    b = make_building("tiny")
    # west end wall of the tiny corridor is at x = -1 (node S at 0, half width 1)
    world = SimWorld(b, pose=Pose(2.0, 0.0, math.pi), rig=CameraRig.default(160, 120))
    front = world.render()["front"]
    h, w = front.labels.shape
    assert front.depth[h // 2, w // 2] == pytest.approx(3.0, rel=0.01)
    assert front.labels[h // 2, w // 2] in (ade20k.WALL, ade20k.DOOR, ade20k.SIGNBOARD)
    assert front.labels[h - 1, w // 2] == ade20k.FLOOR
    assert front.labels[0, w // 2] == ade20k.CEILING
    # the floor/wall boundary at the centre column: z = 0 at depth 3 m, camera 1.2 m high
    fy = front.camera.pinhole().fx
    column = front.labels[:, w // 2]
    first_floor = int(np.argmax(column == ade20k.FLOOR))
    assert first_floor == pytest.approx(h / 2 + fy * 1.2 / 3.0, abs=1.5)


def test_views_have_the_rig_shape_and_plausible_classes() -> None:
    rig = CameraRig.default(200, 150)
    views = SimWorld(make_building("office"), rig=rig).render()
    assert set(views) == {"left", "front", "right"}
    for view in views.values():
        assert view.rgb.shape == (150, 200, 3) and view.rgb.dtype == np.uint8
        assert view.labels.shape == (150, 200) and view.labels.dtype == np.uint8
        assert view.depth.dtype == np.float32 and np.all(view.depth > 0)
        classes = set(np.unique(view.labels).tolist())
        assert {ade20k.WALL, ade20k.FLOOR, ade20k.CEILING} <= classes
        assert classes <= set(ade20k.NAMES)


def test_glass_walls_are_labelled_windowpane() -> None:
    building = make_building("glass")
    seen = set()
    for room in list(building.rooms.values())[::3]:
        pose = Pose(room.approach[0], room.approach[1], math.atan2(-room.normal[1], -room.normal[0]))
        views = SimWorld(building, pose=pose, rig=CameraRig.default(96, 72)).render()
        for view in views.values():
            seen.update(np.unique(view.labels).tolist())
    assert ade20k.WINDOWPANE in seen and ade20k.DOOR in seen


def test_frame_set_is_a_valid_wire_message_with_labels() -> None:
    world = SimWorld(make_building("tiny"), rig=CameraRig.default(160, 120))
    frames = world.frame_set(seq=7, stamp=12.5)
    again = decode(encode(frames), FrameSet)
    assert again.seq == 7 and [c.camera for c in again.cameras] == ["left", "front", "right"]
    for image in again.cameras:
        assert decode_camera(image).shape == (120, 160, 3)
        assert image.labels is not None and image.labels.to_numpy().shape == (120, 160)
        assert image.intrinsics.fx == pytest.approx(80.0)
    assert again.camera("left").yaw_deg == 60.0 and again.camera("right").yaw_deg == -60.0


def test_noise_changes_frame_to_frame_but_not_the_scene() -> None:
    world = SimWorld(make_building("residential"), rig=CameraRig.default(96, 72))
    a, b = world.render()["front"], world.render()["front"]
    assert not np.array_equal(a.rgb, b.rgb)
    assert np.array_equal(a.labels, b.labels)
    assert np.abs(a.rgb.astype(int) - b.rgb.astype(int)).mean() < 12


@pytest.fixture(scope="module")
def ocr():
    rapidocr = pytest.importorskip("rapidocr_onnxruntime")
    return rapidocr.RapidOCR()


def _read(ocr, rgb: np.ndarray) -> list[str]:
    result, _ = ocr(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    return [r[1] for r in (result or [])]


@pytest.mark.parametrize(("preset", "room"), [("tiny", "306"), ("residential", "506"), ("office", "A305")])
def test_ocr_reads_the_door_plate_from_two_metres(ocr, preset: str, room: str) -> None:
    building = make_building(preset)
    door = building.rooms[room]
    nx, ny = door.normal
    right = (-ny, nx)
    offset = 0.9 / 2 + 0.1 + PLATE_W_M / 2
    plate = (door.door[0] + right[0] * offset, door.door[1] + right[1] * offset)
    pose = Pose(plate[0] + nx * 2.0, plate[1] + ny * 2.0, math.atan2(-ny, -nx))
    front = SimWorld(building, pose=pose, rig=CameraRig.default(640, 480)).render()["front"]
    assert room in _read(ocr, front.rgb)


def test_ocr_reads_sign_ranges_with_their_arrows(ocr) -> None:
    building = make_building("tiny")
    # arriving at the T from the north branch, the sign faces the robot
    front = SimWorld(building, pose=Pose(14.0, 2.5, -math.pi / 2), rig=CameraRig.default(640, 480)).render()
    texts = [t.replace(" ", "") for t in _read(ocr, front["front"].rgb)]
    assert "301-303->" in texts  # the rooms back towards the entrance are to the right
    assert any(t.startswith("305-307<") for t in texts)


def test_a_partial_rendering_completed_later_is_the_full_rendering() -> None:
    # the eval renders the front camera for the executor and the sides only when perception
    # takes the frame set: the same noise frame, so the images are one rendering's
    b = make_building("tiny")
    pose = Pose(4.0, 0.0, 0.1)
    full_world = SimWorld(b, pose=pose, rig=CameraRig.default(160, 120), noise_seed=3)
    full_world.render()  # one frame in, so the noise frame index is not 0
    full = full_world.render()
    parts = SimWorld(b, pose=pose, rig=CameraRig.default(160, 120), noise_seed=3)
    parts.render(("front",))
    frame = parts.rendered
    front = parts.render(("front",))
    assert list(front) == ["front"] and parts.rendered == frame + 1
    sides = parts.render(("left", "right"), frame=frame)
    assert parts.rendered == frame + 1  # completing a frame starts no new one
    for name, view in {**front, **sides}.items():
        assert np.array_equal(view.rgb, full[name].rgb), name
        assert np.array_equal(view.labels, full[name].labels), name
    # a new frame has a new noise pattern on the same pose
    assert not np.array_equal(parts.render(("front",))["front"].rgb, full["front"].rgb)


@pytest.mark.parametrize(
    ("side", "glass_camera", "plain_camera"), [("left", "left", "right"), ("right", "right", "left")]
)
def test_glass_on_one_wall_only_is_seen_on_that_side_only(
    side: str, glass_camera: str, plain_camera: str
) -> None:
    # a corridor walked from S to E with glass on one wall: that side's camera sees windowpane,
    # the other side's camera sees a plain wall; `glass: true` (both walls) loads as before
    from iros.camera.sim.building import build
    from iros.camera.sim.spec import BuildingSpec

    def spec(glass: object) -> BuildingSpec:
        return BuildingSpec.model_validate(
            {
                "name": "one_glass_wall",
                "nodes": {"S": [0, 0], "E": [20, 0]},
                "corridors": [{"from": "S", "to": "E", "glass": glass}],
                "start": {"node": "S", "towards": "E"},
            }
        )

    building = build(spec(side))
    views = SimWorld(building, pose=Pose(10.0, 0.0, 0.0), rig=CameraRig.default(96, 72)).render()
    assert ade20k.WINDOWPANE in set(np.unique(views[glass_camera].labels).tolist())
    assert ade20k.WINDOWPANE not in set(np.unique(views[plain_camera].labels).tolist())
    both = SimWorld(build(spec(True)), pose=Pose(10.0, 0.0, 0.0), rig=CameraRig.default(96, 72)).render()
    assert all(
        ade20k.WINDOWPANE in set(np.unique(v.labels).tolist()) for k, v in both.items() if k != "front"
    )
    with pytest.raises(ValueError, match="glass"):
        spec("up")
