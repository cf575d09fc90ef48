"""Real photographs through the real perception service (Zenoh, msgpack, its own process) with
the offline configuration's segmenter: spatial facts come out, with no simulator labels."""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import pytest

from iros.shared.codec import encode
from iros.shared.config import load_config
from iros.shared.images import camera_image
from iros.shared.messages import FrameSet, GateScore, SceneDescription
from iros.shared.testing import Router, spawn_service, stop_process

from ..realdata import real_path
from .test_service import Collector

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
PHOTOS = {"left": "yud_P1020860.jpg", "front": "yud_P1040814.jpg", "right": "yud_P1020817.jpg"}


def test_the_offline_default_segments_real_photos() -> None:
    offline = load_config(REPO / "configs" / "offline.yaml", env={})
    assert offline.perception.segmentation == "effnet"  # the default for real footage and the simulator


def test_a_real_photo_set_yields_floor_and_wall_facts(router: Router, tmp_path: Path) -> None:
    config = router.write_config(
        tmp_path / "perception.yaml",
        {"perception": {"encoder": "patch_descriptor", "segmentation": "effnet", "ocr": "none"}},
    )
    proc = spawn_service("perception", config, log_path=tmp_path / "perception.log")
    session = router.client()
    keys = router.keys
    gates, scenes = Collector(GateScore), Collector(SceneDescription)
    subs = [session.declare_subscriber(keys.gate, gates), session.declare_subscriber(keys.scene, scenes)]
    cameras = []
    for name, file in PHOTOS.items():
        rgb = cv2.cvtColor(cv2.imread(str(real_path(f"corridors_vp/{file}"))), cv2.COLOR_BGR2RGB)
        cameras.append(camera_image(name, rgb, yaw_deg={"left": 60.0, "front": 0.0, "right": -60.0}[name]))
    frames = FrameSet(seq=1, stamp=1.0, source="replay", cameras=cameras)
    assert all(c.labels is None for c in frames.cameras)  # nothing the simulator knows
    try:
        router.wait_alive("perception", timeout=60.0)
        deadline = time.monotonic() + 60.0
        while True:  # latest wins at the service: resend until its gate comes back
            session.put(keys.frames, encode(frames))
            try:
                gates.wait_for(lambda g: g.seq == 1, timeout=5.0)
                break
            except TimeoutError:
                if time.monotonic() > deadline:
                    raise
        scene = scenes.wait_for(lambda s: s.seq == 1, timeout=60.0)
        labels = {(f.label, f.camera) for f in scene.spatial}
        assert ("floor", "front") in labels, scene.spatial
        assert any(label == "wall" for label, _ in labels), scene.spatial
        assert {f.camera for f in scene.spatial if f.label == "floor"} >= {"front"}
        assert not any("no effnet mask" in n for n in scene.notes), scene.notes
        assert scene.latency_ms["segmentation"] > 0.0
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        code = stop_process(proc)
    assert code == 0, (tmp_path / "perception.log").read_text()
