"""Signs seen at a slant, read again level.

A sign on a side wall is seen by the front camera from afar and by a side camera as the robot
passes it, both at a steep angle: its lines lean and shrink toward the far end, and OCR's
detector splits or merges them and reads arrows as digits ('304-306 <-' came back as
'->90E-08' and '304-3066-'; docs/ocr_read_distance.md: side signs read with their arrows at
0-2 m). The detector's own quadrilateral of a leaning line gives the sign's plane: the
neighbourhood of the line (the rest of the board: the lines above and below, the arrow after
it) is warped so that line is level, and read again. Where the level reading gives more sign
lines with an arrow than the first one did inside that neighbourhood, it replaces them.

The warp is the line quadrilateral's own perspective (TL, TR, BR, BL → a rectangle),
extended over the neighbourhood: exact for the line's plane, so for the whole board.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from iros.perception.ocr import OcrReader, TextDetection
from iros.shared import text as text_grammar

MIN_SLANT_DEG = 8.0  # a line leaning more than this is read again level
LINE_PX = 40  # the level line's height in the warped neighbourhood (pixels)
ALONG = (0.6, 1.6)  # the neighbourhood: this many line lengths before and after the line ...
ACROSS = (2.6, 2.6)  # ... and this many line heights above and below it


@dataclass(frozen=True)
class Neighbourhood:
    warp: np.ndarray  # 3x3: image pixels -> warped pixels
    size: tuple[int, int]  # warped width, height
    polygon: np.ndarray  # its outline in image pixels (4x2)


def slant_deg(quad: np.ndarray) -> float:
    """How far a line's baseline leans from level, in degrees (quad: TL, TR, BR, BL pixels)."""
    tl, tr, br, bl = quad
    along = (tr - tl + br - bl) / 2.0
    return float(abs(np.degrees(np.arctan2(along[1], along[0]))))


def neighbourhood(quad: np.ndarray) -> Neighbourhood | None:
    """The warp that levels ``quad`` (TL, TR, BR, BL pixels), over the board around it."""
    tl, tr, br, bl = (np.asarray(p, dtype=np.float64) for p in quad)
    length = (np.linalg.norm(tr - tl) + np.linalg.norm(br - bl)) / 2.0
    height = (np.linalg.norm(bl - tl) + np.linalg.norm(br - tr)) / 2.0
    if length < 4.0 or height < 3.0:
        return None
    scale = LINE_PX / height
    w, h = length * scale, LINE_PX
    line_rect = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    to_level = cv2.getPerspectiveTransform(np.float32([tl, tr, br, bl]), line_rect)
    x0, x1 = -ALONG[0] * w, w + ALONG[1] * w
    y0, y1 = -ACROSS[0] * h, h + ACROSS[1] * h
    shift = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], dtype=np.float64)
    warp = shift @ to_level
    corners = np.float32([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]).reshape(-1, 1, 2)
    polygon = cv2.perspectiveTransform(corners, np.linalg.inv(to_level)).reshape(-1, 2)
    return Neighbourhood(warp, (round(x1 - x0), round(y1 - y0)), polygon)


def quad_px(d: TextDetection, w: int, h: int) -> np.ndarray:
    """A detection's quadrilateral (TL, TR, BR, BL) in pixels: its own, else its box's corners."""
    if d.quad is not None:
        return np.array([[x * w, y * h] for x, y in d.quad], dtype=np.float64)
    x0, y0, x1, y1 = d.box
    return np.array([[x0 * w, y0 * h], [x1 * w, y0 * h], [x1 * w, y1 * h], [x0 * w, y1 * h]])


def _signs_with_arrows(detections: Sequence[TextDetection]) -> int:
    return sum(1 for d in detections if (r := text_grammar.read(d.text)).arrow is not None and r.ranges)


def _is_candidate(d: TextDetection, w: int, h: int) -> bool:
    """A leaning line with digits that OCR read neither as a sign with an arrow nor as a door
    plate (a plate needs no arrow: reading it again would only cost time)."""
    reading = text_grammar.read(d.text)
    if reading.kind == "plate" or (reading.arrow is not None and (reading.ranges or reading.rooms)):
        return False
    if sum(c.isdigit() for c in d.text) < 2:
        return False
    return slant_deg(quad_px(d, w, h)) >= MIN_SLANT_DEG


def _inside(polygon: np.ndarray, d: TextDetection, w: int, h: int) -> bool:
    cx, cy = (d.box[0] + d.box[2]) / 2.0 * w, (d.box[1] + d.box[3]) / 2.0 * h
    return cv2.pointPolygonTest(polygon.astype(np.float32).reshape(-1, 1, 2), (cx, cy), False) >= 0


def _back(d: TextDetection, inverse: np.ndarray, size: tuple[int, int], w: int, h: int) -> TextDetection:
    """A detection in the warped neighbourhood -> image fractions (box and quad)."""
    ww, wh = size
    if d.quad is not None:
        pts = np.float32([[x * ww, y * wh] for x, y in d.quad])
    else:
        x0, y0, x1, y1 = d.box
        pts = np.float32([[x0 * ww, y0 * wh], [x1 * ww, y0 * wh], [x1 * ww, y1 * wh], [x0 * ww, y1 * wh]])
    img = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), inverse).reshape(-1, 2)
    xs, ys = np.clip(img[:, 0] / w, 0.0, 1.0), np.clip(img[:, 1] / h, 0.0, 1.0)
    box = (float(xs.min()), float(ys.min()), float(xs.max()), float(ys.max()))
    return TextDetection(d.text, box, d.confidence, tuple(zip(xs.tolist(), ys.tolist(), strict=True)))


def reread_slanted(
    rgb: np.ndarray, detections: Sequence[TextDetection], reader: OcrReader
) -> list[TextDetection]:
    """``detections`` with every leaning sign line's board read again level, where that reads
    more sign lines with an arrow; every other detection as it was."""
    h, w = rgb.shape[:2]
    out = list(detections)
    done: list[np.ndarray] = []
    for d in detections:
        if not _is_candidate(d, w, h):
            continue
        if any(_inside(p, d, w, h) for p in done):
            continue  # a line of a board already read again
        quad = quad_px(d, w, h)
        # the detector may have taken the line upside down ('->20E-90E' of '304-306 <-'):
        # the other way round is tried when the first reads no sign with an arrow
        for corners in (quad, quad[[2, 3, 0, 1]]):
            hood = neighbourhood(corners)
            if hood is None:
                break
            level = cv2.warpPerspective(
                rgb, hood.warp, hood.size, flags=cv2.INTER_CUBIC, borderMode=cv2.BORDER_REPLICATE
            )
            (again,) = reader.read([level])
            replaced = [o for o in out if _inside(hood.polygon, o, w, h)]
            if _signs_with_arrows(again) > _signs_with_arrows(replaced):
                inverse = np.linalg.inv(hood.warp)
                kept = [o for o in out if not _inside(hood.polygon, o, w, h)]
                out = kept + [_back(a, inverse, hood.size, w, h) for a in again]
                break
        if hood is not None:
            done.append(hood.polygon)
    return out
