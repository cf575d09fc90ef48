"""The rule-based reasoner on the simulator: render -> System One (perception) -> rules,
scored against the simulator's ground-truth label (which the reasoner never sees).

Building "tiny": S(0,0) -> J(14,0) -> E(24,0) with a branch J -> N(14,11); rooms 301-307;
a directional sign for every approach to J. The rules have no trip memory, so poses where
the goal lies behind (truth TurnBack) are left out: no text in view says so.
"""

from __future__ import annotations

import math
import time

import pytest

sim_world = pytest.importorskip("iros.camera.sim.world")
sim_building = pytest.importorskip("iros.camera.sim.building")
sim_truth = pytest.importorskip("iros.camera.sim.truth")
pytest.importorskip("iros.perception.pipeline")
pytest.importorskip("rapidocr_onnxruntime")

from iros.perception.encoders import PatchDescriptorEncoder  # noqa: E402
from iros.perception.ocr import RapidOcrReader  # noqa: E402
from iros.perception.pipeline import Perception  # noqa: E402
from iros.perception.segmentation import SimLabelSegmenter  # noqa: E402
from iros.reasoner import rules  # noqa: E402
from iros.shared.config.perception import PerceptionSettings  # noqa: E402
from iros.shared.messages import ActionKind, Goal  # noqa: E402

pytestmark = pytest.mark.unit

POSES = [  # (x, y, yaw_deg) down the branch N -> J: signs read before the junction, then in it
    (14.0, 4.0, -90.0),
    (14.0, 1.0, -90.0),
]


def test_rules_follow_the_signs_through_the_simulated_junction() -> None:
    building = sim_building.make_building("tiny")
    world = sim_world.SimWorld(building, building.start_pose, sim_world.CameraRig.default())
    settings = PerceptionSettings(ocr="rapidocr")
    ocr = RapidOcrReader(settings.ocr_min_confidence)
    checked: list[tuple[tuple[float, float, float], str, str, str]] = []
    for x, y, yaw in POSES:
        world.teleport(sim_world.Pose(x, y, math.radians(yaw)))
        perception = Perception(
            PatchDescriptorEncoder(), SimLabelSegmenter(), ocr, settings, time.perf_counter
        )
        scene = perception.process(world.frame_set(1, 1.0)).scene  # a fresh core: always a key frame
        perception.close()
        assert scene is not None
        for room in sorted(building.rooms):
            truth = sim_truth.label(building, world.pose, room).action
            if truth.kind == ActionKind.TURN_BACK:
                continue
            chosen = rules.decide(Goal(id="g", text=f"go to room {room}"), scene).action
            checked.append(((x, y, yaw), room, str(truth), str(chosen)))
    wrong = [c for c in checked if c[2] != c[3]]
    turns = [c for c in checked if c[2].startswith(("CW", "CCW"))]
    assert len(turns) >= 4  # the junction turns are in the set, not only corridors
    assert not wrong, wrong
