"""Simulator ground truth stays on its sim-only key: requests and the matcher's frames carry none."""

from __future__ import annotations

from pathlib import Path

import pytest

from iros.shared.codec import decode, encode
from iros.shared.messages import (
    FrameSet,
    SceneDescription,
    SimLabels,
    TableRequest,
    ThinkRequest,
    without_labels,
)
from iros.shared.testing import Router, spawn_service, stop_process
from tests.shared.samples import frame_set, goal, scene, table

from .conftest import Listener


@pytest.mark.unit
def test_requests_to_the_reasoner_never_carry_label_images() -> None:
    fs = frame_set()
    assert all(c.labels is not None for c in fs.cameras)  # a simulator frame set
    think = ThinkRequest(request_id="k", goal=goal(), scene=scene(), frames=fs, table=table())
    tabled = TableRequest(request_id="t", goal=goal(), frames=fs)
    for request in (think, tabled):
        assert all(c.labels is None for c in request.frames.cameras)
        # and not on the wire either, whoever built the request
        back = decode(encode(request), type(request))
        assert all(c.labels is None for c in back.frames.cameras)
    split = SimLabels.of(fs)
    assert split is not None and split.attach(without_labels(fs)) == fs


@pytest.mark.integration
def test_the_matchers_frames_carry_no_labels_and_sim_labels_segmentation_still_sees_them(
    router: Router, tmp_path: Path
) -> None:
    config = router.write_config(
        tmp_path / "config.yaml",
        {
            "camera": {"width": 160, "height": 120, "rate_hz": 2.0},
            "perception": {"encoder": "patch_descriptor", "segmentation": "sim_labels", "ocr": "none"},
        },
    )
    session = router.client()
    frames = Listener(session, router.keys.frames)  # what the matcher, executor and recorder get
    scenes = Listener(session, router.keys.scene)
    camera = spawn_service("camera", config, log_path=tmp_path / "camera.log")
    perception = spawn_service("perception", config, log_path=tmp_path / "perception.log")
    try:
        router.wait_alive("camera", timeout=30.0)
        router.wait_alive("perception", timeout=60.0)
        session.put(router.keys.goal, encode(goal()))
        assert scenes.wait_for(lambda s: len(s) >= 1, 60.0), (tmp_path / "perception.log").read_text()
        got = [decode(p, FrameSet) for _, p in frames.snapshot()]
        assert got and all(c.labels is None for f in got for c in f.cameras)
        first = decode(scenes.snapshot()[0][1], SceneDescription)
        # Segmentation ran on the simulator's label images (floor and wall facts) all the same.
        assert {f.label for f in first.spatial} >= {"floor", "wall"}, first.spatial
        assert "no_labels" not in " ".join(first.notes)
    finally:
        frames.close()
        scenes.close()
        session.close()
        codes = stop_process(perception), stop_process(camera)
    assert codes == (0, 0)
