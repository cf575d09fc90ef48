"""Arrows drawn beside a sign line, read as directions.

OCR reads the letters of a sign line but not a drawn arrow beside it: a drawn up-arrow comes
back as '1', 'T' or nothing ('20-226 1', '206-226' of '206-226 ↑' in `iros eval` traces), so
the line loses the one thing a traveller needs from it. Each sign line OCR read without an
arrow is looked at again in pixels: its band (the line's own quadrilateral, levelled and
extended past both ends) is split into ink blobs, and the first or the last blob is taken for
an arrow when its outline is one: a narrow tip, a wide head, then a narrow shaft, the head
even on both sides of the shaft and no hole in it. Letters fail at least one of those tests
('1' and '7' are one-sided, 'T' is widest at its tip, '0' has a hole and a wide tail).

An up or down arrow means straight on (overhead signs draw "here / ahead" pointing down); left
and right keep their side. The arrow is written into the line's text as a glyph, so the one
text grammar (`iros.shared.text`) reads it like any other.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import cv2
import numpy as np

from iros.perception.ocr import TextDetection
from iros.perception.rectify import quad_px
from iros.shared import text as text_grammar
from iros.shared.text import Direction

LINE_PX = 32  # the levelled line's height (pixels)
BEFORE, AFTER = 1.2, 1.8  # the band runs this many line heights before and after the line ...
MARGIN = 0.45  # ... and this many above and below it
MIN_HEIGHT = 0.35  # an arrow is at least this many line heights long ...
MAX_HEIGHT = 1.3  # ... and at most this many
HEAD_WIDTH = 0.35  # an arrow's head is at least this wide for its length ...
SHAFT_RATIO = 2.5  # ... and this many times as wide as its shaft
RULE = 1.4  # a straight stroke this many line heights long is a board's edge
GLYPH: dict[Direction, str] = {"forward": "↑", "left": "←", "right": "→"}


def _profile_direction(mask: np.ndarray) -> int | None:
    """-1 when ``mask`` (the blob, rows along its long axis) is an arrow pointing to row 0,
    +1 to its last row, None when it is no arrow."""
    rows = mask.shape[0]
    if rows < 6 or mask.shape[1] < 3:
        return None
    spans = np.zeros(rows)
    lefts = np.zeros(rows)
    rights = np.zeros(rows)
    for i in range(rows):
        xs = np.flatnonzero(mask[i])
        if xs.size:
            lefts[i], rights[i] = xs[0], xs[-1]
            spans[i] = xs[-1] - xs[0] + 1
    widest = float(spans.max())
    if widest < 5 or widest < HEAD_WIDTH * rows:
        return None  # a stroke, not an arrow: its head spreads HEAD_WIDTH of its length or more
    k = int(np.argmax(spans))
    pointing = -1 if k < rows / 2 else 1
    head_at = k / (rows - 1) if pointing < 0 else 1.0 - k / (rows - 1)
    if not 0.12 <= head_at <= 0.6:
        return None  # widest at an end ('T', '7') or in the middle ('0', '8'): a letter
    ordered = spans if pointing < 0 else spans[::-1]
    tip = ordered[: max(1, round(rows * 0.08))]
    tail = ordered[rows // 2 + rows // 8 :]
    if float(tip.mean()) > 0.55 * widest or tail.size == 0:
        return None
    if float(np.median(tail)) * SHAFT_RATIO > widest:
        return None  # no shaft much narrower than the head: a letter's stroke or a board's corner
    # the head spreads to both sides of the shaft
    tail_rows = slice(rows // 2 + rows // 8, rows) if pointing < 0 else slice(0, rows // 2 - rows // 8)
    shaft = float(np.median((lefts[tail_rows] + rights[tail_rows]) / 2.0))
    left_wing, right_wing = shaft - lefts[k], rights[k] - shaft
    if min(left_wing, right_wing) < 0.25 * widest:
        return None  # '1', '4', '7': one-sided
    return pointing


def arrow_direction(mask: np.ndarray) -> Direction | None:
    """The direction of the arrow a binary blob (True = ink, cropped to it) is, or None."""
    mask = np.asarray(mask, dtype=bool)
    h, w = mask.shape
    _, hierarchy = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    if hierarchy is not None and bool((hierarchy[0][:, 3] >= 0).any()):
        return None  # a hole: '0', '6', '8', 'A', not an arrow
    if h >= w:
        pointing = _profile_direction(mask)
        return None if pointing is None else "forward"
    pointing = _profile_direction(mask.T)
    if pointing is None:
        return None
    return "left" if pointing < 0 else "right"


def _line_y(p: np.ndarray, q: np.ndarray, x: float) -> float:
    """y of the line through p and q at x (the line is a text line's edge: never vertical)."""
    dx = q[0] - p[0]
    return float(p[1] if abs(dx) < 1e-6 else p[1] + (q[1] - p[1]) * (x - p[0]) / dx)


def _band(gray: np.ndarray, quad: np.ndarray) -> np.ndarray | None:
    """The line's band, levelled: LINE_PX high for the line, MARGIN above and below, BEFORE
    and AFTER line heights past its ends. Levelled along the line's top and bottom edges with
    image verticals kept vertical: a board on a wall seen by a level camera keeps its verticals
    (an arrow's shaft, the board's edge) vertical, however steep the view."""
    tl, tr, br, bl = (np.asarray(p, dtype=np.float64) for p in quad)
    mid = (tl[0] + tr[0] + br[0] + bl[0]) / 4.0
    height = _line_y(bl, br, mid) - _line_y(tl, tr, mid)
    length = (np.linalg.norm(tr - tl) + np.linalg.norm(br - bl)) / 2.0
    if length < 4.0 or height < 4.0:
        return None
    xl = min(tl[0], bl[0]) - BEFORE * height
    xr = max(tr[0], br[0]) + AFTER * height
    m = MARGIN * height
    src = np.float32(
        [
            [xl, _line_y(tl, tr, xl) - m],
            [xr, _line_y(tl, tr, xr) - m],
            [xr, _line_y(bl, br, xr) + m],
            [xl, _line_y(bl, br, xl) + m],
        ]
    )
    size = (round((xr - xl) * LINE_PX / height), round(LINE_PX * (1 + 2 * MARGIN)))
    dst = np.float32([[0, 0], [size[0], 0], [size[0], size[1]], [0, size[1]]])
    warp = cv2.getPerspectiveTransform(src, dst)
    return cv2.warpPerspective(gray, warp, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def _erase_rules(ink: np.ndarray) -> np.ndarray:
    """``ink`` without the board's edges (straight strokes longer than an arrow can be, at any
    slope: the levelling is exact for the line, not for the board's edges), so an arrow or a
    letter touching the edge stands alone."""
    out = ink.copy()
    rules = cv2.HoughLinesP(
        ink, 1, np.pi / 180, threshold=LINE_PX, minLineLength=RULE * LINE_PX, maxLineGap=2
    )
    for x0, y0, x1, y1 in np.zeros((0, 4)) if rules is None else rules.reshape(-1, 4):
        cv2.line(out, (int(x0), int(y0)), (int(x1), int(y1)), 0, 3)
    return out


def band_arrow(band: np.ndarray) -> Direction | None:
    """The arrow at either end of a levelled line band (grey), or None."""
    _, ink = cv2.threshold(band, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    if np.count_nonzero(ink) > ink.size / 2:
        ink = 255 - ink  # ink is the smaller class: dark on light or light on dark
    ink = _erase_rules(ink)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink, connectivity=8)
    bh, bw = band.shape
    top = MARGIN * LINE_PX  # the line's own rows in the band
    blobs = []
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        long_side = max(w, h)
        if y <= 0 or y + h >= bh or x <= 0 or x + w >= bw:
            continue  # cut by the band: a board's edge or a neighbouring line, not a glyph
        if not MIN_HEIGHT * LINE_PX <= long_side <= MAX_HEIGHT * LINE_PX or area < 12:
            continue
        if not top <= y + h / 2.0 <= top + LINE_PX:
            continue  # a blob of the line above or below (their own arrows are theirs)
        blobs.append((x, x + w, i, (x, y, w, h)))
    if len(blobs) < 2:
        return None  # an arrow beside its line: the line's letters are blobs too
    blobs.sort()
    for _, _, i, (x, y, w, h) in (blobs[-1], blobs[0]):
        found = arrow_direction(labels[y : y + h, x : x + w] == i)
        if found is not None:
            return found
    return None


def _wants_arrow(d: TextDetection) -> bool:
    """A room range read without an arrow: a sign line. A lone number is left as read: a door
    plate's frame beside its number must never turn the plate into a sign."""
    reading = text_grammar.read(d.text)
    return reading.arrow is None and bool(reading.ranges)


def with_drawn_arrows(rgb: np.ndarray, detections: Sequence[TextDetection]) -> list[TextDetection]:
    """``detections`` with each room range read without an arrow given the arrow drawn beside
    it (as a glyph at the end of its text), where there is one."""
    h, w = rgb.shape[:2]
    gray: np.ndarray | None = None
    out: list[TextDetection] = []
    for d in detections:
        if _wants_arrow(d):
            if gray is None:
                gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)
            band = _band(gray, quad_px(d, w, h))
            found = band_arrow(band) if band is not None else None
            if found is not None:
                d = replace(d, text=f"{d.text} {GLYPH[found]}")
        out.append(d)
    return out
