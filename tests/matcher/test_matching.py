"""Vision-Condition Matching on hand-written tables and scenes, structured and literal."""

from __future__ import annotations

import pytest

from iros.matcher.embedding import CachedEmbedder, cosine_matrix
from iros.matcher.matching import compile_table, match_literal, match_scene, match_structured, robot_direction
from iros.shared.messages import OcrText, SceneDescription
from tests.matcher.scenes import (
    BACK,
    FORWARD,
    IDLE,
    LEFT,
    RIGHT,
    TURNS,
    corridor,
    dead_end,
    fact,
    left_corner,
    ocr,
    scene,
    t_junction,
    table,
    walls,
)

pytestmark = pytest.mark.unit
THRESHOLD = 0.6


def test_straight_corridor_is_a_unique_forward(minilm: CachedEmbedder) -> None:
    result = match_structured(corridor(), compile_table(TURNS, minilm), minilm, THRESHOLD)
    assert result.unique == FORWARD
    (matched,) = result.matched
    assert matched.condition.startswith("There is a floor on the front side")
    assert matched.sentence == "A floor is on the front side, distant."


def test_corner_is_a_unique_turn_toward_the_open_side(minilm: CachedEmbedder) -> None:
    result = match_structured(left_corner(), compile_table(TURNS, minilm), minilm, THRESHOLD)
    assert result.unique == LEFT
    assert all(s.action == LEFT for s in result.matched)


def test_junction_is_ambiguous_and_a_dead_end_matches_nothing(minilm: CachedEmbedder) -> None:
    compiled = compile_table(TURNS, minilm)
    junction = match_structured(t_junction(), compiled, minilm, THRESHOLD)
    assert junction.unique is None and set(junction.actions) == {LEFT, RIGHT}  # -> turnover
    nothing = match_structured(dead_end(), compiled, minilm, THRESHOLD)
    assert nothing.actions == () and nothing.unique is None  # -> turnover


def test_a_sign_listing_the_goal_decides_only_its_arrow(minilm: CachedEmbedder) -> None:
    signs = table(
        ("A sign listing room 306 with an arrow to the left.", LEFT),
        ("A sign listing room 306 with an arrow to the right.", RIGHT),
    )
    compiled = compile_table(signs, minilm)
    left = match_structured(t_junction(texts=[ocr("A301-A310 <-")]), compiled, minilm, THRESHOLD)
    assert left.unique == LEFT
    right = match_structured(t_junction(texts=[ocr("A301-A310 →")]), compiled, minilm, THRESHOLD)
    assert right.unique == RIGHT
    other_wing = match_structured(t_junction(texts=[ocr("A311-A320 <-")]), compiled, minilm, THRESHOLD)
    assert other_wing.unique is None


def test_dead_end_with_negated_openings(minilm: CachedEmbedder) -> None:
    rows = table(
        ("A wall is on the front side, immediate, and no hallway on the left or right.", BACK),
        ("A hallway opens on the left side.", LEFT),
    )
    compiled = compile_table(rows, minilm)
    assert match_structured(dead_end(), compiled, minilm, THRESHOLD).unique == BACK
    assert match_structured(left_corner(), compiled, minilm, THRESHOLD).unique == LEFT


def test_slivers_below_min_coverage_are_not_passages(minilm: CachedEmbedder) -> None:
    sliver = scene(
        9,
        [
            *walls(),
            fact("floor", "front", "front", "distant", 0.25),
            fact("floor", "left", "front", "immediate", 0.02),
        ],
    )
    compiled = compile_table(TURNS, minilm)
    assert match_structured(sliver, compiled, minilm, THRESHOLD, min_coverage=0.05).unique == FORWARD
    assert match_structured(sliver, compiled, minilm, THRESHOLD, min_coverage=0.0).unique is None


def test_open_vocabulary_landmark_uses_embedding_similarity(minilm: CachedEmbedder) -> None:
    rows = table(
        ("Stairs going up are on the right side.", RIGHT), ("An elevator is on the right side.", RIGHT)
    )
    compiled = compile_table(rows, minilm)
    with_stairs = scene(5, [*walls(), fact("stairs", "right", "front", "distant")])
    scored = match_structured(with_stairs, compiled, minilm, THRESHOLD)
    assert scored.scores[0].score == 1.0  # a known class: the slot decides
    assert 0.0 < scored.scores[1].score < 1.0  # "elevator" vs the labels seen on the right
    wrong_side = scene(6, [*walls(), fact("stairs", "left", "front", "distant")])
    assert match_structured(wrong_side, compiled, minilm, THRESHOLD).scores[0].score == 0.0


def test_literal_baseline_confuses_left_and_right(minilm: CachedEmbedder) -> None:
    """DESIGN.md §4, measured: whole-sentence cosine does not separate directions."""
    left_only = scene(7, [fact("floor", "front", "left", "immediate")])
    vectors = minilm.embed(
        [
            "A floor is on the left side, immediate.",
            "There is a floor on the left side.",
            "There is a floor on the right side.",
        ]
    )
    to_left, to_right = cosine_matrix(vectors[:1], vectors[1:])[0]
    assert to_left > 0.85 and to_right > 0.85 and abs(to_left - to_right) < 0.05

    compiled = compile_table(TURNS, minilm)
    literal = match_literal(left_only, compiled, minilm, 0.85)
    assert {LEFT, RIGHT} <= set(literal.actions)  # the right turn matches a floor on the left
    assert literal.unique is None
    structured = match_structured(left_only, compiled, minilm, 0.85)
    assert structured.unique == LEFT


def test_match_result_rethresholds_and_reports_matches(minilm: CachedEmbedder) -> None:
    compiled = compile_table(TURNS, minilm)
    result = match_scene(corridor(), compiled, minilm, 0.0, method="literal")
    strict = result.at(0.99)
    assert [s.score for s in strict.scores] == [s.score for s in result.scores]
    assert len(strict.matched) <= len(result.matched)
    matched = result.matched_conditions()
    assert matched and all(-1.0 <= m.score <= 1.0 for m in matched)
    assert "literal matching at 0.00" in result.summary()


def test_robot_direction_of_zones() -> None:
    assert robot_direction("front", "left") == "left"
    assert robot_direction("left", "front") == "left"
    assert robot_direction("left", "left") == "left"
    assert robot_direction("left", "right") is None  # looks back across the heading
    assert robot_direction("right", "front") == "right"
    assert robot_direction("right", "down") == "down"


def with_text(text: OcrText) -> SceneDescription:
    return corridor().model_copy(update={"texts": [text]})


def test_a_neighbouring_door_plate_is_not_the_goal(minilm: CachedEmbedder) -> None:
    # MiniLM puts '302' and '303' close together; a different number must never pass for the plate.
    plates = table(("The door plate '303' is close.", IDLE), ("There is a floor on the front side.", FORWARD))
    compiled = compile_table(plates, minilm)
    for misread in ("302", "301", "30", "3O2"):
        result = match_structured(with_text(ocr(misread, region="immediate")), compiled, minilm, THRESHOLD)
        assert result.unique == FORWARD, misread
    at_door = match_structured(with_text(ocr("303", region="immediate")), compiled, minilm, THRESHOLD)
    assert IDLE in at_door.actions
