"""The per-frame-set core on bad input: described or skipped with a reason, never a crash."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest

from iros.perception.encoders import PatchDescriptorEncoder
from iros.perception.ocr import NoOcr, RapidOcrReader
from iros.perception.pipeline import Perception
from iros.perception.segmentation import SimLabelSegmenter
from iros.shared.config.perception import PerceptionSettings
from iros.shared.images import camera_image, encode_jpeg
from iros.shared.messages import CameraImage, FrameSet, Pose2D

from .corridor_scenes import frame_set, junction, render, straight_corridor

pytestmark = pytest.mark.unit


class StepClock:
    """A fake clock: each reading is 1 ms after the last, so latencies are deterministic."""

    def __init__(self) -> None:
        self._ticks = itertools.count()

    def __call__(self) -> float:
        return next(self._ticks) / 1000.0


def _perception(ocr=None, **overrides: object) -> Perception:
    settings = PerceptionSettings(**overrides)
    return Perception(PatchDescriptorEncoder(), SimLabelSegmenter(), ocr or NoOcr(), settings, StepClock())


def _replace(frames: FrameSet, name: str, **update: object) -> FrameSet:
    cameras = [c.model_copy(update=update) if c.camera == name else c for c in frames.cameras]
    return frames.model_copy(update={"cameras": cameras})


def test_a_key_frame_has_every_stage_latency_and_sentences() -> None:
    perception = _perception()
    result = perception.process(frame_set(junction(at=6.0), 5.0, seq=7))
    scene = result.scene
    assert scene is not None and scene.seq == 7 and result.gate.seq == 7
    assert set(scene.latency_ms) == {
        "encoder",
        "kfc",
        "segmentation",
        "vp_zones",
        "ocr",
        "description",
        "total",
    }
    assert all(v > 0 for v in scene.latency_ms.values())
    assert "A floor is on the left side, immediate." in scene.sentences()
    assert scene.notes == [] and scene.goal_similarity is None  # the descriptor has no text tower
    perception.close()


def test_corrupt_jpeg_is_left_out_and_noted() -> None:
    perception = _perception()
    frames = _replace(frame_set(straight_corridor(), 1.0), "left", data=b"\xff\xd8garbage")
    result = perception.process(frames)
    assert result.gate is not None and set(result.gate.per_camera) == set()
    assert result.problems == ("corrupt_jpeg",)
    assert any(n.startswith("left camera: corrupt JPEG") for n in result.scene.notes)
    assert {f.camera for f in result.scene.spatial} == {"front", "right"}
    perception.close()


def test_wrong_size_missing_camera_and_black_frame_are_each_described() -> None:
    perception = _perception()
    frames = frame_set(straight_corridor(), 1.0, cameras=("front", "right"))
    small = encode_jpeg(np.full((120, 160, 3), 128, np.uint8))
    frames = _replace(frames, "right", data=small)  # metadata still says 320x240
    black = camera_image("left", np.zeros((240, 320, 3), np.uint8), yaw_deg=60.0)
    frames = frames.model_copy(update={"cameras": [*frames.cameras, black]})
    result = perception.process(frames)
    assert sorted(result.problems) == ["black_frame", "wrong_size"]
    notes = " | ".join(result.scene.notes)
    assert "right camera: JPEG is 160x120 but the metadata says 320x240" in notes
    assert "left camera: black frame" in notes
    assert set(result.scene.vanishing_points) == {"front"}
    missing = perception.process(frame_set(straight_corridor(), 1.0, cameras=("front",), seq=2))
    assert missing.problems.count("missing_camera") == 2
    perception.close()


def test_no_usable_camera_skips_and_keeps_the_last_key_frame() -> None:
    perception = _perception()
    good = frame_set(straight_corridor(), 1.0, seq=0)
    assert perception.process(good).gate.is_key
    key = dict(perception.key_frame)
    blacked = good
    for name in ("left", "front", "right"):
        blacked = _replace(blacked, name, data=encode_jpeg(np.zeros((240, 320, 3), np.uint8)))
    skipped = perception.process(blacked.model_copy(update={"seq": 1}))
    assert skipped.gate is None and skipped.skipped == "no_usable_camera"
    assert skipped.problems == ("black_frame",) * 3
    assert perception.key_frame is not None and perception.key_frame.keys() == key.keys()
    again = perception.process(good.model_copy(update={"seq": 2}))
    assert not again.gate.is_key  # compared with the key frame from before the bad one
    perception.close()


def test_no_vanishing_lines_fall_back_to_the_floor_and_say_so() -> None:
    perception = _perception()
    plain = np.full((240, 320, 3), 150, np.uint8)
    labels = np.zeros((240, 320), np.uint8)
    labels[160:, 60:260] = 3  # floor
    from iros.shared.messages import Array

    image = camera_image("front", plain).model_copy(update={"labels": Array.from_numpy(labels)})
    result = perception.process(FrameSet(seq=0, stamp=0.0, cameras=[image]))
    assert "front camera: no vanishing lines; corridor centre from the floor mask" in result.scene.notes
    assert "no_vp_lines" in result.problems
    vx, vy = result.scene.vanishing_points["front"]
    assert abs(vx - 160) < 3 and abs(vy - 160) < 3
    perception.close()


def test_without_sim_labels_the_scene_still_has_vps_and_says_why_no_facts() -> None:
    perception = _perception()
    result = perception.process(frame_set(straight_corridor(), 1.0, with_labels=False))
    assert result.scene.spatial == []
    assert "front camera: no sim_labels mask; no spatial facts" in result.scene.notes
    assert set(result.scene.vanishing_points) == {"left", "front", "right"}
    perception.close()


def test_ocr_text_on_two_cameras_is_reported_once_with_its_zone() -> None:
    sign = render(straight_corridor(), 1.0, 0.0, 0.0).rgb.copy()
    cv2.rectangle(sign, (20, 100), (120, 150), (245, 245, 245), -1)
    cv2.putText(sign, "306", (35, 140), cv2.FONT_HERSHEY_SIMPLEX, 1.2, (10, 10, 10), 3)
    frames = FrameSet(
        seq=0,
        stamp=0.0,
        cameras=[camera_image("front", sign), camera_image("left", sign, yaw_deg=60.0)],
    )
    perception = _perception(ocr=RapidOcrReader(), parallel_stages=True)
    scene = perception.process(frames).scene
    perception.close()
    hits = [t for t in scene.texts if "306" in t.text]
    assert len(hits) == 1, scene.texts
    assert hits[0].side == "left" and hits[0].region == "immediate"
    assert "'306' on the" in " ".join(scene.sentences())


def test_sequential_and_parallel_stages_give_the_same_scene() -> None:
    frames = frame_set(junction(at=6.0), 5.0)
    scenes = []
    for parallel, batch in ((False, False), (True, True)):
        perception = _perception(parallel_stages=parallel, batch_cameras=batch)
        scenes.append(perception.process(frames).scene)
        perception.close()
    assert scenes[0].spatial == scenes[1].spatial
    assert scenes[0].vanishing_points == scenes[1].vanishing_points


def test_camera_image_validation_still_guards_the_message() -> None:
    with pytest.raises(ValueError, match="not JPEG"):
        CameraImage.model_validate(
            {**frame_set(straight_corridor(), 0.0).cameras[0].model_dump(), "data": b"PNG!!"}
        )


def test_a_standing_robot_is_re_described_after_the_max_interval_and_a_new_trip_starts_key() -> None:
    perception = _perception(kfc_max_interval_s=4.0)
    view = straight_corridor()
    stamps = [0.0, 1.0, 2.0, 3.9, 4.0, 5.0, 8.1]
    keys = []
    for seq, stamp in enumerate(stamps):
        frames = frame_set(view, 5.0, seq=seq).model_copy(update={"stamp": 100.0 + stamp})
        keys.append(perception.process(frames).gate.is_key)
    # identical frames are never key by similarity; only the first and the 4 s refreshes are
    assert keys == [True, False, False, False, True, False, True]
    perception.reset()
    assert perception.process(frame_set(view, 5.0, seq=9).model_copy(update={"stamp": 108.2})).gate.is_key
    never = _perception(kfc_max_interval_s=0.0)
    flags = [
        never.process(frame_set(view, 5.0, seq=s).model_copy(update={"stamp": 100.0 + 10 * s})).gate.is_key
        for s in range(3)
    ]
    assert flags == [True, False, False]
    perception.close()
    never.close()


def test_a_robot_driving_down_a_corridor_that_looks_the_same_is_re_described_every_1_5_m() -> None:
    # Glass and bare walls look alike for metres, so KFC does not fire: the odometry does
    # (a sign 2 m before a junction must be read before it is beside the robot).
    perception = _perception(kfc_max_interval_s=0.0)
    view = straight_corridor()

    def key(seq: int, x: float | None, yaw: float = 0.0) -> bool:
        pose = None if x is None else Pose2D(x=x, y=0.1 * x, yaw=yaw)
        frames = frame_set(view, 5.0, seq=seq).model_copy(update={"stamp": 100.0 + seq})
        return perception.process(frames, pose=pose).gate.is_key

    drive = [(0, 0.0), (1, 0.7), (2, 1.4), (3, 1.6), (4, 2.9), (5, 3.2), (6, None), (7, 9.0)]
    keys = [key(seq, x) for seq, x in drive]
    # 1.6 m (and 0.16 aside) from 0, then 1.6 from 1.6; no odometry heard: no distance
    assert keys == [True, False, False, True, False, True, False, True]
    assert key(8, 9.0, yaw=3.0) is False  # turning in place is no distance
    assert key(9, 10.6) is True
    perception.reset()
    assert perception.moved_m(Pose2D(x=50.0, y=0.0, yaw=0.0)) == 0.0  # a new trip forgets where
    off = _perception(kfc_max_interval_s=0.0, kfc_max_distance_m=0.0)
    assert [
        off.process(frame_set(view, 5.0, seq=s), pose=Pose2D(x=5.0 * s, y=0.0, yaw=0.0)).gate.is_key
        for s in range(3)
    ] == [True, False, False]
    perception.close()
    off.close()


def test_the_gate_decodes_at_reduced_scale_but_checks_the_exact_size() -> None:
    # At 640x480 the gate reads the JPEG at 1/4 (160x120 >= the descriptor's 84): a
    # 637x480 image decodes to the same 160x120, so only the header can tell it from 640x480.
    perception = _perception()
    frames = frame_set(straight_corridor(), 1.0, cameras=("front", "right"), width=640, height=480)
    right = frames.camera("right")
    off_by_three = encode_jpeg(np.full((480, 637, 3), 128, np.uint8))
    result = perception.process(_replace(frames, "right", data=off_by_three))
    assert right is not None and (right.width, right.height) == (640, 480)
    assert result.problems == ("missing_camera", "wrong_size")
    assert "right camera: JPEG is 637x480 but the metadata says 640x480" in " | ".join(result.scene.notes)
    # The key-frame stages see the front camera's full-size image: its VP is in 640-wide pixels.
    assert 240.0 < result.scene.vanishing_points["front"][0] < 400.0
    perception.close()
