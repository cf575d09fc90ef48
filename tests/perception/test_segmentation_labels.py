"""SegFormer's masks at image size: argmax-then-enlarge equals upsample-then-argmax off boundaries."""

from __future__ import annotations

import numpy as np
import pytest

from iros.perception.segmentation import labels_at_size

pytestmark = pytest.mark.unit

torch = pytest.importorskip("torch")


def _blocks(rng: np.random.Generator, classes: int, h: int, w: int, block: int) -> torch.Tensor:
    """[classes, h, w] logits: one random winning class per block x block tile, noisy runners-up."""
    winners = rng.integers(0, classes, (h // block + 1, w // block + 1))
    win = np.kron(winners, np.ones((block, block), np.int64))[:h, :w]
    logits = rng.normal(0.0, 1.0, (classes, h, w)).astype(np.float32)
    np.put_along_axis(logits, win[None], 6.0, axis=0)
    return torch.from_numpy(logits), win


def _near_boundary(win: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """[H, W] pixels whose low-res source (+-1 pixel) touches another class."""
    h, w = win.shape
    ys = np.clip(((np.arange(size[0]) + 0.5) * h / size[0]).astype(int), 0, h - 1)
    xs = np.clip(((np.arange(size[1]) + 0.5) * w / size[1]).astype(int), 0, w - 1)
    padded = np.pad(win, 1, mode="edge")
    mixed = np.zeros_like(win, bool)
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            mixed |= padded[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w] != win
    return mixed[ys][:, xs]


@pytest.mark.parametrize("size", [(64, 64), (240, 320), (480, 640), (61, 83)])
def test_the_two_upsamplings_agree_away_from_class_boundaries(size: tuple[int, int]) -> None:
    rng = np.random.default_rng(sum(size))
    logits, win = _blocks(rng, classes=150, h=16, w=16, block=4)
    fast = labels_at_size(logits, size, "labels")
    slow = labels_at_size(logits, size, "logits")
    assert fast.shape == slow.shape == size and fast.dtype == slow.dtype == np.uint8
    inside = ~_near_boundary(win, size)
    assert inside.mean() > 0.2  # the check covers a real share of the image
    np.testing.assert_array_equal(fast[inside], slow[inside])
    assert (fast == slow).mean() > 0.85
    # Every label of the fast mask is the winner where its pixel came from (+-1 low-res pixel
    # for rounding at exact block edges): nothing is invented.
    ys = ((np.arange(size[0]) + 0.5) * 16 / size[0]).astype(int)
    xs = ((np.arange(size[1]) + 0.5) * 16 / size[1]).astype(int)
    near = [
        win[np.clip(ys + dy, 0, 15)][:, np.clip(xs + dx, 0, 15)] for dy in (-1, 0, 1) for dx in (-1, 0, 1)
    ]
    assert (np.stack(near) == fast).any(axis=0).all()
    assert (fast == win[ys][:, xs]).mean() > 0.97


def test_an_unknown_upsampling_is_refused_by_the_settings() -> None:
    from pydantic import ValidationError

    from iros.shared.config.perception import PerceptionSettings

    with pytest.raises(ValidationError, match="segmentation_upsample"):
        PerceptionSettings(segmentation_upsample="bicubic")
