"""Key Frame Compare (paper §4.1.1): is this frame set a new state worth deciding on?

The paper's structurally aware variant compares the patch grids cell by cell (mean cosine
of corresponding patches), so a corridor opening into a junction changes the cells where
the side wall was, even when the pooled, global embedding barely moves. The pooled variant
is kept as the baseline it is compared against. A frame set is key when its similarity to
the last key frame falls below the threshold; the combined score is the per-camera minimum
by default, so a branch seen by one side camera alone is enough.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from iros.perception.encoders import Encoding
from iros.shared.messages import CameraName

KfcMethod = Literal["patch", "pooled"]
Combine = Literal["min", "mean"]


def patch_similarity(
    current: Encoding, key: Encoding, *, centre: bool = True, shift_tolerance: int = 1
) -> float:
    """Mean over patches of the cosine between corresponding patches, in [-1, 1].

    ``centre`` subtracts the mean patch of both frames first: what every patch shares
    (SigLIP's common direction, the descriptor's bare-wall mass) says nothing about layout.
    ``shift_tolerance`` lets a patch match its best neighbour within that many cells, so
    a door sliding past by a cell as the robot drives is not a new state; a branch that
    replaces a wall is.
    """
    if current.patches.shape != key.patches.shape or current.grid != key.grid:
        raise ValueError(
            f"patch grids differ: {current.patches.shape} vs {key.patches.shape}; "
            "the encoder changed between key frames"
        )
    a, b = current.patches, key.patches
    if centre:
        mean = (a.mean(axis=0) + b.mean(axis=0)) / 2.0
        a, b = a - mean, b - mean
    a = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-6)
    b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-6)
    rows, cols = current.grid
    a = a.reshape(rows, cols, -1)
    b = b.reshape(rows, cols, -1)
    t = max(0, shift_tolerance)
    padded = np.pad(b, ((t, t), (t, t), (0, 0)))
    best = np.full((rows, cols), -1.0, np.float32)
    for dy in range(-t, t + 1):
        for dx in range(-t, t + 1):
            shifted = padded[t + dy : t + dy + rows, t + dx : t + dx + cols]
            valid = _inside(rows, cols, dy, dx)
            best = np.where(valid, np.maximum(best, np.einsum("ijd,ijd->ij", a, shifted)), best)
    return float(np.clip(best.mean(), -1.0, 1.0))


def _inside(rows: int, cols: int, dy: int, dx: int) -> np.ndarray:
    """Cells whose neighbour at (dy, dx) lies inside the grid (padding is no match)."""
    r = np.arange(rows)[:, None] + dy
    c = np.arange(cols)[None, :] + dx
    return (r >= 0) & (r < rows) & (c >= 0) & (c < cols)


def pooled_similarity(current: Encoding, key: Encoding) -> float:
    """Cosine similarity of the pooled embeddings, in [-1, 1] (the semantic baseline)."""
    return float(np.clip(current.pooled @ key.pooled, -1.0, 1.0))


@dataclass(frozen=True)
class KfcResult:
    per_camera: dict[CameraName, float]
    combined: float
    is_key: bool
    reason: str


def compare(
    current: Mapping[CameraName, Encoding],
    key: Mapping[CameraName, Encoding] | None,
    *,
    threshold: float,
    method: KfcMethod = "patch",
    combine: Combine = "min",
    centre: bool = True,
    shift_tolerance: int = 1,
) -> KfcResult:
    """Score ``current`` against the last key frame; no key frame yet means key.

    Only cameras present in both are compared, so a camera that drops out for one frame
    set neither triggers nor hides a key frame; none in common means key (a new view).
    """
    if key is None:
        return KfcResult({}, 0.0, True, "first frame set")

    def score(a: Encoding, b: Encoding) -> float:
        if method == "pooled":
            return pooled_similarity(a, b)
        return patch_similarity(a, b, centre=centre, shift_tolerance=shift_tolerance)

    per_camera = {name: score(enc, key[name]) for name, enc in current.items() if name in key}
    if not per_camera:
        return KfcResult({}, 0.0, True, "no camera in common with the last key frame")
    values = list(per_camera.values())
    combined = min(values) if combine == "min" else float(np.mean(values))
    is_key = combined < threshold
    reason = f"similarity {combined:.3f} {'<' if is_key else '>='} threshold {threshold:.3f}"
    return KfcResult(per_camera, float(combined), is_key, reason)
