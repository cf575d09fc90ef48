"""Vision encoders: images -> patch-grid embeddings [P, D] + a pooled embedding [D].

Two backends behind one interface (DESIGN.md §4):

- :class:`PatchDescriptorEncoder`, the offline default: per grid cell, a Hellinger-
  normalised histogram of gradient orientations (with a "flat" bin, so textureless cells
  match each other) and a soft intensity/colour histogram. Cosine similarity between two
  such vectors is a Bhattacharyya coefficient in [0, 1]: 1 for identical cells, ~0 for
  cells with different structure.
- :class:`SiglipEncoder`: SigLIP's vision tower (``last_hidden_state`` is the patch grid,
  ``pooler_output`` the pooled embedding) and, when the directory has a text tower and a
  tokenizer, text embeddings for the goal description (arrival similarity, paper §4.1.3).

Both take a batch of images (the three cameras) in one call.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import cv2
import numpy as np

from iros.shared.config.base import ModelRef
from iros.shared.models import ModelNotFound, resolve_model_dir, torch_device, torch_dtype


@dataclass(frozen=True)
class Encoding:
    """One image's embeddings: ``patches`` [rows*cols, D] and ``pooled`` [D], each row unit-norm."""

    patches: np.ndarray
    pooled: np.ndarray
    grid: tuple[int, int]


class ImageEncoder(Protocol):
    name: str

    def encode(self, images: Sequence[np.ndarray]) -> list[Encoding]:
        """Encode HxWx3 uint8 RGB images in one batch."""
        ...

    def goal_similarity(self, encodings: Sequence[Encoding], text: str) -> float | None:
        """Vision-text similarity in [0, 1] of the best image to ``text``; None if unsupported."""
        ...


def _unit_rows(x: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    return (x / np.maximum(norm, 1e-12)).astype(np.float32)


# --------------------------------------------------------------------------- classical


class PatchDescriptorEncoder:
    """Gradient-orientation + colour histograms on a grid; no model, deterministic."""

    name = "patch_descriptor"

    def __init__(
        self,
        grid: int = 14,
        size: int = 224,
        orientation_bins: int = 8,
        intensity_bins: int = 8,
        hue_bins: int = 6,
        flat_gradient: float = 8.0,
        structure_weight: float = 0.6,
    ) -> None:
        if size % grid:
            raise ValueError(f"size {size} must be a multiple of grid {grid}")
        self.grid = grid
        self.size = size
        self.orientation_bins = orientation_bins
        self.intensity_bins = intensity_bins
        self.hue_bins = hue_bins
        # A cell whose mean gradient magnitude is below this (grey levels/pixel) counts as
        # flat: its mass goes to the flat bin, so sensor noise on a bare wall is no "edge".
        self.flat_gradient = flat_gradient
        self.structure_weight = structure_weight
        # Lookup tables and index grids, built on first use (they depend only on the settings).
        self._cell_cache: dict[tuple[int, int, int], np.ndarray] = {}
        self._intensity: np.ndarray | None = None
        self._hue: np.ndarray | None = None

    @property
    def dim(self) -> int:
        return self.orientation_bins + 1 + self.intensity_bins + self.hue_bins + 1

    def encode(self, images: Sequence[np.ndarray]) -> list[Encoding]:
        if not images:
            return []
        # All cameras in one pass: per-cell histograms are weighted bincounts over an
        # (image, cell, bin) index, not sums of per-pixel one-hot [size, size, K] arrays.
        n, g = len(images), self.grid
        smalls = [cv2.resize(i, (self.size, self.size), interpolation=cv2.INTER_AREA) for i in images]
        gray = np.stack([cv2.cvtColor(s, cv2.COLOR_RGB2GRAY) for s in smalls])
        planes = [cv2.split(cv2.cvtColor(s, cv2.COLOR_RGB2HSV_FULL)) for s in smalls]
        hue_level = np.stack([p[0] for p in planes])
        sat_level = np.stack([p[1] for p in planes])
        cells = n * g * g

        structure = self._orientation_cells(gray, n)
        # Intensity: a pixel's soft histogram depends on its grey level alone, so a cell's
        # sum is its 256-level grey histogram times a [256, bins] table.
        counts = np.bincount((self._cell_index(n, 256) + gray).ravel(), minlength=cells * 256)
        # einsum, not matmul: a BLAS call wakes OpenBLAS's threads, whose spinning on a
        # 2-core CPU slows every other step (measured: the whole encode 2x slower).
        grey_hist = counts.reshape(cells, 256).astype(np.float64)
        intensity = np.einsum("cl,lk->ck", grey_hist, self._intensity_table())
        # Hue: saturation-weighted hue bins; the last bin collects (1 - saturation), grey
        # pixels having no hue: a cell's pixel count minus its saturation sum.
        hue_bin = cv2.LUT(hue_level.reshape(-1, self.size), self._hue_table()).reshape(gray.shape)
        hue_idx = (self._cell_index(n, self.hue_bins) + hue_bin).ravel()
        hue = np.bincount(hue_idx, sat_level.ravel(), cells * self.hue_bins) / 255.0
        hue = hue.reshape(cells, self.hue_bins)
        grey = (self.size // self.grid) ** 2 - hue.sum(axis=1, keepdims=True)
        hue_hist = np.concatenate([hue, grey], axis=1)

        def hellinger(hist: np.ndarray) -> np.ndarray:
            return np.sqrt(hist / np.maximum(hist.sum(axis=-1, keepdims=True), 1e-12))

        ws = np.sqrt(self.structure_weight)
        wc = np.sqrt(1.0 - self.structure_weight)
        # Colour: intensity and hue halves weigh equally inside the colour part.
        colour = np.concatenate([hellinger(intensity), hellinger(hue_hist)], axis=-1) / np.sqrt(2.0)
        desc = np.concatenate([ws * hellinger(structure), wc * colour], axis=-1).reshape(n, g * g, -1)
        patches = _unit_rows(desc)  # [n, g*g, dim]
        pooled = _unit_rows(patches.mean(axis=1))
        return [Encoding(patches=patches[i], pooled=pooled[i], grid=(g, g)) for i in range(n)]

    def goal_similarity(self, encodings: Sequence[Encoding], text: str) -> float | None:
        return None  # a classical descriptor has no text tower; arrival then relies on OCR

    def _cell_index(self, n: int, slots: int, offset: int = 0) -> np.ndarray:
        """[n, size, size] base index of each pixel's cell, (image * g * g + cell) * slots + offset."""
        key = (n, slots, offset)
        cached = self._cell_cache.get(key)
        if cached is None:
            g, c = self.grid, self.size // self.grid
            rows = np.arange(self.size) // c
            one = (rows[:, None] * g + rows[None, :]).astype(np.intp)
            cell = one[None] + (np.arange(n, dtype=np.intp) * g * g)[:, None, None]
            cached = cell * slots + offset
            self._cell_cache[key] = cached
        return cached

    def _intensity_table(self) -> np.ndarray:
        if self._intensity is None:
            # Soft intensity histogram (Gaussian kernel over bin centres): robust to small
            # exposure changes, still separating a dark opening from a bright wall.
            centres = (np.arange(self.intensity_bins) + 0.5) / self.intensity_bins * 255.0
            width = 255.0 / self.intensity_bins
            levels = np.arange(256, dtype=np.float32)[:, None]
            self._intensity = np.exp(-0.5 * ((levels - centres) / (0.6 * width)) ** 2)
        return self._intensity

    def _hue_table(self) -> np.ndarray:
        """Hue bin of each uint8 hue level (HSV_FULL: 256 levels a turn), as a cv2.LUT table."""
        if self._hue is None:
            levels = np.arange(256, dtype=np.float32)
            hue_bin = np.floor(levels / 256.0 * self.hue_bins).astype(np.int64) % self.hue_bins
            self._hue = hue_bin.astype(np.uint8)
        return self._hue

    def _orientation_cells(self, gray: np.ndarray, n: int) -> np.ndarray:
        """[cells, orientation_bins + 1]: soft-binned gradient magnitude per cell, then the flat bin."""
        bins = self.orientation_bins
        # Sobel of integer grey levels is exact in float32; scale 1/4 is the old "/ 4.0".
        gx = np.stack([cv2.Sobel(i, cv2.CV_32F, 1, 0, ksize=3, scale=0.25) for i in gray])
        gy = np.stack([cv2.Sobel(i, cv2.CV_32F, 0, 1, ksize=3, scale=0.25) for i in gray])
        magnitude = np.stack([cv2.magnitude(x, y) for x, y in zip(gx, gy, strict=True)])
        # Unsigned angle (an edge is an edge both ways): np.mod(atan2, pi) without np.mod's
        # slow float path; same values: pi itself maps to 0, negatives gain pi.
        angle = np.arctan2(gy, gx)
        pi = np.float32(np.pi)
        angle[angle >= pi] = 0.0
        angle += (angle < 0) * pi
        # Soft (linear) orientation binning so a slightly rotated edge stays in its bins.
        pos = angle / pi * bins - 0.5  # in [-0.5, bins - 0.5)
        low_f = np.floor(pos)
        frac = pos - low_f
        # Slots -1 .. bins per cell (no modulo per pixel); the two wrap-around slots fold back.
        idx = (self._cell_index(n, bins + 2, 1) + low_f.astype(np.intp)).ravel()
        cells = n * self.grid * self.grid
        size = cells * (bins + 2)
        hist = np.bincount(idx, (magnitude * (1 - frac)).ravel(), size)
        hist += np.bincount(idx + 1, (magnitude * frac).ravel(), size)
        hist = hist.reshape(cells, bins + 2)
        orient = hist[:, 1 : bins + 1].copy()
        orient[:, bins - 1] += hist[:, 0]
        orient[:, 0] += hist[:, bins + 1]
        # A cell whose mean gradient magnitude is below flat_gradient counts as flat: the
        # flat bin holds that much mass, so sensor noise on a bare wall is no "edge".
        flat = np.full((cells, 1), self.flat_gradient * (self.size // self.grid) ** 2)
        return np.concatenate([orient, flat], axis=1)


# --------------------------------------------------------------------------- SigLIP


class SiglipEncoder:
    """SigLIP (google/siglip-base-patch16-224 layout) through transformers, loaded locally."""

    name = "siglip"

    def __init__(self, model: Any, processor: Any, tokenizer: Any | None, device: str, dtype: Any) -> None:
        self.model = model
        self.processor = processor
        self.tokenizer = tokenizer
        self.device = device
        self.dtype = dtype
        self._text_cache: dict[str, np.ndarray] = {}

    @classmethod
    def load(cls, ref: ModelRef, what: str = "perception.encoder_model") -> SiglipEncoder:
        """Load from ``ref`` (local dir or HF cache); ModelNotFound names the fix."""
        from transformers import AutoConfig, AutoImageProcessor, AutoTokenizer, SiglipModel, SiglipVisionModel

        directory = resolve_model_dir(ref, what)
        device, dtype = torch_device(ref), torch_dtype(ref)
        try:
            config = AutoConfig.from_pretrained(directory, local_files_only=True)
            processor = AutoImageProcessor.from_pretrained(directory, local_files_only=True)
        except (OSError, ValueError) as exc:
            raise ModelNotFound(f"{what}: {directory} is not a SigLIP model directory ({exc})") from None
        model_type = getattr(config, "model_type", "")
        if model_type == "siglip":
            model = SiglipModel.from_pretrained(directory, local_files_only=True, dtype=dtype)
        elif model_type == "siglip_vision_model":
            model = SiglipVisionModel.from_pretrained(directory, local_files_only=True, dtype=dtype)
        else:
            raise ModelNotFound(f"{what}: {directory} holds a {model_type!r} model, expected siglip")
        tokenizer = None
        if model_type == "siglip":
            try:
                tokenizer = AutoTokenizer.from_pretrained(directory, local_files_only=True)
            except (OSError, ValueError, ImportError):
                tokenizer = None  # no text side: goal similarity is unavailable, KFC still works
        model.eval().to(device)
        return cls(model, processor, tokenizer, device, dtype)

    def _vision(self) -> Any:
        return getattr(self.model, "vision_model", self.model)

    def encode(self, images: Sequence[np.ndarray]) -> list[Encoding]:
        import torch

        inputs = self.processor(images=list(images), return_tensors="pt")
        pixels = inputs["pixel_values"].to(self.device, self.dtype)
        with torch.inference_mode():
            out = self._vision()(pixel_values=pixels)
        hidden = out.last_hidden_state.float().cpu().numpy()  # [B, P, D], no CLS in SigLIP
        pooled = out.pooler_output.float().cpu().numpy()
        side = math.isqrt(hidden.shape[1])
        return [
            Encoding(patches=_unit_rows(hidden[i]), pooled=_unit_rows(pooled[i]), grid=(side, side))
            for i in range(hidden.shape[0])
        ]

    def _text_embedding(self, text: str) -> np.ndarray | None:
        if self.tokenizer is None or not hasattr(self.model, "text_model"):
            return None
        if text not in self._text_cache:
            import torch

            max_len = int(getattr(self.model.config.text_config, "max_position_embeddings", 64))
            tokens = self.tokenizer(
                [text], padding="max_length", truncation=True, max_length=max_len, return_tensors="pt"
            )
            with torch.inference_mode():
                out = self.model.text_model(input_ids=tokens["input_ids"].to(self.device))
            self._text_cache[text] = _unit_rows(out.pooler_output.float().cpu().numpy()[0])
        return self._text_cache[text]

    def goal_similarity(self, encodings: Sequence[Encoding], text: str) -> float | None:
        """SigLIP's own probability sigmoid(scale * cos + bias), best camera (paper: 80 %)."""
        text_vec = self._text_embedding(text)
        if text_vec is None or not encodings:
            return None
        scale = float(self.model.logit_scale.exp().item())
        bias = float(self.model.logit_bias.item())
        cos = max(float(e.pooled @ text_vec) for e in encodings)
        return float(1.0 / (1.0 + np.exp(-(scale * cos + bias))))


def load_encoder(kind: str, ref: ModelRef, *, grid: int = 14) -> ImageEncoder:
    if kind == "patch_descriptor":
        return PatchDescriptorEncoder(grid=grid)
    if kind == "siglip":
        return SiglipEncoder.load(ref)
    raise ValueError(f"perception.encoder {kind!r}: use patch_descriptor or siglip")


__all__ = [
    "Encoding",
    "ImageEncoder",
    "ModelNotFound",
    "PatchDescriptorEncoder",
    "SiglipEncoder",
    "load_encoder",
]
