"""Key Frame Compare (paper §4.1.1): is this frame set a new state worth deciding on?

The paper's structurally aware variant compares the patch grids cell by cell (mean cosine
of corresponding patches), so a corridor opening into a junction changes the cells where
the side wall was, even when the pooled, global embedding barely moves. The pooled variant
is kept as the baseline it is compared against. A frame set is key when its similarity to
the last key frame falls below the threshold; the combined score is the per-camera minimum
by default, so a branch seen by one side camera alone is enough.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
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
    return float(patch_similarities([current], [key], centre=centre, shift_tolerance=shift_tolerance)[0])


def patch_similarities(
    current: Sequence[Encoding], key: Sequence[Encoding], *, centre: bool = True, shift_tolerance: int = 1
) -> np.ndarray:
    """:func:`patch_similarity` of each pair, all pairs (the cameras) in one vectorised pass."""
    for a_enc, b_enc in zip(current, key, strict=True):
        if a_enc.patches.shape != b_enc.patches.shape or a_enc.grid != b_enc.grid:
            raise ValueError(
                f"patch grids differ: {a_enc.patches.shape} vs {b_enc.patches.shape}; "
                "the encoder changed between key frames"
            )
    if not current:
        return np.zeros(0)
    grids = {e.grid for e in current}
    if len(grids) > 1:  # cameras on different encoders: one pass per grid
        return np.array(
            [
                patch_similarity(a, b, centre=centre, shift_tolerance=shift_tolerance)
                for a, b in zip(current, key, strict=True)
            ]
        )
    a = np.stack([e.patches for e in current])  # [n, P, D]
    b = np.stack([e.patches for e in key])
    if centre:
        mean = (a.sum(axis=1, keepdims=True) + b.sum(axis=1, keepdims=True)) * (0.5 / a.shape[1])
        a, b = a - mean, b - mean
    # Unit rows (sum of squares by einsum: np.linalg.norm costs more than the rest here).
    a = a / np.maximum(np.sqrt(np.einsum("npd,npd->np", a, a)), 1e-6)[..., None]
    b = b / np.maximum(np.sqrt(np.einsum("npd,npd->np", b, b)), 1e-6)[..., None]
    n = len(current)
    rows, cols = current[0].grid
    a = a.reshape(n, rows, cols, -1)
    t = max(0, shift_tolerance)
    padded = np.zeros((n, rows + 2 * t, cols + 2 * t, a.shape[-1]), a.dtype)
    padded[:, t : t + rows, t : t + cols] = b.reshape(n, rows, cols, -1)
    # Every shift at once: [shifts, n, rows, cols] dot products; a shift that leaves the grid
    # is no match (-inf), and the zero shift is always inside, so every cell has a best.
    shifted = np.stack([padded[:, t + dy : t + dy + rows, t + dx : t + dx + cols] for dy, dx in _shifts(t)])
    dots = np.einsum("nijd,snijd->snij", a, shifted)
    best = np.where(_inside(rows, cols, t)[:, None], dots, -np.inf).max(axis=0)
    return np.clip(best.mean(axis=(1, 2)), -1.0, 1.0)


def _shifts(t: int) -> list[tuple[int, int]]:
    """The (dy, dx) cell offsets a patch may match within ``t`` cells, row by row."""
    return [(dy, dx) for dy in range(-t, t + 1) for dx in range(-t, t + 1)]


@functools.lru_cache(maxsize=16)
def _inside(rows: int, cols: int, t: int) -> np.ndarray:
    """[shifts, rows, cols]: cells whose neighbour at each shift lies inside the grid."""
    r, c = np.arange(rows)[:, None], np.arange(cols)[None, :]
    return np.stack(
        [(r + dy >= 0) & (r + dy < rows) & (c + dx >= 0) & (c + dx < cols) for dy, dx in _shifts(t)]
    )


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

    common = [name for name in current if name in key]
    if method == "pooled":
        scores = [pooled_similarity(current[name], key[name]) for name in common]
    else:
        scores = patch_similarities(
            [current[name] for name in common],
            [key[name] for name in common],
            centre=centre,
            shift_tolerance=shift_tolerance,
        ).tolist()
    per_camera = dict(zip(common, (float(v) for v in scores), strict=True))
    if not per_camera:
        return KfcResult({}, 0.0, True, "no camera in common with the last key frame")
    values = list(per_camera.values())
    combined = min(values) if combine == "min" else float(np.mean(values))
    is_key = combined < threshold
    reason = f"similarity {combined:.3f} {'<' if is_key else '>='} threshold {threshold:.3f}"
    return KfcResult(per_camera, float(combined), is_key, reason)
