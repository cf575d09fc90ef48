"""Settings of the perception service (System One's eyes, paper §4.1)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from iros.shared.config.base import Fraction, ModelRef, Settings


class PerceptionSettings(Settings):
    kfc_threshold: Fraction = Field(
        default=0.45,
        description="Key Frame Compare: a frame set is key when its similarity to the last "
        "key frame falls below this (paper: 45 %)",
    )
    kfc_method: Literal["patch", "pooled"] = Field(
        default="patch", description="patch-wise (the paper's) or pooled-embedding baseline"
    )
    encoder: Literal["patch_descriptor", "siglip"] = Field(
        default="patch_descriptor", description="offline classical descriptor, or SigLIP"
    )
    encoder_model: ModelRef = ModelRef(repo_id="google/siglip-base-patch16-224")
    segmentation: Literal["sim_labels", "segformer"] = "sim_labels"
    segmentation_model: ModelRef = ModelRef(repo_id="nvidia/segformer-b0-finetuned-ade-512-512")
    ocr: Literal["rapidocr", "doctr", "none"] = "rapidocr"
    ocr_min_confidence: Fraction = 0.5
