"""The perception service as its own process over a real router: frames in, scenes out."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import pytest

from iros.shared.codec import decode, encode
from iros.shared.images import camera_image
from iros.shared.messages import (
    Diagnostics,
    DiagnosticsRequest,
    ExecutorState,
    FrameSet,
    GateScore,
    Goal,
    Pose2D,
    SceneDescription,
)
from iros.shared.testing import Router, spawn_service, stop_process

from .corridor_scenes import frame_set, junction, straight_corridor

pytestmark = pytest.mark.integration


class Collector:
    def __init__(self, kind: type) -> None:
        self.kind = kind
        self.items: list = []
        self.cond = threading.Condition()

    def __call__(self, sample) -> None:
        message = decode(sample.payload.to_bytes(), self.kind)
        with self.cond:
            self.items.append(message)
            self.cond.notify_all()

    def wait_for(self, predicate, timeout: float = 20.0):
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                found = [m for m in self.items if predicate(m)]
                if found:
                    return found[0]
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"no matching {self.kind.__name__}; got {self.items}")
                self.cond.wait(remaining)


def _with_sign(frames: FrameSet, text: str) -> FrameSet:
    from iros.shared.images import decode_camera

    front = frames.camera("front")
    rgb = decode_camera(front).copy()
    cv2.rectangle(rgb, (110, 40), (215, 85), (245, 245, 245), -1)
    cv2.putText(rgb, text, (120, 78), cv2.FONT_HERSHEY_SIMPLEX, 1.1, (10, 10, 10), 3)
    signed = camera_image("front", rgb).model_copy(update={"labels": front.labels})
    cameras = [signed if c.camera == "front" else c for c in frames.cameras]
    return frames.model_copy(update={"cameras": cameras})


def test_frames_in_scene_descriptions_out(router: Router, tmp_path: Path) -> None:
    config = router.write_config(
        tmp_path / "perception.yaml",
        {
            "perception": {
                "encoder": "patch_descriptor",
                "segmentation": "sim_labels",
                "ocr": "rapidocr",
                "kfc_max_interval_s": 0.0,  # key frames by similarity and distance only
            }
        },
    )
    proc = spawn_service("perception", config, log_path=tmp_path / "perception.log")
    session = router.client()
    keys = router.keys
    gates, scenes = Collector(GateScore), Collector(SceneDescription)
    subs = [session.declare_subscriber(keys.gate, gates), session.declare_subscriber(keys.scene, scenes)]
    try:
        router.wait_alive("perception", timeout=30.0)
        session.put(keys.goal, encode(Goal(id="g1", text="go to room 306", destination_text="306")))
        time.sleep(0.3)

        def send(frames: FrameSet) -> GateScore:
            # Latest wins at the service: send one frame set at a time, wait for its gate.
            deadline = time.monotonic() + 30.0
            while True:
                session.put(keys.frames, encode(frames))
                try:
                    return gates.wait_for(lambda g: g.seq == frames.seq, timeout=3.0)
                except TimeoutError:
                    if time.monotonic() > deadline:
                        raise

        first = send(_with_sign(frame_set(junction(at=6.0), 5.0, seq=1), "306"))
        assert first.is_key
        scene = scenes.wait_for(lambda s: s.seq == 1)
        sentences = scene.sentences()
        assert "A floor is on the left side, immediate." in sentences
        assert any(t.text == "306" and t.camera == "front" for t in scene.texts), scene.texts
        assert any(s.startswith("'306' on the front camera") for s in sentences), sentences
        assert set(scene.latency_ms) >= {"encoder", "kfc", "segmentation", "vp_zones", "ocr", "description"}

        repeat = send(_with_sign(frame_set(junction(at=6.0), 5.0, seq=2), "306"))
        assert not repeat.is_key and repeat.combined > 0.85

        corrupt = frame_set(straight_corridor(), 5.0, seq=3)
        corrupt = corrupt.model_copy(
            update={
                "cameras": [
                    c.model_copy(update={"data": b"\xff\xd8broken"}) if c.camera == "right" else c
                    for c in corrupt.cameras
                ]
            }
        )
        degraded = send(corrupt)
        assert set(degraded.per_camera) == {"left", "front"}

        # The robot drives on down a corridor that looks the same: a key frame once the
        # executor's odometry is perception.kfc_max_distance_m (1.5 m) from the last one's.
        # The executor's state at 20 Hz, as the real one publishes it: perception hears the
        # latest pose whenever a frame set comes, however slow the machine.
        odometry = {"x": 0.0}
        driving = threading.Event()

        def publish_state() -> None:
            while not driving.wait(0.05):
                pose = Pose2D(x=odometry["x"], y=0.0, yaw=0.0)
                session.put(
                    keys.executor_state, encode(ExecutorState(stamp=time.time(), state="Forward", pose=pose))
                )

        publisher = threading.Thread(target=publish_state, daemon=True)
        publisher.start()
        time.sleep(0.5)  # a few states out before the key frame that starts the count
        seq, goals = 3, 1
        deadline = time.monotonic() + 30.0
        while True:  # a new trip starts key; resent until one is (the goal travels on its own key)
            goals += 1
            session.put(
                keys.goal, encode(Goal(id=f"g{goals}", text="go to room 306", destination_text="306"))
            )
            seq += 1
            if send(frame_set(junction(at=6.0), 5.0, seq=seq)).is_key or time.monotonic() > deadline:
                break
        for x in (0.5, 1.0):
            odometry["x"] = x
            seq += 1
            assert not send(frame_set(junction(at=6.0), 5.0, seq=seq)).is_key
        odometry["x"] = 1.6
        deadline = time.monotonic() + 30.0
        moved = False
        while not moved and time.monotonic() < deadline:
            seq += 1
            moved = send(frame_set(junction(at=6.0), 5.0, seq=seq)).is_key
        driving.set()
        assert moved, "1.6 m driven and no key frame"

        replies = list(
            session.get(keys.diag("perception"), payload=encode(DiagnosticsRequest()), timeout=5.0)
        )
        diagnostics = decode(replies[0].ok.payload.to_bytes(), Diagnostics)
        assert diagnostics.counters["problem:corrupt_jpeg"] == 1
        assert diagnostics.counters["frames"] >= 7 and diagnostics.counters["goals"] == goals
        assert proc.poll() is None  # bad input never stops the service
        assert len({s.seq for s in scenes.items}) == diagnostics.counters["key_frames"]
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        code = stop_process(proc)
    assert code == 0, (tmp_path / "perception.log").read_text()


def test_a_missing_model_stops_start_up_with_the_fix(router: Router, tmp_path: Path) -> None:
    config = router.write_config(
        tmp_path / "perception.yaml",
        {"perception": {"encoder": "siglip", "encoder_model": {"path": str(tmp_path / "no-siglip")}}},
    )
    log = tmp_path / "perception.log"
    proc = spawn_service("perception", config, log_path=log, env={"HF_HUB_CACHE": str(tmp_path / "hub")})
    assert proc.wait(60.0) == 2
    text = log.read_text()
    assert str(tmp_path / "no-siglip") in text and "huggingface-cli download" in text
