from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from iros.executor.vp_tracker import (
    HAS_LSD,
    Pinhole,
    TrackerState,
    VpTrack,
    analyse_front,
    detect_segments,
    select_track,
    update_tracks,
    vp_candidates,
)
from iros.shared.config.executor import VpTrackerSettings

from .helpers import candidate

pytestmark = pytest.mark.unit

W, H = 640, 480
CAM = Pinhole(320.0, 320.0, 320.0, 240.0, W, H)
S = VpTrackerSettings()


def converging(
    vp: tuple[float, float], starts: list[tuple[float, float]], frac: float = 0.6
) -> list[list[float]]:
    """Segments from ``starts`` running ``frac`` of the way toward ``vp`` (never reaching it)."""
    segs = []
    for x, y in starts:
        segs.append([x, y, x + frac * (vp[0] - x), y + frac * (vp[1] - y)])
    return segs


CORNERS = [(0, 480), (640, 480), (0, 0), (640, 0), (0, 330), (640, 360), (0, 120), (640, 90)]


def test_one_corridor_gives_its_vanishing_point() -> None:
    cands = vp_candidates(np.array(converging((400.0, 220.0), CORNERS)), CAM, S)
    assert len(cands) == 1
    assert cands[0].x == pytest.approx(400.0, abs=1.0)
    assert cands[0].y == pytest.approx(220.0, abs=1.0)
    assert cands[0].bearing == pytest.approx(math.atan2(320.0 - 400.0, 320.0), abs=0.01)
    assert cands[0].inliers == len(CORNERS)


def test_a_junction_gives_two_candidates_with_their_own_segments() -> None:
    left = converging((120.0, 240.0), [(0, 480), (0, 0), (0, 400), (0, 60)], frac=0.7)
    right = converging((560.0, 235.0), [(640, 480), (640, 0), (640, 420), (640, 40)], frac=0.7)
    cands = vp_candidates(np.array(left + right), CAM, S)
    xs = sorted(round(c.x) for c in cands)
    assert len(cands) == 2
    assert xs[0] == pytest.approx(120, abs=2) and xs[1] == pytest.approx(560, abs=2)


def test_clutter_does_not_move_or_multiply_the_vanishing_point() -> None:
    rng = np.random.default_rng(3)
    clutter = []
    for _ in range(25):  # short random segments, the way texture and posters look
        x, y = rng.uniform(0, W), rng.uniform(0, H)
        a = rng.uniform(0, math.pi)
        clutter.append([x, y, x + 30 * math.cos(a), y + 30 * math.sin(a)])
    horizontals = [[50, 100, 600, 102], [20, 400, 620, 398], [300, 0, 301, 480]]  # meet at infinity
    segs = np.array(converging((300.0, 250.0), CORNERS) + clutter + horizontals)
    cands = vp_candidates(segs, CAM, S)
    assert cands, "the corridor's VP was lost in clutter"
    assert cands[0].x == pytest.approx(300.0, abs=3.0)
    assert cands[0].y == pytest.approx(250.0, abs=3.0)
    assert all(c.score < cands[0].score for c in cands[1:])


def test_nothing_convergent_gives_no_candidate() -> None:
    parallel = [[0, y, 640, y + 80] for y in range(0, 400, 40)]  # all the same direction
    assert vp_candidates(np.array(parallel, dtype=float), CAM, S) == []
    assert vp_candidates(np.zeros((0, 4)), CAM, S) == []
    assert vp_candidates(np.array([[np.nan, 0, 1, 1]] * 5), CAM, S) == []


@pytest.mark.parametrize("detector", ["lsd", "hough"])
def test_detectors_find_the_vanishing_point_in_a_drawn_corridor(detector: str) -> None:
    if detector == "lsd" and not HAS_LSD:
        pytest.skip("this OpenCV build has no LineSegmentDetector")
    img = np.full((H, W, 3), 200, np.uint8)
    for x, y in CORNERS:
        cv2.line(img, (x, y), (250, 230), (40, 40, 40), 2)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    settings = S.model_copy(update={"detector": detector})
    assert len(detect_segments(gray, settings)) >= len(CORNERS)
    cands = analyse_front(img, CAM, settings)
    assert (
        cands and cands[0].x == pytest.approx(250.0, abs=4.0) and cands[0].y == pytest.approx(230.0, abs=4.0)
    )


# --------------------------------------------------------------------------- tracking


def track(*bearings_deg: float, hits: int = 5, first_seen: float = 0.0) -> TrackerState:
    tracks = tuple(
        VpTrack(i + 1, math.radians(b), 0.0, first_seen + i, first_seen + i, hits)
        for i, b in enumerate(bearings_deg)
    )
    return TrackerState(tracks, len(tracks) + 1, 5)


def test_selection_rules_follow_the_paper() -> None:
    state = track(10.0, -25.0, 30.0)  # ids 1, 2, 3; id 1 is the oldest
    assert select_track(state, "rightmost", S).id == 2  # CW: rightmost = smallest bearing
    assert select_track(state, "leftmost", S).id == 3  # CCW
    assert select_track(state, "oldest", S).id == 1  # Forward
    newest = select_track(state, "newest", S, born_after=0.5)  # TurnBack: only ids 2 and 3 qualify
    assert newest is not None and newest.id == 2  # the most central of the new ones


def test_unstable_tracks_are_never_selected() -> None:
    state = track(10.0, hits=S.stable_hits - 1)
    assert select_track(state, "oldest", S) is None


def test_tracks_keep_ids_and_age_while_the_robot_turns() -> None:
    state = TrackerState()
    bearing = 20.0
    for frame in range(6):
        state = update_tracks(
            state,
            [candidate(bearing)],
            now=frame * 0.2,
            settings=S,
            yaw_delta=math.radians(4.0) if frame else 0.0,
        )
        bearing -= 4.0  # the robot turns 4° left per frame: the VP slides right
    assert [t.id for t in state.tracks] == [1]
    only = state.tracks[0]
    assert only.hits == 6 and only.stable(S.stable_hits)
    assert only.age(1.0) == pytest.approx(1.0)


def test_a_jump_starts_a_new_track_and_the_old_one_expires() -> None:
    state = TrackerState()
    for frame in range(3):
        state = update_tracks(state, [candidate(0.0)], frame * 0.2, S)
    state = update_tracks(state, [candidate(35.0)], 0.6, S)
    assert {t.id for t in state.tracks} == {1, 2}
    for frame in range(S.max_misses + 1):
        state = update_tracks(state, [candidate(35.0)], 0.8 + frame * 0.2, S)
    assert [t.id for t in state.tracks] == [2]


def test_non_finite_candidates_are_ignored() -> None:
    bad = candidate(0.0)
    bad = type(bad)(math.nan, bad.y, math.nan, 0.0, 1.0, 5)
    assert update_tracks(TrackerState(), [bad], 0.0, S).tracks == ()
