"""Build the perception core from settings: the backends named there, loaded from disk.

Everything that touches model files happens here, at start-up, so a missing model stops
the service at once with :class:`ModelNotFound` (one line: the missing path and how to
fetch it) instead of failing on the first key frame.
"""

from __future__ import annotations

from iros.perception.encoders import ImageEncoder, load_encoder
from iros.perception.ocr import OcrReader, load_ocr
from iros.perception.pipeline import Clock, Perception
from iros.perception.segmentation import Segmenter, load_segmenter
from iros.shared import ade20k
from iros.shared.config.perception import PerceptionSettings
from iros.shared.models import ModelNotFound

__all__ = ["ModelNotFound", "build_perception", "load_backends", "ocr_from_settings"]


def _segformer_names(segmenter: Segmenter) -> dict[int, str]:
    """Class names from the model's id2label ("wall", "floor;flooring" -> "floor")."""
    model = getattr(segmenter, "model", None)
    id2label = getattr(getattr(model, "config", None), "id2label", None) or {}
    names = {int(k): str(v).split(";")[0].split(",")[0].strip() for k, v in id2label.items()}
    # Keep the shared names for the ids System One's sentences are built on.
    names.update(ade20k.NAMES)
    generic = all(v.startswith("LABEL_") for k, v in names.items() if k not in ade20k.NAMES)
    return dict(ade20k.NAMES) if generic else names


def load_backends(settings: PerceptionSettings) -> tuple[ImageEncoder, Segmenter, OcrReader]:
    if settings.torch_threads > 0:
        import torch

        torch.set_num_threads(settings.torch_threads)
    if settings.encoder == "effnet":
        from iros.perception.encoders import EffnetEncoder

        encoder: ImageEncoder = EffnetEncoder.load(settings.effnet_model, grid=settings.descriptor_grid)
    else:
        encoder = load_encoder(
            settings.encoder,
            settings.encoder_model,
            grid=settings.descriptor_grid,
            size=settings.descriptor_size,
        )
    segmenter = load_segmenter(
        settings.segmentation,
        settings.segmentation_model,
        upsample=settings.segmentation_upsample,
        effnet_ref=settings.effnet_model,
    )
    return encoder, segmenter, ocr_from_settings(settings)


def ocr_from_settings(settings: PerceptionSettings) -> OcrReader:
    """The OCR reader the settings name (perception.ocr and its options)."""
    return load_ocr(
        settings.ocr,
        settings.ocr_model,
        det_arch=settings.doctr_det_arch,
        reco_arch=settings.doctr_reco_arch,
        min_confidence=settings.ocr_min_confidence,
        rapidocr_models=settings.rapidocr_models,
        upright=settings.ocr_upright_text,
    )


def build_perception(settings: PerceptionSettings, clock: Clock) -> Perception:
    encoder, segmenter, ocr = load_backends(settings)
    names = _segformer_names(segmenter) if settings.segmentation == "segformer" else dict(ade20k.NAMES)
    return Perception(encoder, segmenter, ocr, settings, clock, names=names)
