"""Navigational zones from the vanishing point, and masks -> SpatialFacts (paper §4.1.2).

Rays from the VP to the four image corners cut the view into four sectors: the one below
is ``down`` (the floor ahead), the side ones ``left``/``right`` (the walls), the one above
and a box around the VP itself are ``front`` (what lies ahead at the corridor's end).
Distance from the VP across each sector stands in for depth: pixels near the VP are
``distant``, pixels towards the image border ``immediate``. This works unchanged when the
VP is outside the image (side cameras looking across the corridor).

``front`` is the VP box and the robot's own path: the band of the lower sector straight
below the box, where the floor a few metres ahead lies (``immediate`` beyond the usual
fraction) — a wall there is a wall close ahead (a dead end, a corner). The sector above the
box (``ABOVE``: ceiling, the tops of the side walls, signs) gives no spatial facts: its top
corners are side walls in every corridor, and counting them as "front" made every straight
corridor look walled in; OCR text there is still located ``front, distant``.

Tagging is conservative, as in the paper: a class that covers only a small share of a
zone is still reported, so a branch that is just opening up is never missed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from iros.shared import ade20k
from iros.shared.messages import CameraName, Region, Side, SpatialFact

SIDES: tuple[Side, ...] = ("front", "left", "right", "down")
REGIONS: tuple[Region, ...] = ("immediate", "distant")
_FRONT, _LEFT, _RIGHT, _DOWN, ABOVE = range(5)


@dataclass(frozen=True)
class ZoneSettings:
    front_box: float = 0.12  # half-size of the box around the VP, as a fraction of W and H
    immediate_fraction: float = 0.4  # beyond this share of the half-image from the VP: immediate
    min_coverage: float = 0.02  # a class covering at least this share of a zone is reported
    stride: int = 2  # count every n-th pixel: shares of zones are the same, 4x less work
    ignored: frozenset[int] = field(default_factory=lambda: frozenset({ade20k.CEILING, ade20k.UNLABELED}))


@dataclass(frozen=True)
class ZoneMap:
    side: np.ndarray  # HxW int8: 0 front, 1 left, 2 right, 3 down, 4 above (no facts)
    immediate: np.ndarray  # HxW bool


def _sector(dx: np.ndarray, dy: np.ndarray, corners: list[float]) -> np.ndarray:
    """Sector index per pixel from its angle around the VP (image y points down)."""
    ang = np.mod(np.arctan2(dy, dx), 2 * math.pi)
    tr, br, bl, tl = corners
    out = np.full(ang.shape, _FRONT, np.int8)

    def between(a: float, b: float) -> np.ndarray:
        span = (b - a) % (2 * math.pi)
        return ((ang - a) % (2 * math.pi)) < span

    out[between(tr, br)] = _RIGHT
    out[between(br, bl)] = _DOWN
    out[between(bl, tl)] = _LEFT
    return out


def _corner_angles(height: int, width: int, vp: tuple[float, float]) -> list[float]:
    """Angles of the rays from the VP to the top-right, bottom-right, bottom-left, top-left corners."""
    vx, vy = vp
    corners = ((width, 0), (width, height), (0, height), (0, 0))
    return [math.atan2(cy - vy, cx - vx) % (2 * math.pi) for cx, cy in corners]


def zone_map(
    height: int, width: int, vp: tuple[float, float], settings: ZoneSettings = ZoneSettings()
) -> ZoneMap:
    vx, vy = vp
    ys, xs = np.mgrid[0:height, 0:width].astype(np.float32) + 0.5
    side = _sector(xs - vx, ys - vy, _corner_angles(height, width, vp))
    central = np.abs(xs - vx) <= settings.front_box * width
    box = central & (np.abs(ys - vy) <= settings.front_box * height)
    side[side == _FRONT] = ABOVE
    side[box | (central & (side == _DOWN))] = _FRONT  # the VP box and the path below it
    horizontal = np.abs(xs - vx) / (width / 2.0)
    vertical = np.abs(ys - vy) / (height / 2.0)
    across = np.where((side == _LEFT) | (side == _RIGHT), horizontal, vertical)
    immediate = (across >= settings.immediate_fraction) & ~box & (side != ABOVE)
    return ZoneMap(side=side, immediate=immediate)


def locate(
    x: float,
    y: float,
    height: int,
    width: int,
    vp: tuple[float, float],
    settings: ZoneSettings = ZoneSettings(),
) -> tuple[Side, Region]:
    """Side and region of one pixel (e.g. an OCR box centre)."""
    vx, vy = vp
    sector = int(_sector(np.array([x - vx]), np.array([y - vy]), _corner_angles(height, width, vp))[0])
    central = abs(x - vx) <= settings.front_box * width
    if (central and abs(y - vy) <= settings.front_box * height) or sector == _FRONT:
        return "front", "distant"
    if central and sector == _DOWN:
        sector = _FRONT
    across = abs(x - vx) / (width / 2.0) if sector in (_LEFT, _RIGHT) else abs(y - vy) / (height / 2.0)
    return SIDES[sector], ("immediate" if across >= settings.immediate_fraction else "distant")


def spatial_facts(
    labels: np.ndarray,
    camera: CameraName,
    vp: tuple[float, float],
    settings: ZoneSettings = ZoneSettings(),
    names: Mapping[int, str] = ade20k.NAMES,
) -> list[SpatialFact]:
    """Every named class present in each zone x region, with its coverage share."""
    step = max(1, settings.stride)
    labels = labels[::step, ::step]
    height, width = labels.shape
    zmap = zone_map(height, width, (vp[0] / step, vp[1] / step), settings)
    facts: list[SpatialFact] = []
    for side_index, side in enumerate(SIDES):
        in_side = zmap.side == side_index
        for region in REGIONS:
            cell = in_side & (zmap.immediate if region == "immediate" else ~zmap.immediate)
            total = int(cell.sum())
            if total == 0:
                continue
            counts = np.bincount(labels[cell].ravel(), minlength=256)
            for class_id in np.flatnonzero(counts):
                if class_id in settings.ignored or class_id not in names:
                    continue
                coverage = counts[class_id] / total
                if coverage >= settings.min_coverage:
                    facts.append(
                        SpatialFact(
                            label=names[int(class_id)][:64],
                            camera=camera,
                            side=side,
                            region=region,
                            coverage=round(float(coverage), 4),
                        )
                    )
    return facts
