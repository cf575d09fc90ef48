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

    @property
    def dim(self) -> int:
        return self.orientation_bins + 1 + self.intensity_bins + self.hue_bins + 1

    def encode(self, images: Sequence[np.ndarray]) -> list[Encoding]:
        return [self._encode_one(image) for image in images]

    def goal_similarity(self, encodings: Sequence[Encoding], text: str) -> float | None:
        return None  # a classical descriptor has no text tower; arrival then relies on OCR

    def _cells(self, channel: np.ndarray) -> np.ndarray:
        """[size, size, K] -> [grid, grid, cell*cell, K] view per cell."""
        g, c = self.grid, self.size // self.grid
        k = channel.shape[-1]
        return channel.reshape(g, c, g, c, k).transpose(0, 2, 1, 3, 4).reshape(g, g, c * c, k)

    def _encode_one(self, rgb: np.ndarray) -> Encoding:
        small = cv2.resize(rgb, (self.size, self.size), interpolation=cv2.INTER_AREA)
        gray = cv2.cvtColor(small, cv2.COLOR_RGB2GRAY).astype(np.float32)
        gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3) / 4.0
        gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3) / 4.0
        magnitude = np.hypot(gx, gy)
        angle = np.mod(np.arctan2(gy, gx), np.pi)  # unsigned: an edge is an edge both ways
        # Soft (linear) orientation binning so a slightly rotated edge stays in its bins.
        pos = angle / np.pi * self.orientation_bins - 0.5
        low = np.floor(pos).astype(np.int64)
        frac = (pos - low).astype(np.float32)
        bins = np.arange(self.orientation_bins)
        orient = (magnitude * (1 - frac))[..., None] * ((low % self.orientation_bins)[..., None] == bins)
        orient += (magnitude * frac)[..., None] * (((low + 1) % self.orientation_bins)[..., None] == bins)
        cell_orient = self._cells(orient).sum(axis=2)  # [g, g, bins]
        cell_pixels = (self.size // self.grid) ** 2
        flat = np.full((self.grid, self.grid, 1), self.flat_gradient * cell_pixels, np.float32)
        structure = np.concatenate([cell_orient, flat], axis=-1)

        # Soft intensity histogram (Gaussian kernel over bin centres): robust to small
        # exposure changes, still separating a dark opening from a bright wall.
        centres = (np.arange(self.intensity_bins) + 0.5) / self.intensity_bins * 255.0
        width = 255.0 / self.intensity_bins
        intensity = np.exp(-0.5 * ((gray[..., None] - centres) / (0.6 * width)) ** 2)
        hsv = cv2.cvtColor(small, cv2.COLOR_RGB2HSV_FULL).astype(np.float32)
        hue, sat = hsv[..., 0] / 256.0 * self.hue_bins, hsv[..., 1] / 255.0
        hue_bin = np.floor(hue).astype(np.int64) % self.hue_bins
        hue_hist = np.concatenate(
            [sat[..., None] * (hue_bin[..., None] == np.arange(self.hue_bins)), (1.0 - sat)[..., None]],
            axis=-1,
        ).astype(np.float32)  # the last bin collects grey pixels, which have no hue
        colour = np.concatenate(
            [self._cells(intensity).sum(axis=2), self._cells(hue_hist).sum(axis=2)], axis=-1
        )

        def hellinger(h: np.ndarray) -> np.ndarray:
            return np.sqrt(h / np.maximum(h.sum(axis=-1, keepdims=True), 1e-12))

        ws = np.sqrt(self.structure_weight)
        wc = np.sqrt(1.0 - self.structure_weight)
        # Colour: intensity and hue halves weigh equally inside the colour part.
        colour_vec = np.concatenate(
            [
                hellinger(colour[..., : self.intensity_bins]),
                hellinger(colour[..., self.intensity_bins :]),
            ],
            axis=-1,
        ) / np.sqrt(2.0)
        desc = np.concatenate([ws * hellinger(structure), wc * colour_vec], axis=-1)
        patches = _unit_rows(desc.reshape(self.grid * self.grid, -1))
        pooled = _unit_rows(patches.mean(axis=0))
        return Encoding(patches=patches, pooled=pooled, grid=(self.grid, self.grid))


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
