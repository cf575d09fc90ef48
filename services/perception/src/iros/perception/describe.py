"""SceneDescription assembly: spatial facts + OCR texts, deduplicated, ordered, within limits.

The same sign is often read by two cameras (the front and a side camera overlap by 30°);
the description keeps it once, from the reading with the highest confidence, so the
matcher does not count one sign twice.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping

from iros.shared.messages import CAMERA_NAMES, CameraName, OcrText, SceneDescription, SpatialFact

_ORDER = {name: i for i, name in enumerate(("front", "left", "right"))}
_SIDE_ORDER = {"front": 0, "left": 1, "right": 2, "down": 3}
MAX_SPATIAL = 512
MAX_TEXTS = 256
MAX_NOTES = 32


def text_key(text: str) -> str:
    """Normalised form for deduplication: case, spacing and punctuation runs do not matter."""
    return re.sub(r"[\s\-_.,:;]+", " ", text.casefold()).strip()


def dedup_texts(texts: Iterable[OcrText]) -> list[OcrText]:
    """One OcrText per normalised text: the most confident (front camera on a tie)."""
    best: dict[str, OcrText] = {}
    for item in texts:
        key = text_key(item.text)
        if not key:
            continue
        kept = best.get(key)
        rank = (item.confidence, -_ORDER[item.camera])
        if kept is None or rank > (kept.confidence, -_ORDER[kept.camera]):
            best[key] = item
    return sorted(best.values(), key=lambda t: (_ORDER[t.camera], t.box[1], t.box[0], t.text))


def order_facts(facts: Iterable[SpatialFact]) -> list[SpatialFact]:
    return sorted(
        facts,
        key=lambda f: (_ORDER[f.camera], _SIDE_ORDER[f.side], f.region != "immediate", -f.coverage, f.label),
    )


def describe(
    *,
    seq: int,
    stamp: float,
    facts: Iterable[SpatialFact],
    texts: Iterable[OcrText],
    vanishing_points: Mapping[CameraName, tuple[float, float]],
    goal_similarity: float | None,
    latency_ms: Mapping[str, float],
    notes: Iterable[str],
) -> SceneDescription:
    note_list = list(dict.fromkeys(notes))
    if len(note_list) > MAX_NOTES:
        note_list = [*note_list[: MAX_NOTES - 1], f"{len(note_list) - MAX_NOTES + 1} more notes"]
    vps = {name: vanishing_points[name] for name in CAMERA_NAMES if name in vanishing_points}
    return SceneDescription(
        seq=seq,
        stamp=stamp,
        is_key=True,
        spatial=order_facts(facts)[:MAX_SPATIAL],
        texts=dedup_texts(texts)[:MAX_TEXTS],
        vanishing_points={k: (round(v[0], 2), round(v[1], 2)) for k, v in vps.items()},
        goal_similarity=None if goal_similarity is None else max(-1.0, min(1.0, goal_similarity)),
        latency_ms={k: round(max(0.0, v), 3) for k, v in latency_ms.items()},
        notes=note_list,
    )
