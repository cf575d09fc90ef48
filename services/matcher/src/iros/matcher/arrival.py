"""Destination Arrival Checking (paper §4.1.3): goal-view similarity AND the destination text.

The paper declares arrival when the vision-text similarity of the current view and the
Goal Description exceeds 80 % and OCR reads the Destination Text. Similarity without the
text is never arrival (a corridor that looks like "the door of room 306" is not room 306).
With the offline encoder there is no vision-text similarity (``goal_similarity`` is None),
so arrival rests on the text alone plus where it was read: close by (immediate) and on the
configured cameras (``matcher.arrival_cameras``), which the decision's reason says.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from iros.shared import signs
from iros.shared import text as text_grammar
from iros.shared.doors import DoorGeometry, at_door, door_placement
from iros.shared.messages import CameraName, OcrText, Region, SceneDescription

destination_from_goal = text_grammar.destination_from_goal  # 'go to room 306' -> '306'


def text_contains(read: str, destination: str) -> bool:
    """Whether OCR text ``read`` is the destination's door plate (iros.shared.text): 'Room 306'
    yes; '3061' no; and a sign ('304-306', '306 ->') no: it points the way, it is not the door."""
    return text_grammar.names_room(read, destination)


@dataclass(frozen=True)
class ArrivalCheck:
    arrived: bool
    reason: str
    text: OcrText | None  # the OCR reading of the destination text, if any
    similarity: float | None
    # the goal's door placed by the plate's bearing and the side wall this scene (+ ahead), for
    # the matcher to remember by odometry: the plate leaves the side camera before the door does
    door_ahead_m: float | None = None


def check_arrival(
    scene: SceneDescription,
    destination_text: str | None,
    *,
    threshold: float,
    offline_cameras: Sequence[CameraName] = ("left", "front", "right"),
    offline_region: Region | None = "immediate",
    door: DoorGeometry | None = None,
    lead_share: float = 1.0,
    walls: Mapping[str, float] | None = None,
) -> ArrivalCheck:
    """Arrival needs the destination text read by OCR, and the view similarity when there is one.
    ``walls``: the side walls' distances from the cameras by side (executor/state), which
    place a plate by its bearing (iros.shared.doors.door_offset_m)."""
    similarity = scene.goal_similarity
    if not destination_text:
        return ArrivalCheck(False, "no destination text to look for", None, similarity)
    seen = [t for t in scene.texts if text_contains(t.text, destination_text)]
    if similarity is not None:
        if not seen:
            return ArrivalCheck(
                False,
                f"goal similarity {similarity:.2f} but OCR did not read {destination_text!r}",
                None,
                similarity,
            )
        best = max(seen, key=lambda t: t.confidence)
        if similarity < threshold:
            return ArrivalCheck(
                False,
                f"OCR read {best.text!r} but goal similarity {similarity:.2f} < {threshold:.2f}",
                best,
                similarity,
            )
        return ArrivalCheck(
            True,
            f"arrived: goal similarity {similarity:.2f} >= {threshold:.2f} and OCR read "
            f"{best.text!r} on the {best.camera} camera",
            best,
            similarity,
        )
    if door is not None:
        # a door plate hangs at eye height; a line in the top of the image is a sign's, however
        # large and beside it looks ('306.' of '304-306' on the board beside a junction)
        seen = [t for t in seen if signs.at_eye_height(t)]
        walls = walls or {}
        offsets = [(t, at_door(t, door, lead_share=lead_share, wall_m=walls.get(t.camera))) for t in seen]
        placed = [
            p for t in seen if (p := door_placement(t, door, walls.get(t.camera))) is not None and p.by_wall
        ]
        door_ahead = placed[0].offset_m if placed else None
        beside = [(t, off) for t, (ok, off) in offsets if ok]
        if not beside:
            known = [f"{off:+.1f} m" for _, (_, off) in offsets if off is not None]
            if known:
                detail = f"door of {seen[0].text!r} at {', '.join(known)} along the corridor"
            elif seen:
                detail = f"read {seen[0].text!r} on the front camera only"
            else:
                detail = f"did not read {destination_text!r}"
            need = f"needs the door within {door.tolerance_m:g} m beside"
            return ArrivalCheck(False, f"offline encoder: {detail}; {need}", None, None, door_ahead)
        best, offset = max(beside, key=lambda p: p[0].confidence)
        return ArrivalCheck(
            True,
            f"arrived at the door (offline encoder, OCR text alone): plate {best.text!r} on the "
            f"{best.camera} camera, its door {offset:+.2f} m along the corridor",
            best,
            None,
            door_ahead,
        )
    placed = [
        t
        for t in seen
        if t.camera in offline_cameras and (offline_region is None or t.region == offline_region)
    ]
    where = f"{'/'.join(offline_cameras)} camera" + (f", {offline_region}" if offline_region else "")
    if not placed:
        detail = f"read {seen[0].text!r} elsewhere" if seen else f"did not read {destination_text!r}"
        return ArrivalCheck(
            False, f"offline encoder (no goal similarity): OCR {detail}, needs it on the {where}", None, None
        )
    best = max(placed, key=lambda t: t.confidence)
    return ArrivalCheck(
        True,
        f"arrived on OCR text alone (offline encoder, no vision-text similarity): read "
        f"{best.text!r} on the {best.camera} camera, {best.region}",
        best,
        None,
    )
