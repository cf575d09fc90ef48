"""Hand-written System One outputs for reasoner tests (what perception would publish)."""

from __future__ import annotations

import numpy as np

from iros.shared.images import camera_image
from iros.shared.messages import FrameSet, Goal, OcrText, SceneDescription, SpatialFact

GOAL = Goal(id="trip-1", text="go to room 306", destination_text="306")


def floor(camera: str, side: str, region: str = "distant", coverage: float = 0.4) -> SpatialFact:
    return SpatialFact(label="floor", camera=camera, side=side, region=region, coverage=coverage)


def wall(camera: str, side: str, region: str = "immediate", coverage: float = 0.6) -> SpatialFact:
    return SpatialFact(label="wall", camera=camera, side=side, region=region, coverage=coverage)


def ocr(
    text: str,
    camera: str = "front",
    region: str = "distant",
    confidence: float = 0.9,
    box: tuple[float, float, float, float] = (0.4, 0.1, 0.6, 0.16),
) -> OcrText:
    return OcrText(text=text, camera=camera, box=box, confidence=confidence, region=region)


def scene(spatial: list[SpatialFact], texts: list[OcrText] | None = None, seq: int = 7) -> SceneDescription:
    return SceneDescription(seq=seq, stamp=100.0 + seq, spatial=spatial, texts=texts or [])


def t_junction(sign: str | None) -> SceneDescription:
    """Corridor ends in a wall ahead; open floor left and right; an optional sign ahead."""
    spatial = [
        wall("front", "front", "distant"),
        floor("front", "down", "immediate", 0.5),
        floor("left", "front", "distant", 0.35),
        floor("right", "front", "distant", 0.35),
    ]
    return scene(spatial, [ocr(sign)] if sign else [])


def frames(seq: int = 7, size: tuple[int, int] = (48, 64)) -> FrameSet:
    rng = np.random.default_rng(seq)
    cams = [
        camera_image(name, rng.integers(0, 255, (*size, 3), dtype=np.uint8), yaw_deg=yaw)
        for name, yaw in (("left", 60.0), ("front", 0.0), ("right", -60.0))
    ]
    return FrameSet(seq=seq, stamp=100.0 + seq, source="test", cameras=cams)
