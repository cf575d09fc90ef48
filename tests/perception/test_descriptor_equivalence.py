"""The vectorised PatchDescriptorEncoder gives the same descriptor as the per-pixel original.

``_reference_encode`` is the implementation it replaced (one image at a time, one-hot
[size, size, K] temporaries: the descriptor's definition, pixel by pixel; its resize and
64-level grey quantisation are the encoder's ``shrink`` and ``intensity_weights``); the fast
one builds the same cell histograms with bincounts and lookup tables, so the two differ by
float summation order only.
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np
import pytest

from iros.perception.encoders import Encoding, PatchDescriptorEncoder, _unit_rows, intensity_weights, shrink
from iros.perception.ocr import NoOcr
from iros.perception.pipeline import Perception
from iros.perception.segmentation import SimLabelSegmenter
from iros.shared.config.perception import PerceptionSettings
from iros.shared.messages import FrameSet

from .corridor_scenes import junction, render, straight_corridor


def _cells(enc: PatchDescriptorEncoder, channel: np.ndarray) -> np.ndarray:
    g, c = enc.grid, enc.size // enc.grid
    k = channel.shape[-1]
    return channel.reshape(g, c, g, c, k).transpose(0, 2, 1, 3, 4).reshape(g, g, c * c, k)


def _reference_encode(enc: PatchDescriptorEncoder, rgb: np.ndarray) -> Encoding:
    """The original per-image implementation, unchanged."""
    small = shrink(rgb, enc.size)
    grey_u8 = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY)
    gray = grey_u8.astype(np.float32)
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3) / 4.0
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3) / 4.0
    magnitude = np.hypot(gx, gy)
    angle = np.mod(np.arctan2(gy, gx), np.pi)
    pos = angle / np.pi * enc.orientation_bins - 0.5
    low = np.floor(pos).astype(np.int64)
    frac = (pos - low).astype(np.float32)
    bins = np.arange(enc.orientation_bins)
    orient = (magnitude * (1 - frac))[..., None] * ((low % enc.orientation_bins)[..., None] == bins)
    orient += (magnitude * frac)[..., None] * (((low + 1) % enc.orientation_bins)[..., None] == bins)
    cell_orient = _cells(enc, orient).sum(axis=2)
    cell_pixels = (enc.size // enc.grid) ** 2
    flat = np.full((enc.grid, enc.grid, 1), enc.flat_gradient * cell_pixels, np.float32)
    structure = np.concatenate([cell_orient, flat], axis=-1)
    intensity = intensity_weights(grey_u8 >> 2, enc.intensity_bins)  # per pixel, 64 grey levels
    hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
    hue, sat = hsv[..., 0] / 256.0 * enc.hue_bins, hsv[..., 1] / 255.0
    hue_bin = np.floor(hue).astype(np.int64) % enc.hue_bins
    hue_hist = np.concatenate(
        [sat[..., None] * (hue_bin[..., None] == np.arange(enc.hue_bins)), (1.0 - sat)[..., None]],
        axis=-1,
    ).astype(np.float32)
    colour = np.concatenate([_cells(enc, intensity).sum(axis=2), _cells(enc, hue_hist).sum(axis=2)], axis=-1)

    def hellinger(h: np.ndarray) -> np.ndarray:
        return np.sqrt(h / np.maximum(h.sum(axis=-1, keepdims=True), 1e-12))

    ws = np.sqrt(enc.structure_weight)
    wc = np.sqrt(1.0 - enc.structure_weight)
    colour_vec = np.concatenate(
        [hellinger(colour[..., : enc.intensity_bins]), hellinger(colour[..., enc.intensity_bins :])], axis=-1
    ) / np.sqrt(2.0)
    desc = np.concatenate([ws * hellinger(structure), wc * colour_vec], axis=-1)
    patches = _unit_rows(desc.reshape(enc.grid * enc.grid, -1))
    pooled = _unit_rows(patches.mean(axis=0))
    return Encoding(patches=patches, pooled=pooled, grid=(enc.grid, enc.grid))


class _ReferenceEncoder(PatchDescriptorEncoder):
    def encode(self, images):  # type: ignore[no-untyped-def]
        return [_reference_encode(self, i) for i in images]


def _assert_same(fast: list[Encoding], ref: list[Encoding]) -> None:
    assert len(fast) == len(ref)
    for f, r in zip(fast, ref, strict=True):
        assert f.grid == r.grid and f.patches.shape == r.patches.shape
        assert f.patches.dtype == np.float32 and f.pooled.dtype == np.float32
        np.testing.assert_allclose(f.patches, r.patches, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(f.pooled, r.pooled, rtol=1e-5, atol=1e-6)


def _rendered_images() -> list[np.ndarray]:
    images = [
        render(junction(), x, 0.0, yaw, width=640, height=480).rgb
        for x, yaw in ((2.0, 0.0), (9.0, 8.0), (12.0, -5.0))
    ]
    images.append(render(straight_corridor(), 4.0, 0.2, 3.0).rgb)
    rng = np.random.default_rng(0)
    images.append(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8))  # every level and angle
    images.append(np.full((240, 320, 3), 128, np.uint8))  # flat: all mass in the flat/grey bins
    return images


@pytest.mark.unit
@pytest.mark.parametrize("grid", [14, 7, 16])
def test_the_batched_encoder_matches_the_per_pixel_original(grid: int) -> None:
    enc = PatchDescriptorEncoder(grid=grid, size=grid * 6)
    images = _rendered_images()
    _assert_same(enc.encode(images), [_reference_encode(enc, i) for i in images])
    _assert_same(enc.encode(images[:1]), [_reference_encode(enc, images[0])])  # cached index, other n
    assert enc.encode([]) == []


@pytest.mark.unit
def test_the_batched_encoder_matches_on_simulator_frames_at_both_resolutions() -> None:
    pytest.importorskip("iros.camera.sim.world")
    from iros.shared.images import decode_jpeg

    for width, height in ((640, 480), (320, 240)):
        for frames in _corridor_frames(12, width, height)[::4]:
            images = [decode_jpeg(c.data) for c in frames.cameras]
            enc = PatchDescriptorEncoder()
            _assert_same(enc.encode(images), [_reference_encode(enc, i) for i in images])


def _corridor_frames(n: int, width: int, height: int) -> list[FrameSet]:
    from iros.camera.sim.building import make_building
    from iros.camera.sim.world import CameraRig, Pose, SimWorld

    building = make_building("tiny")
    world = SimWorld(building, building.start_pose, CameraRig.default(width, height))
    start = building.start_pose
    out = []
    for i in range(n):  # the KFC benchmark's drive: 5 cm a frame, then on into the junction
        d = 0.05 * i if i < n // 2 else 0.05 * (n // 2) + 0.6 * (i - n // 2)
        pose = Pose(start.x + math.cos(start.yaw) * d, start.y + math.sin(start.yaw) * d, start.yaw)
        world.teleport(pose)
        out.append(world.frame_set(i, i / 30.0))
    return out


@pytest.mark.unit
def test_kfc_keys_and_scores_on_a_simulator_drive_are_unchanged() -> None:
    pytest.importorskip("iros.camera.sim.world")
    settings = PerceptionSettings(ocr="none", kfc_max_interval_s=0.0)
    frames = _corridor_frames(40, 640, 480)
    runs = []
    for enc in (PatchDescriptorEncoder(), _ReferenceEncoder()):
        p = Perception(enc, SimLabelSegmenter(), NoOcr(), settings, time.perf_counter)
        runs.append([p.process(f).gate for f in frames])
        p.close()
    fast, ref = runs
    assert [g.is_key for g in fast] == [g.is_key for g in ref]
    assert sum(g.is_key for g in ref) >= 2  # the drive does cross key frames
    np.testing.assert_allclose([g.combined for g in fast], [g.combined for g in ref], atol=1e-5)
