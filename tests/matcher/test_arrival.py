"""Destination Arrival Checking: similarity AND the destination text."""

from __future__ import annotations

import pytest

from iros.matcher.arrival import check_arrival, destination_from_goal, text_contains
from tests.matcher.scenes import corridor, ocr, scene, walls

pytestmark = pytest.mark.unit


def test_similarity_without_the_text_is_not_arrival() -> None:
    looks_like_it = corridor().model_copy(update={"goal_similarity": 0.97})
    check = check_arrival(looks_like_it, "306", threshold=0.8)
    assert not check.arrived
    assert "did not read '306'" in check.reason


def test_text_and_similarity_over_threshold_is_arrival() -> None:
    plate = scene(3, walls(), [ocr("Room 306", region="immediate")], goal_similarity=0.85)
    check = check_arrival(plate, "306", threshold=0.8)
    assert check.arrived and check.text is not None and check.text.text == "Room 306"
    low = plate.model_copy(update={"goal_similarity": 0.79})
    assert not check_arrival(low, "306", threshold=0.8).arrived


def test_offline_encoder_rests_on_text_and_its_position() -> None:
    close = scene(4, walls(), [ocr("306", region="immediate")])
    check = check_arrival(close, "306", threshold=0.8)
    assert check.arrived and check.similarity is None
    assert "OCR text alone" in check.reason and "offline encoder" in check.reason
    far = scene(5, walls(), [ocr("306", region="distant")])
    assert not check_arrival(far, "306", threshold=0.8).arrived
    beside = scene(6, walls(), [ocr("306", camera="left", side="left", region="immediate")])
    assert check_arrival(beside, "306", threshold=0.8).arrived  # a plate on the side wall, at the door
    front_only = check_arrival(beside, "306", threshold=0.8, offline_cameras=("front",))
    assert not front_only.arrived and "read '306' elsewhere" in front_only.reason


def test_other_rooms_and_ranges_are_not_the_destination() -> None:
    assert text_contains("Room 306", "306")
    assert not text_contains("3061", "306")
    assert not text_contains("A301-A310 <-", "306")
    assert not text_contains("304-306", "306")  # a sign's range points the way; it is not the door
    assert not text_contains("305-307 <-", "306") and text_contains("A-306", "A-306")
    assert not text_contains("306->", "306") and not text_contains("<- 306", "306")
    signs = scene(7, walls(), [ocr("A301-A310 <-", region="immediate"), ocr("307", region="immediate")])
    assert not check_arrival(signs, "306", threshold=0.8).arrived


def test_destination_from_goal_text() -> None:
    assert destination_from_goal("go to room 306") == "306"
    assert destination_from_goal("Go to Room A306, please") == "A306"
    assert destination_from_goal("find the kitchen") is None
