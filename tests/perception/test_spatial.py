"""Vanishing points and zone sentences on corridors whose geometry the test knows."""

from __future__ import annotations

import math

import numpy as np
import pytest

from iros.perception.describe import dedup_texts
from iros.perception.vanishing import VpSettings, detect_from_lines, floor_centre, vanishing_point
from iros.perception.zones import ABOVE, ZoneSettings, locate, spatial_facts, zone_map
from iros.shared import ade20k
from iros.shared.messages import OcrText

from .corridor_scenes import junction, render, straight_corridor

pytestmark = pytest.mark.unit


def _floor_sentences(plan, x: float, camera: str = "front", yaw: float = 0.0) -> set[str]:
    view = render(plan, x, 0.0, yaw)
    vp = vanishing_point(view.rgb, view.labels)
    return {f.sentence() for f in spatial_facts(view.labels, camera, (vp.x, vp.y)) if f.label == "floor"}


def test_vanishing_point_error_on_corridors_is_small() -> None:
    errors = []
    for plan in (straight_corridor(), junction(at=6.0), junction(at=8.0, left=False, right=True)):
        for x in (0.0, 1.5, 3.0, 4.5):
            for yaw in (-20.0, -8.0, 0.0, 5.0, 15.0):
                view = render(plan, x, 0.15, yaw, seed=int(x * 10 + yaw + 100))
                vp = detect_from_lines(np.asarray(view.rgb.mean(axis=2), np.uint8))
                truth = view.vanishing_point
                assert truth is not None
                errors.append(math.inf if vp is None else math.hypot(vp.x - truth[0], vp.y - truth[1]))
    errors_arr = np.array(errors)
    assert np.median(errors_arr) < 3.0, np.median(errors_arr)  # pixels, on 320x240
    assert np.mean(errors_arr < 10.0) >= 0.85


def test_no_lines_falls_back_to_the_floor_centre_then_the_image_centre() -> None:
    blank = np.full((240, 320, 3), 128, np.uint8)
    assert detect_from_lines(blank[..., 0]) is None
    labels = np.full((240, 320), ade20k.WALL, np.uint8)
    labels[150:, 100:220] = ade20k.FLOOR
    vp = vanishing_point(blank, labels)
    assert vp.source == "floor" and abs(vp.x - 160) < 2 and abs(vp.y - 150) < 3
    centre = vanishing_point(blank, None)
    assert (centre.source, centre.x, centre.y) == ("centre", 160.0, 120.0)
    assert floor_centre(np.zeros((10, 10), np.uint8) + ade20k.WALL) is None


def test_zone_map_splits_the_view_along_rays_to_the_vp() -> None:
    zmap = zone_map(240, 320, (160.0, 120.0))
    assert zmap.side[235, 100] == 3  # down: the floor beside the robot's path
    assert zmap.side[120, 5] == 1 and zmap.side[120, 315] == 2  # left / right
    assert zmap.side[120, 160] == 0 and zmap.side[235, 160] == 0  # the VP box and the path below it
    assert zmap.side[5, 160] == ABOVE and zmap.side[235, 40] == 3  # above: no facts; floor beside the path
    assert zmap.immediate[235, 160] and not zmap.immediate[125, 160] and not zmap.immediate[5, 160]
    assert locate(10.0, 120.0, 240, 320, (160.0, 120.0)) == ("left", "immediate")
    assert locate(170.0, 125.0, 240, 320, (160.0, 120.0)) == ("front", "distant")
    assert locate(160.0, 5.0, 240, 320, (160.0, 120.0)) == ("front", "distant")  # a sign up ahead
    assert locate(160.0, 235.0, 240, 320, (160.0, 120.0)) == ("front", "immediate")  # on the path


def test_a_vp_outside_the_image_still_gives_zones() -> None:
    zmap = zone_map(240, 320, (437.0, 120.0))  # a left camera at +60 deg sees the VP off its right edge
    sides = set(np.unique(zmap.side).tolist())
    assert {1, 3} <= sides  # left wall and floor are still told apart


@pytest.mark.parametrize("side", ["left", "right"])
def test_a_side_branch_ahead_yields_a_floor_sentence_on_that_side(side: str) -> None:
    branch = junction(at=6.0, left=side == "left", right=side == "right")
    near = _floor_sentences(branch, 5.0)
    assert f"A floor is on the {side} side, immediate." in near
    other = "right" if side == "left" else "left"
    assert not any(f"on the {other} side" in s for s in near)
    assert not any(
        "on the left side" in s or "on the right side" in s
        for s in _floor_sentences(straight_corridor(), 5.0)
    )


def test_straight_corridor_sentences_name_the_floor_ahead_and_walls_on_both_sides() -> None:
    view = render(straight_corridor(), 3.0, 0.0, 0.0)
    vp = vanishing_point(view.rgb, view.labels)
    sentences = {f.sentence() for f in spatial_facts(view.labels, "front", (vp.x, vp.y))}
    assert "A floor is on the down side, immediate." in sentences
    assert "A wall is on the left side, immediate." in sentences
    assert "A wall is on the right side, immediate." in sentences
    assert not any("ceiling" in s for s in sentences)  # ignored: says nothing about where to go


def test_conservative_tagging_reports_a_class_at_the_minimum_coverage_only() -> None:
    labels = np.full((100, 100), ade20k.WALL, np.uint8)
    labels[95:, :4] = ade20k.DOOR  # a sliver in the lower-left corner
    loose = {f.label for f in spatial_facts(labels, "front", (50.0, 50.0), ZoneSettings(min_coverage=0.005))}
    strict = {f.label for f in spatial_facts(labels, "front", (50.0, 50.0), ZoneSettings(min_coverage=0.2))}
    assert "door" in loose and "door" not in strict


def test_ocr_texts_seen_by_two_cameras_are_kept_once_with_the_best_reading() -> None:
    box = (0.1, 0.1, 0.3, 0.2)
    texts = [
        OcrText(text="A301-A310 ←", camera="left", box=box, confidence=0.7),
        OcrText(text="a301 - a310 ←", camera="front", box=box, confidence=0.9),
        OcrText(text="306", camera="right", box=box, confidence=0.8),
    ]
    kept = dedup_texts(texts)
    assert [(t.text, t.camera) for t in kept] == [("a301 - a310 ←", "front"), ("306", "right")]


def test_vp_settings_require_enough_agreeing_lines() -> None:
    view = render(straight_corridor(), 2.0, 0.0, 0.0)
    gray = np.asarray(view.rgb.mean(axis=2), np.uint8)
    assert detect_from_lines(gray) is not None
    assert detect_from_lines(gray, VpSettings(min_inliers=500)) is None


@pytest.mark.unit
def test_a_vanishing_point_carries_over_a_rigid_rig() -> None:
    from iros.perception.vanishing import VanishingPoint, rig_consistent, rig_vanishing_point
    from iros.shared.messages import Intrinsics

    cam = Intrinsics(fx=160.0, fy=160.0, cx=160.0, cy=120.0)  # 320x240, 90° horizontal FOV
    ahead = VanishingPoint(160.0, 120.0, "lines", 10, 0.8)
    left = rig_vanishing_point(ahead, cam, 0.0, cam, 60.0)
    right = rig_vanishing_point(ahead, cam, 0.0, cam, -60.0)
    assert left is not None and right is not None and left.source == "rig"
    # the heading lies 60° to the right of the left camera's axis: 160 + 160 tan 60° px
    assert left.x == pytest.approx(160.0 + 160.0 * math.tan(math.radians(60.0)))
    assert right.x == pytest.approx(160.0 - 160.0 * math.tan(math.radians(60.0)))
    assert left.y == pytest.approx(120.0)
    # a VP 20° to the right of the front axis: the right camera (yaw -60) sees it 40° left of its axis
    turned = VanishingPoint(160.0 + 160.0 * math.tan(math.radians(20.0)), 120.0, "lines")
    r = rig_vanishing_point(turned, cam, 0.0, cam, -60.0)
    assert r is not None and r.x == pytest.approx(160.0 - 160.0 * math.tan(math.radians(40.0)))
    assert rig_vanishing_point(ahead, cam, 0.0, cam, 120.0) is None  # behind that camera
    # only a line-based front VP is carried over; otherwise each camera keeps its own
    from iros.shared.images import camera_image

    black = np.zeros((240, 320, 3), np.uint8)
    rig = {
        "front": camera_image("front", black),
        "left": camera_image("left", black, yaw_deg=60.0),
    }
    own = {"front": VanishingPoint(100.0, 120.0, "floor"), "left": VanishingPoint(5.0, 5.0, "lines")}
    assert rig_consistent(own, rig) == own
    lined = {**own, "front": VanishingPoint(160.0, 120.0, "lines")}
    carried = rig_consistent(lined, rig)
    assert carried["front"] == lined["front"] and carried["left"].source == "rig"
    assert carried["left"].x == pytest.approx(160.0 + 160.0 * math.tan(math.radians(60.0)))
