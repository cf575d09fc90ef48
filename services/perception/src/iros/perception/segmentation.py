"""Semantic segmentation to ADE20K ids (iros.shared.ade20k), one HxW uint8 mask per camera.

- :class:`SimLabelSegmenter`: the simulator's ground-truth label image carried in
  ``CameraImage.labels`` (offline default for simulated frames; real cameras never set it).
- :class:`SegformerSegmenter`: SegFormer (b0, ADE20K) through transformers, all cameras in
  one forward pass, logits upsampled to each image's size.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from iros.shared.config.base import ModelRef
from iros.shared.messages import CameraImage
from iros.shared.models import ModelNotFound, resolve_model_dir, torch_device, torch_dtype


class SegmentationUnavailable(ValueError):
    """A camera image this backend cannot segment (e.g. sim labels on a real camera)."""


class Segmenter(Protocol):
    name: str

    def segment(
        self, images: Sequence[np.ndarray], cameras: Sequence[CameraImage]
    ) -> list[np.ndarray | None]:
        """Masks for each image (None where this backend has nothing for that camera)."""
        ...


class SimLabelSegmenter:
    name = "sim_labels"

    def segment(
        self, images: Sequence[np.ndarray], cameras: Sequence[CameraImage]
    ) -> list[np.ndarray | None]:
        out: list[np.ndarray | None] = []
        for image, camera in zip(images, cameras, strict=True):
            if camera.labels is None:
                out.append(None)
                continue
            labels = camera.labels.to_numpy()
            if labels.shape != image.shape[:2]:
                out.append(None)
                continue
            out.append(np.ascontiguousarray(labels, dtype=np.uint8))
        return out


class SegformerSegmenter:
    name = "segformer"

    def __init__(self, model: Any, processor: Any, device: str, dtype: Any) -> None:
        self.model = model
        self.processor = processor
        self.device = device
        self.dtype = dtype

    @classmethod
    def load(cls, ref: ModelRef, what: str = "perception.segmentation_model") -> SegformerSegmenter:
        from transformers import AutoImageProcessor, SegformerForSemanticSegmentation

        directory = resolve_model_dir(ref, what)
        device, dtype = torch_device(ref), torch_dtype(ref)
        try:
            processor = AutoImageProcessor.from_pretrained(directory, local_files_only=True)
            model = SegformerForSemanticSegmentation.from_pretrained(
                directory, local_files_only=True, dtype=dtype
            )
        except (OSError, ValueError) as exc:
            raise ModelNotFound(f"{what}: {directory} is not a SegFormer model directory ({exc})") from None
        if model.config.num_labels > 256:
            raise ModelNotFound(f"{what}: {model.config.num_labels} labels do not fit uint8 ADE20K ids")
        model.eval().to(device)
        return cls(model, processor, device, dtype)

    def segment(
        self, images: Sequence[np.ndarray], cameras: Sequence[CameraImage]
    ) -> list[np.ndarray | None]:
        import torch

        if not images:
            return []
        inputs = self.processor(images=list(images), return_tensors="pt")
        pixels = inputs["pixel_values"].to(self.device, self.dtype)
        with torch.inference_mode():
            logits = self.model(pixel_values=pixels).logits.float()  # [B, C, H/4, W/4]
        out: list[np.ndarray | None] = []
        for i, image in enumerate(images):
            up = torch.nn.functional.interpolate(
                logits[i : i + 1], size=image.shape[:2], mode="bilinear", align_corners=False
            )
            out.append(up.argmax(dim=1)[0].to(torch.uint8).cpu().numpy())
        return out


def load_segmenter(kind: str, ref: ModelRef) -> Segmenter:
    if kind == "sim_labels":
        return SimLabelSegmenter()
    if kind == "segformer":
        return SegformerSegmenter.load(ref)
    raise ValueError(f"perception.segmentation {kind!r}: use sim_labels or segformer")
