"""ADE20K class ids (0-based, as in SegFormer's ``id2label``) that indoor navigation uses.

The simulator writes these ids into its label images and the segmentation backends
produce them, so both sides of System One agree on what "floor" is.
"""

from __future__ import annotations

WALL = 0
FLOOR = 3
CEILING = 5
WINDOWPANE = 8
CABINET = 10
PERSON = 12
DOOR = 14
TABLE = 15
PLANT = 17
CURTAIN = 18
CHAIR = 19
PAINTING = 22
SIGNBOARD = 43
STAIRS = 53
POSTER = 100
GLASS = 147

NAMES: dict[int, str] = {
    WALL: "wall",
    FLOOR: "floor",
    CEILING: "ceiling",
    WINDOWPANE: "windowpane",
    CABINET: "cabinet",
    PERSON: "person",
    DOOR: "door",
    TABLE: "table",
    PLANT: "plant",
    CURTAIN: "curtain",
    CHAIR: "chair",
    PAINTING: "painting",
    SIGNBOARD: "signboard",
    STAIRS: "stairs",
    POSTER: "poster",
    GLASS: "glass",
}

IDS: dict[str, int] = {name: class_id for class_id, name in NAMES.items()}

# Background for label images: pixels no class covers (e.g. beyond the far plane).
UNLABELED = 255
