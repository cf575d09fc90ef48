"""Text reading (paper §4.1.2): room numbers and signs, with where they were seen.

- :class:`RapidOcrReader`, the offline default: rapidocr-onnxruntime, whose ONNX models
  ship inside the package.
- :class:`DoctrReader`: the paper's docTR, a detection + recognition predictor built with
  ``pretrained=False`` and loaded from a local directory holding ``<det_arch>.pt`` and
  ``<reco_arch>.pt`` state dicts, the layout deploy/fetch-models writes (docTR would
  otherwise download its checkpoints).

Readers return :class:`TextDetection` per image with boxes as image fractions; the
pipeline turns them into OcrText with camera, side and region.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

from iros.shared.config.base import ModelRef
from iros.shared.models import ModelNotFound, resolve_model_dir, torch_device


@dataclass(frozen=True)
class TextDetection:
    text: str
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 as fractions of width/height
    confidence: float


class OcrReader(Protocol):
    name: str

    def read(self, images: Sequence[np.ndarray]) -> list[list[TextDetection]]:
        """Text found in each HxWx3 uint8 RGB image."""
        ...


def _clip_box(x0: float, y0: float, x1: float, y1: float) -> tuple[float, float, float, float]:
    c = [min(1.0, max(0.0, float(v))) for v in (x0, y0, x1, y1)]
    return (min(c[0], c[2]), min(c[1], c[3]), max(c[0], c[2]), max(c[1], c[3]))


def _clean(text: str) -> str:
    return " ".join(text.split())[:256]


class RapidOcrReader:
    name = "rapidocr"

    def __init__(self, min_confidence: float = 0.5) -> None:
        from rapidocr_onnxruntime import RapidOCR

        self.engine = RapidOCR()
        self.min_confidence = min_confidence

    def read(self, images: Sequence[np.ndarray]) -> list[list[TextDetection]]:
        return [self._read_one(image) for image in images]  # RapidOCR takes one image a call

    def _read_one(self, rgb: np.ndarray) -> list[TextDetection]:
        h, w = rgb.shape[:2]
        result, _ = self.engine(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        out: list[TextDetection] = []
        for points, text, score in result or []:
            text = _clean(str(text))
            if not text or float(score) < self.min_confidence:
                continue
            pts = np.asarray(points, dtype=np.float64)
            box = _clip_box(
                pts[:, 0].min() / w, pts[:, 1].min() / h, pts[:, 0].max() / w, pts[:, 1].max() / h
            )
            out.append(TextDetection(text, box, min(1.0, max(0.0, float(score)))))
        return out


class DoctrReader:
    name = "doctr"

    def __init__(self, predictor: Any, min_confidence: float = 0.5) -> None:
        self.predictor = predictor
        self.min_confidence = min_confidence

    @classmethod
    def build(
        cls,
        det_arch: str,
        reco_arch: str,
        *,
        weights: Path | None,
        device: str = "cpu",
        min_confidence: float = 0.5,
        what: str = "perception.ocr_model",
    ) -> DoctrReader:
        """docTR predictor of these architectures; ``weights`` None keeps the random init."""
        from doctr.models import detection, ocr_predictor, recognition

        try:
            det_model = getattr(detection, det_arch)(pretrained=False, pretrained_backbone=False)
            reco_kwargs: dict[str, Any] = {}
            if weights is not None and (weights / "doctr.json").is_file():
                meta = json.loads((weights / "doctr.json").read_text())
                if "vocab" in meta:
                    reco_kwargs["vocab"] = meta["vocab"]
            reco_model = getattr(recognition, reco_arch)(
                pretrained=False, pretrained_backbone=False, **reco_kwargs
            )
        except AttributeError as exc:
            raise ModelNotFound(f"{what}: unknown docTR architecture ({exc})") from None
        if weights is not None:
            for model, arch in ((det_model, det_arch), (reco_model, reco_arch)):
                path = weights / f"{arch}.pt"
                if not path.is_file():
                    raise ModelNotFound(
                        f"{what}: {path} is missing; run deploy/fetch-models on a machine with "
                        f"internet (it saves {arch}'s state_dict there) and copy it here"
                    )
                try:
                    model.from_pretrained(str(path))
                except (RuntimeError, ValueError) as exc:
                    first = str(exc).splitlines()[0]
                    raise ModelNotFound(
                        f"{what}: {path} does not fit {det_arch}/{reco_arch}: {first}"
                    ) from None
        predictor = ocr_predictor(
            det_arch=det_model,
            reco_arch=reco_model,
            pretrained=False,
            pretrained_backbone=False,
            det_bs=3,  # the three cameras in one detection batch
        )
        if device != "cpu":
            predictor = predictor.to(device)
        return cls(predictor, min_confidence)

    @classmethod
    def load(
        cls, ref: ModelRef, det_arch: str, reco_arch: str, *, min_confidence: float = 0.5
    ) -> DoctrReader:
        directory = resolve_model_dir(ref, "perception.ocr_model")
        return cls.build(
            det_arch, reco_arch, weights=directory, device=torch_device(ref), min_confidence=min_confidence
        )

    def read(self, images: Sequence[np.ndarray]) -> list[list[TextDetection]]:
        if not images:
            return []
        document = self.predictor([np.ascontiguousarray(i) for i in images])
        out: list[list[TextDetection]] = []
        for page in document.pages:
            found: list[TextDetection] = []
            for block in page.blocks:
                for line in block.lines:
                    words = [w for w in line.words if w.value.strip()]
                    if not words:
                        continue
                    confidence = float(np.mean([w.confidence for w in words]))
                    text = _clean(" ".join(w.value for w in words))
                    if not text or confidence < self.min_confidence:
                        continue
                    (x0, y0), (x1, y1) = line.geometry
                    found.append(TextDetection(text, _clip_box(x0, y0, x1, y1), min(1.0, confidence)))
            out.append(found)
        return out


class NoOcr:
    name = "none"

    def read(self, images: Sequence[np.ndarray]) -> list[list[TextDetection]]:
        return [[] for _ in images]


def load_ocr(kind: str, ref: ModelRef, *, det_arch: str, reco_arch: str, min_confidence: float) -> OcrReader:
    if kind == "rapidocr":
        return RapidOcrReader(min_confidence)
    if kind == "doctr":
        return DoctrReader.load(ref, det_arch, reco_arch, min_confidence=min_confidence)
    if kind == "none":
        return NoOcr()
    raise ValueError(f"perception.ocr {kind!r}: use rapidocr, doctr or none")
