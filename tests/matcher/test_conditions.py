"""Conditions as the reasoner and the VLM write them, read into slots."""

from __future__ import annotations

import pytest

from iros.matcher.conditions import normalise_text, parse_condition, room_in_range, split_arrow

pytestmark = pytest.mark.unit


def test_side_class_and_region_are_read() -> None:
    (clause,) = parse_condition("A wall is on the front side, immediate.").clauses
    assert clause.labels == {"wall"} and clause.sides == ("front",) and clause.region == "immediate"
    (clause,) = parse_condition("There is a floor on the left side.").clauses
    assert clause.labels == {"floor"} and clause.sides == ("left",) and clause.region is None


def test_hallway_words_mean_floor_and_straight_means_front() -> None:
    (clause,) = parse_condition("A straight hallway on the front side.").clauses
    assert clause.labels == {"floor"} and clause.sides == ("front",)
    (clause,) = parse_condition("The corridor continues ahead, distant").clauses
    assert clause.labels == {"floor"} and clause.sides == ("front",) and clause.region == "distant"


def test_both_sides_are_needed_unless_or() -> None:
    (both,) = parse_condition("A hallway opens on the left and right sides.").clauses
    assert both.sides == ("left", "right") and not both.any_side
    (either,) = parse_condition("A hallway on the left or right side").clauses
    assert either.any_side


def test_negation_and_conjunction() -> None:
    wall, floor = parse_condition(
        "A wall is on the front side, immediate, and no hallway on the left or right."
    ).clauses
    assert wall.labels == {"wall"} and not wall.negated
    assert floor.labels == {"floor"} and floor.negated and floor.sides == ("left", "right")


def test_sign_conditions_become_text_cues_with_arrows() -> None:
    parsed = parse_condition("A sign listing room 306 with an arrow to the left.")
    assert parsed.clauses == ()
    (cue,) = parsed.cues
    assert cue.text == "306" and cue.arrow == "left"
    (cue,) = parse_condition("A sign reading 'A301-A310 →' is on the right").cues
    assert cue.text == "A301-A310" and cue.arrow == "right" and cue.sides == ("right",)
    (cue,) = parse_condition("The door plate '306' is close.").cues
    assert cue.text == "306" and cue.arrow is None and cue.region == "immediate"


def test_unknown_landmark_is_open_vocabulary_and_unparsed_falls_back() -> None:
    (clause,) = parse_condition("An elevator is on the right side").clauses
    assert clause.labels is None and clause.subject == "elevator" and clause.sides == ("right",)
    assert not parse_condition("Something looks promising").structured


def test_text_helpers() -> None:
    assert split_arrow("A301-A310 <-") == ("A301-A310", "left")
    assert split_arrow("EXIT") == ("EXIT", None)
    assert normalise_text("Room  306!") == "room 306"
    assert room_in_range(("", 306), "A301-A310")
    assert room_in_range(("A", 306), "A301 - A310")
    assert not room_in_range(("B", 306), "A301-A310")
    assert not room_in_range(("", 306), "A311-A320")
