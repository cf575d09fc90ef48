"""Key Frame Compare on corridors with known geometry: when does a frame set become key?"""

from __future__ import annotations

import time

import numpy as np
import pytest

from iros.perception.encoders import PatchDescriptorEncoder
from iros.perception.kfc import compare, patch_similarity, pooled_similarity
from iros.perception.ocr import NoOcr
from iros.perception.pipeline import Perception
from iros.perception.segmentation import SimLabelSegmenter
from iros.shared.config.perception import PerceptionSettings

from .corridor_scenes import frame_set, junction, render, straight_corridor

pytestmark = pytest.mark.unit

ENCODER = PatchDescriptorEncoder()


def _perception(**overrides: object) -> Perception:
    settings = PerceptionSettings(ocr="none", **overrides)
    return Perception(ENCODER, SimLabelSegmenter(), NoOcr(), settings, time.perf_counter)


def _encode(plan, x: float, yaw: float, seed: int = 0):
    return ENCODER.encode([render(plan, x, 0.0, yaw, seed=seed).rgb])[0]


def test_identical_frame_sets_are_never_key_after_the_first() -> None:
    perception = _perception()
    frames = frame_set(straight_corridor(), 2.0, seq=0)
    results = [perception.process(frames.model_copy(update={"seq": i})) for i in range(5)]
    assert [r.gate.is_key for r in results] == [True, False, False, False, False]
    assert all(r.gate.combined == pytest.approx(1.0, abs=1e-5) for r in results[1:])
    assert results[0].scene is not None and all(r.scene is None for r in results[1:])
    perception.close()


def test_a_small_step_down_a_straight_corridor_is_not_key() -> None:
    perception = _perception()
    plan = straight_corridor()
    first = perception.process(frame_set(plan, 2.0, seq=0))
    step = perception.process(frame_set(plan, 2.25, seq=1))
    assert first.gate.is_key
    assert not step.gate.is_key, step.gate
    assert step.gate.combined >= 0.45
    perception.close()


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_junction_where_the_corridor_was_is_key_and_the_pooled_baseline_misses_it(side: str) -> None:
    # Same pose, same doors: the only difference is the branch opening beside the robot.
    at = 10.0
    corridor = straight_corridor()
    branch = junction(at=at, left=side == "left", right=side == "right")
    patch = _perception()
    pooled = _perception(kfc_method="pooled")
    for p in (patch, pooled):
        assert p.process(frame_set(corridor, at, seq=0)).gate.is_key
    patch_gate = patch.process(frame_set(branch, at, seq=1)).gate
    pooled_gate = pooled.process(frame_set(branch, at, seq=1)).gate
    assert patch_gate.is_key and patch_gate.combined < 0.45, patch_gate
    assert min(patch_gate.per_camera, key=patch_gate.per_camera.get) == side  # the branch's camera
    assert not pooled_gate.is_key and pooled_gate.combined > 0.9, pooled_gate
    patch.close()
    pooled.close()


def test_approaching_a_junction_drops_the_patch_similarity_far_more_than_the_pooled_one() -> None:
    corridor, branch = straight_corridor(), junction(at=10.0)
    drops_patch, drops_pooled = [], []
    for x in (8.5, 9.0, 9.5, 10.0):
        a, b = _encode(corridor, x, 60.0), _encode(branch, x, 60.0)
        drops_patch.append(1.0 - patch_similarity(b, a))
        drops_pooled.append(1.0 - pooled_similarity(b, a))
    assert np.mean(drops_patch) > 5 * np.mean(drops_pooled)
    assert drops_patch[-1] > 0.55  # at the branch: below the paper's 45 %


def test_a_camera_missing_from_both_sides_is_not_compared_and_none_in_common_is_key() -> None:
    e = _encode(straight_corridor(), 0.0, 0.0)
    result = compare({"front": e}, {"front": e, "left": e}, threshold=0.45)
    assert result.per_camera == {"front": pytest.approx(1.0, abs=1e-5)} and not result.is_key
    assert compare({"right": e}, {"front": e}, threshold=0.45).is_key
    assert compare({"front": e}, None, threshold=0.45).is_key


def test_encoders_with_different_grids_are_refused_with_a_reason() -> None:
    a = PatchDescriptorEncoder(grid=14).encode([np.zeros((64, 64, 3), np.uint8)])[0]
    b = PatchDescriptorEncoder(grid=7).encode([np.zeros((64, 64, 3), np.uint8)])[0]
    with pytest.raises(ValueError, match="patch grids differ"):
        patch_similarity(a, b)


def test_the_cameras_compared_in_one_pass_score_as_each_alone() -> None:
    from iros.perception.kfc import patch_similarities

    scenes = [(straight_corridor(), 2.0, 0.0), (junction(at=6.0), 5.0, 60.0), (junction(at=6.0), 5.4, -60.0)]
    current = [_encode(plan, x, yaw) for plan, x, yaw in scenes]
    key = [_encode(plan, x - 0.3, yaw, seed=1) for plan, x, yaw in scenes]
    for tolerance in (0, 1, 2):
        batched = patch_similarities(current, key, shift_tolerance=tolerance)
        alone = [patch_similarity(a, b, shift_tolerance=tolerance) for a, b in zip(current, key, strict=True)]
        np.testing.assert_allclose(batched, alone, atol=1e-6)
        assert len(set(np.round(batched, 4))) == 3  # three different scores, not one broadcast
    # Cameras on different grids (an encoder change) are still scored, each on its own grid.
    coarse = PatchDescriptorEncoder(grid=7).encode([render(straight_corridor(), 2.0, 0.0, 0.0).rgb])[0]
    mixed = patch_similarities([current[0], coarse], [key[0], coarse])
    assert mixed[1] == pytest.approx(1.0, abs=1e-6) and mixed[0] < 1.0
    with pytest.raises(ValueError, match="patch grids differ"):
        patch_similarities([current[0]], [coarse])
