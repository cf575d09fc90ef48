"""Vanishing-point candidates from line segments, tracked across front frames (paper §4.3).

Per frame: line segments (cv2 LSD where this OpenCV build has it, HoughLinesP on Canny
edges otherwise) vote for points. Every pairwise intersection of oblique segments is a
hypothesis; a hypothesis scores the summed length of the segments whose lines pass within
``inlier_deg`` of it (seen from the segment's midpoint). The best one is refined by least
squares over its inliers, its inliers are removed and the next is sought, so a junction
gives several candidates. Candidates become tracks with ids, ages and hit counts; the
executor picks among stable tracks by the paper's rules (CW: rightmost, CCW: leftmost,
Forward: oldest stable, TurnBack: a newly stable one after the rotation).

Angles are in radians, counter-clockwise positive: a VP left of the optical centre has a
positive bearing, so "rightmost" is the smallest bearing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Literal

import cv2
import numpy as np

from iros.shared.config.executor import VpTrackerSettings

SelectionRule = Literal["rightmost", "leftmost", "oldest", "newest"]

HAS_LSD = hasattr(cv2, "createLineSegmentDetector")


@dataclass(frozen=True)
class Pinhole:
    """The intrinsics the tracker needs (pixels)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def scaled(self, factor: float) -> Pinhole:
        return Pinhole(
            self.fx * factor,
            self.fy * factor,
            self.cx * factor,
            self.cy * factor,
            max(1, round(self.width * factor)),
            max(1, round(self.height * factor)),
        )

    @property
    def half_hfov(self) -> float:
        return math.atan2(self.width / 2.0, self.fx)

    def bearing(self, x: float) -> float:
        return math.atan2(self.cx - x, self.fx)

    def elevation(self, y: float) -> float:
        return math.atan2(self.cy - y, self.fy)


@dataclass(frozen=True)
class VpCandidate:
    """One vanishing point found in one frame."""

    x: float
    y: float
    bearing: float
    elevation: float
    score: float  # summed inlier segment length, in image widths
    inliers: int


# --------------------------------------------------------------------------- segments


def detect_segments(gray: np.ndarray, settings: VpTrackerSettings) -> np.ndarray:
    """Line segments of a uint8 grey image as an (N, 4) float64 array of x1, y1, x2, y2."""
    if gray.dtype != np.uint8 or gray.ndim != 2:
        raise ValueError(f"expected an HxW uint8 grey image, got {gray.dtype} {gray.shape}")
    min_len = settings.min_segment_frac * gray.shape[1]
    detector = settings.detector
    if detector == "auto":
        detector = "lsd" if HAS_LSD else "hough"
    if detector == "lsd":
        if not HAS_LSD:
            raise ValueError(
                "vp.detector = 'lsd' but this OpenCV build has no LineSegmentDetector; use 'hough'"
            )
        lines = cv2.createLineSegmentDetector().detect(gray)[0]
    else:
        edges = cv2.Canny(gray, 50, 150)
        lines = cv2.HoughLinesP(
            edges, 1.0, math.pi / 180.0, threshold=30, minLineLength=max(5, int(min_len)), maxLineGap=4
        )
    if lines is None or len(lines) == 0:
        return np.zeros((0, 4), dtype=np.float64)
    segs = np.asarray(lines, dtype=np.float64).reshape(-1, 4)
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    return segs[lengths >= min_len]


def _oblique(segs: np.ndarray, min_oblique_deg: float) -> np.ndarray:
    angle = np.degrees(np.arctan2(np.abs(segs[:, 3] - segs[:, 1]), np.abs(segs[:, 2] - segs[:, 0])))
    return (angle >= min_oblique_deg) & (angle <= 90.0 - min_oblique_deg)


def _inlier_matrix(points: np.ndarray, segs: np.ndarray, inlier_rad: float) -> np.ndarray:
    """(P, S) bool: segment s's line passes within inlier_rad of point p, p outside s."""
    mid = (segs[:, 0:2] + segs[:, 2:4]) / 2.0
    direction = segs[:, 2:4] - segs[:, 0:2]
    length = np.hypot(direction[:, 0], direction[:, 1])
    unit = direction / length[:, None]
    to_point = points[:, None, :] - mid[None, :, :]
    dist = np.hypot(to_point[..., 0], to_point[..., 1])
    cross = np.abs(to_point[..., 0] * unit[None, :, 1] - to_point[..., 1] * unit[None, :, 0])
    with np.errstate(invalid="ignore", divide="ignore"):
        angle = np.arcsin(np.clip(cross / dist, 0.0, 1.0))
    # A vanishing point lies beyond the segment's end, not on it.
    return (angle <= inlier_rad) & (dist > length[None, :] / 2.0)


def _refine(point: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Least-squares intersection of the segments' lines, weighted by length."""
    direction = segs[:, 2:4] - segs[:, 0:2]
    length = np.hypot(direction[:, 0], direction[:, 1])
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1) / length[:, None]
    offset = np.sum(normal * segs[:, 0:2], axis=1)
    a = (normal * length[:, None]).T @ normal
    b = (normal * length[:, None]).T @ offset
    if abs(np.linalg.det(a)) < 1e-9 * max(1.0, float(np.trace(a)) ** 2):
        return point
    refined = np.linalg.solve(a, b)
    return refined if np.all(np.isfinite(refined)) else point


def vp_candidates(segments: np.ndarray, camera: Pinhole, settings: VpTrackerSettings) -> list[VpCandidate]:
    """Vanishing-point candidates voted by ``segments`` (pixels of an image seen by ``camera``)."""
    segs = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    segs = segs[np.all(np.isfinite(segs), axis=1)]
    if len(segs) == 0:
        return []
    lengths = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    keep = _oblique(segs, settings.min_oblique_deg) & (lengths > 0.0)
    segs, lengths = segs[keep], lengths[keep]
    order = np.argsort(-lengths)[: settings.max_segments]
    segs, lengths = segs[order], lengths[order]
    if len(segs) < settings.min_inliers:
        return []
    ones = np.ones((len(segs), 1))
    lines = np.cross(np.hstack([segs[:, 0:2], ones]), np.hstack([segs[:, 2:4], ones]))
    i, j = np.triu_indices(len(segs), k=1)
    homog = np.cross(lines[i], lines[j])
    scale = np.hypot(lines[i, 0], lines[i, 1]) * np.hypot(lines[j, 0], lines[j, 1])
    finite = np.abs(homog[:, 2]) > 1e-6 * scale
    hyp = homog[finite, 0:2] / homog[finite, 2:3]
    max_elev = math.radians(settings.max_elevation_deg)
    max_x_off = camera.fx * math.tan(math.radians(80.0))
    near = (np.abs(hyp[:, 0] - camera.cx) <= max_x_off) & (
        np.abs(np.arctan2(camera.cy - hyp[:, 1], camera.fy)) <= max_elev
    )
    hyp = hyp[near]
    if len(hyp) == 0:
        return []
    inlier_rad = math.radians(settings.inlier_deg)
    inliers = _inlier_matrix(hyp, segs, inlier_rad)
    alive = np.ones(len(segs), dtype=bool)
    min_score = settings.min_score_frac * camera.width
    out: list[VpCandidate] = []
    while len(out) < settings.max_candidates:
        votes = inliers & alive[None, :]
        scores = votes.astype(np.float64) @ lengths
        best = int(np.argmax(scores))
        if scores[best] < min_score or votes[best].sum() < settings.min_inliers:
            break
        members = votes[best]
        point = _refine(hyp[best], segs[members])
        members = _inlier_matrix(point[None, :], segs, inlier_rad * 1.5)[0] & alive
        if members.sum() < settings.min_inliers:
            point, members = hyp[best], votes[best]
        score = float(lengths[members].sum())
        x, y = float(point[0]), float(point[1])
        elevation = camera.elevation(y)
        if abs(elevation) <= max_elev and score >= min_score:
            out.append(
                VpCandidate(x, y, camera.bearing(x), elevation, score / camera.width, int(members.sum()))
            )
        alive &= ~members
    return out


def analyse_front(rgb: np.ndarray, camera: Pinhole, settings: VpTrackerSettings) -> list[VpCandidate]:
    """Candidates of one front image (HxWx3 uint8), in the full image's pixel coordinates."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected HxWx3 RGB, got {rgb.shape}")
    factor = min(1.0, settings.analysis_width / rgb.shape[1])
    small = camera.scaled(factor)
    image = (
        rgb if factor == 1.0 else cv2.resize(rgb, (small.width, small.height), interpolation=cv2.INTER_AREA)
    )
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    candidates = vp_candidates(detect_segments(gray, settings), small, settings)
    return [replace(c, x=c.x / factor, y=c.y / factor) for c in candidates]


# --------------------------------------------------------------------------- tracking


@dataclass(frozen=True)
class VpTrack:
    """A vanishing point followed over frames."""

    id: int
    bearing: float
    elevation: float
    first_seen: float
    last_seen: float
    hits: int = 1
    misses: int = 0
    score: float = 0.0

    def stable(self, stable_hits: int) -> bool:
        return self.hits >= stable_hits and self.misses == 0

    def age(self, now: float) -> float:
        return now - self.first_seen


@dataclass(frozen=True)
class TrackerState:
    tracks: tuple[VpTrack, ...] = ()
    next_id: int = 1
    frames: int = 0

    def get(self, track_id: int | None) -> VpTrack | None:
        return next((t for t in self.tracks if t.id == track_id), None) if track_id is not None else None


def wrap_angle(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def rotate_candidates(candidates: Iterable[VpCandidate], yaw_delta: float) -> list[VpCandidate]:
    """Where a frame's VPs are after a rotation of the robot since the frame (CCW positive)."""
    return [replace(c, bearing=wrap_angle(c.bearing - yaw_delta)) for c in candidates]


def predict(state: TrackerState, yaw_delta: float) -> TrackerState:
    """Shift every track by a rotation of the robot (CCW positive) without a new frame."""
    if yaw_delta == 0.0:
        return state
    tracks = tuple(replace(t, bearing=wrap_angle(t.bearing - yaw_delta)) for t in state.tracks)
    return replace(state, tracks=tracks)


def update_tracks(
    state: TrackerState,
    candidates: Iterable[VpCandidate],
    now: float,
    settings: VpTrackerSettings,
    yaw_delta: float = 0.0,
) -> TrackerState:
    """Associate this frame's candidates with the tracks (after predicting the robot's yaw change)."""
    state = predict(state, yaw_delta)
    cands = [c for c in candidates if math.isfinite(c.bearing) and math.isfinite(c.elevation)]
    gate = math.radians(settings.match_deg)
    pairs = sorted(
        (abs(wrap_angle(c.bearing - t.bearing)) + 0.5 * abs(c.elevation - t.elevation), ti, ci)
        for ti, t in enumerate(state.tracks)
        for ci, c in enumerate(cands)
    )
    used_t: set[int] = set()
    used_c: set[int] = set()
    tracks: list[VpTrack] = []
    for cost, ti, ci in pairs:
        if cost > gate or ti in used_t or ci in used_c:
            continue
        used_t.add(ti)
        used_c.add(ci)
        t, c = state.tracks[ti], cands[ci]
        tracks.append(
            replace(
                t,
                bearing=c.bearing,
                elevation=c.elevation,
                last_seen=now,
                hits=t.hits + 1,
                misses=0,
                score=c.score,
            )
        )
    for ti, t in enumerate(state.tracks):
        if ti not in used_t and t.misses < settings.max_misses:
            tracks.append(replace(t, misses=t.misses + 1))
    next_id = state.next_id
    for ci, c in enumerate(cands):
        if ci not in used_c:
            tracks.append(VpTrack(next_id, c.bearing, c.elevation, now, now, 1, 0, c.score))
            next_id += 1
    tracks.sort(key=lambda t: t.id)
    return TrackerState(tuple(tracks), next_id, state.frames + 1)


def select_track(
    state: TrackerState,
    rule: SelectionRule,
    settings: VpTrackerSettings,
    *,
    born_after: float | None = None,
    max_abs_bearing: float | None = None,
) -> VpTrack | None:
    """The stable track chosen by ``rule`` (None when no stable track qualifies).

    rightmost (CW), leftmost (CCW), oldest (Forward), newest: the most central of the tracks
    first seen after ``born_after`` (TurnBack's "newly stable" VP).
    """
    pool = [t for t in state.tracks if t.stable(settings.stable_hits)]
    if born_after is not None:
        pool = [t for t in pool if t.first_seen > born_after]
    if max_abs_bearing is not None:
        pool = [t for t in pool if abs(t.bearing) <= max_abs_bearing]
    if not pool:
        return None
    if rule == "rightmost":
        return min(pool, key=lambda t: (t.bearing, t.id))
    if rule == "leftmost":
        return max(pool, key=lambda t: (t.bearing, -t.id))
    if rule == "oldest":
        return min(pool, key=lambda t: (t.first_seen, -t.score, t.id))
    if rule == "newest":
        return min(pool, key=lambda t: (abs(t.bearing), t.id))
    raise ValueError(f"unknown selection rule {rule!r}; use rightmost, leftmost, oldest or newest")
