"""Perception on the simulator's "tiny" building (iros.camera.sim): S(0,0) -> J(14,0) -> E,
with a left branch J -> N. The corridor is 2 m wide, so the branch opens at x = 13 m."""

from __future__ import annotations

import math
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sim_world = pytest.importorskip("iros.camera.sim.world")
sim_building = pytest.importorskip("iros.camera.sim.building")

from iros.perception.encoders import PatchDescriptorEncoder  # noqa: E402
from iros.perception.ocr import NoOcr  # noqa: E402
from iros.perception.pipeline import Perception  # noqa: E402
from iros.perception.segmentation import SimLabelSegmenter  # noqa: E402
from iros.perception.vanishing import vanishing_point  # noqa: E402
from iros.perception.zones import spatial_facts  # noqa: E402
from iros.shared.codec import decode, encode  # noqa: E402
from iros.shared.config.perception import PerceptionSettings  # noqa: E402
from iros.shared.messages import GateScore, SceneDescription  # noqa: E402
from iros.shared.testing import Router, spawn_service, stop_process  # noqa: E402

Pose = sim_world.Pose


@pytest.fixture(scope="module")
def world():
    building = sim_building.make_building("tiny")
    return sim_world.SimWorld(building, building.start_pose, sim_world.CameraRig.default())


def _at(world, x: float, y: float = 0.0, yaw_deg: float = 0.0):
    world.teleport(Pose(x, y, math.radians(yaw_deg)))
    return world


def _perception(**overrides: object) -> Perception:
    settings = PerceptionSettings(ocr="none", **overrides)
    return Perception(PatchDescriptorEncoder(), SimLabelSegmenter(), NoOcr(), settings, time.perf_counter)


@pytest.mark.unit
def test_vanishing_point_error_on_simulated_corridors(world) -> None:
    errors = []
    for x in (1.0, 4.0, 7.0, 10.0):
        for yaw in (-15.0, -5.0, 0.0, 8.0):
            view = _at(world, x, 0.2, yaw).render()["front"]
            vp = vanishing_point(view.rgb, None)
            truth = view.vanishing_point
            assert truth is not None
            errors.append(math.hypot(vp.x - truth[0], vp.y - truth[1]))
    # pixels, on 640x480: 0.76 measured with the sub-pixel edge re-fit, 1.75 without it
    assert np.median(errors) < 1.2, errors
    assert np.mean(np.array(errors) < 10.0) >= 0.9, errors


@pytest.mark.unit
@pytest.mark.parametrize("method", ["patch", "pooled"])
def test_driving_into_the_junction_is_key_for_patch_kfc_and_missed_by_pooled(world, method: str) -> None:
    perception = _perception(kfc_method=method)
    xs = [11.0, 11.5, 12.0, 12.5, 13.0, 13.5]
    keys = [
        x
        for seq, x in enumerate(xs)
        if perception.process(_at(world, x).frame_set(seq, seq * 0.5)).gate.is_key
    ]
    perception.close()
    if method == "patch":
        assert keys[0] == 11.0 and len(keys) >= 2  # the first frame set is always key
        assert 12.5 <= keys[1] <= 13.5, keys  # straight part: no key; the branch opening: key
    else:
        assert keys == [11.0], keys  # the pooled baseline sees "a corridor" throughout


@pytest.mark.unit
def test_the_left_branch_yields_a_left_floor_sentence_only_near_it(world) -> None:
    def floor_sentences(x: float) -> set[str]:
        view = _at(world, x).render()["front"]
        vp = vanishing_point(view.rgb, view.labels)
        return {f.sentence() for f in spatial_facts(view.labels, "front", (vp.x, vp.y)) if f.label == "floor"}

    assert "A floor is on the left side, immediate." in floor_sentences(12.0)
    assert not any("left side" in s or "right side" in s for s in floor_sentences(8.0))


@pytest.mark.unit
@pytest.mark.parametrize("from_rig", [True, False])
def test_side_cameras_see_an_opening_only_at_the_branch(from_rig: bool) -> None:
    """Door frames on a side wall vote for phantom VPs; with the VP carried over from the front
    camera, a side camera reports floor toward its side only where the branch opens."""
    from iros.matcher.matching import robot_direction

    building = sim_building.make_building("tiny")
    world = sim_world.SimWorld(building, building.start_pose, sim_world.CameraRig.default(320, 240))
    perception = _perception(vp_from_rig=from_rig)

    def side_floor(x: float) -> float:
        perception.reset()
        scene = perception.process(_at(world, x).frame_set(1, 0.0)).scene
        assert scene is not None
        return max(
            (
                f.coverage
                for f in scene.spatial
                if f.label == "floor"
                and f.camera != "front"
                and robot_direction(f.camera, f.side) == f.camera
            ),
            default=0.0,
        )

    straight = [side_floor(x) for x in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)]
    branch = [side_floor(x) for x in (13.5, 14.0, 14.5)]
    perception.close()
    if from_rig:
        assert max(straight) < 0.05, straight  # below matcher.min_coverage: no phantom junction
        assert min(branch) >= 0.1, branch
    else:
        assert max(straight) >= 0.05, straight  # the baseline: a phantom opening on a plain wall


class _Collector:
    def __init__(self, kind: type) -> None:
        self.kind, self.items, self.cond = kind, [], threading.Condition()

    def __call__(self, sample) -> None:
        with self.cond:
            self.items.append(decode(sample.payload.to_bytes(), self.kind))
            self.cond.notify_all()

    def wait(self, seq: int, timeout: float):
        deadline = time.monotonic() + timeout
        with self.cond:
            while not any(m.seq == seq for m in self.items):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return None
                self.cond.wait(remaining)
            return next(m for m in self.items if m.seq == seq)


@pytest.mark.integration
def test_simulator_frames_in_scene_descriptions_out(world, router: Router, tmp_path: Path) -> None:
    config = router.write_config(tmp_path / "p.yaml", {"perception": {"ocr": "none"}})
    proc = spawn_service("perception", config, log_path=tmp_path / "perception.log")
    session = router.client()
    gates, scenes = _Collector(GateScore), _Collector(SceneDescription)
    subs = [
        session.declare_subscriber(router.keys.gate, gates),
        session.declare_subscriber(router.keys.scene, scenes),
    ]
    try:
        router.wait_alive("perception", timeout=30.0)
        results = []
        for seq, x in enumerate((11.0, 11.0, 13.0)):
            frames = _at(world, x).frame_set(seq, float(seq))
            gate = None
            for _ in range(10):  # latest wins: resend until this one is answered
                session.put(router.keys.frames, encode(frames))
                gate = gates.wait(seq, 3.0)
                if gate is not None:
                    break
            assert gate is not None, (tmp_path / "perception.log").read_text()
            results.append(gate.is_key)
        assert results == [True, False, True]
        scene = scenes.wait(2, 10.0)
        assert scene is not None and scene.seq == 2
        assert "A floor is on the left side, immediate." in scene.sentences()
        assert scenes.wait(1, 0.5) is None  # no scene for the repeated, non-key frame set
    finally:
        for sub in subs:
            sub.undeclare()
        session.close()
        code = stop_process(proc)
    assert code == 0
