"""The final-answer grammar and the Condition-to-Action table parser."""

from __future__ import annotations

import json

import pytest

from iros.reasoner.actions import final_action_end, final_answers, find_final_action
from iros.reasoner.table import TableFormatError, TableGenerationFailed, generate_valid_table, parse_table
from iros.shared.messages import Action, ActionKind

pytestmark = pytest.mark.unit


def test_final_action_is_found_after_reasoning_text() -> None:
    text = "The sign on the front camera lists 301-310 with a left arrow.\nACTION: CCW(90)\nmore"
    assert find_final_action(text) == Action(kind=ActionKind.CCW, degrees=90.0)
    assert text[: final_action_end(text)].endswith("CCW(90)")


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("ACTION: Forward", Action(kind=ActionKind.FORWARD)),
        ("action: turn back", Action(kind=ActionKind.TURN_BACK)),
        ("ACTION:CW(45)", Action(kind=ActionKind.CW, degrees=45.0)),
        ("ACTION: Idle", Action(kind=ActionKind.IDLE)),
    ],
)
def test_final_action_spellings(text: str, expected: Action) -> None:
    assert find_final_action(text) == expected


def test_incomplete_or_invalid_answers_are_not_actions() -> None:
    assert find_final_action("I think we should go ACTION: CW(") is None
    assert find_final_action("ACTION: Hold") is None  # Hold is the system's, not the VLM's
    assert find_final_action("ACTION: CW(0) then ACTION: CW(90)") == Action(kind=ActionKind.CW, degrees=90.0)


def test_every_final_answer_parses_to_its_action() -> None:
    answers = final_answers((45, 90))
    assert len(answers) == 7
    for answer in answers:
        assert find_final_action(answer) is not None


def _table_json(n: int = 6, action: str = "Forward", **over: object) -> str:
    data = {
        "destination_text": "306",
        "goal_description": "a door with the plate 306",
        "conditions": [{"condition": f"condition {i}", "action": action} for i in range(n)],
    }
    data.update(over)
    return json.dumps(data)


def test_valid_table_inside_a_markdown_fence() -> None:
    text = "Here is the table:\n```json\n" + _table_json(7, "CW(90)") + "\n```"
    table = parse_table(text, request_id="r1", goal_id="g1", backend="gemma3")
    assert table.destination_text == "306"
    assert len(table.entries) == 7
    assert table.entries[0].action == Action(kind=ActionKind.CW, degrees=90.0)


@pytest.mark.parametrize(
    ("text", "names"),
    [
        ("no json at all", "no JSON object"),
        ('{"destination_text": "306", ', "not closed"),
        ("{'destination_text': 306}", "not valid JSON"),
        (_table_json(5), "5 pairs, expected 6-9"),
        (_table_json(10), "10 pairs"),
        (_table_json(6, "Jump"), "conditions.0.action"),
        (_table_json(6, "CW(30)"), "outside the action set"),
        (_table_json(6, destination_text=" "), "destination_text"),
        (json.dumps({"destination_text": "306", "conditions": []}), "goal_description"),
    ],
)
def test_bad_tables_are_rejected_with_the_field_named(text: str, names: str) -> None:
    with pytest.raises(TableFormatError, match=names):
        parse_table(text, request_id="r", goal_id="g")


def test_retries_until_valid_then_stops() -> None:
    outputs = ["garbage", _table_json(3), _table_json(8)]
    tries: list[int] = []

    def generate(attempt: int) -> str:
        tries.append(attempt)
        return outputs[attempt]

    table, count = generate_valid_table(generate, lambda t: parse_table(t, request_id="r", goal_id="g"), 3)
    assert count == 3 and tries == [0, 1, 2]
    assert len(table.entries) == 8


def test_retries_are_bounded_and_the_error_says_why() -> None:
    calls: list[int] = []

    def generate(attempt: int) -> str:
        calls.append(attempt)
        return "not a table"

    with pytest.raises(TableGenerationFailed, match="after 3 tries; last error: no JSON object") as info:
        generate_valid_table(generate, lambda t: parse_table(t, request_id="r", goal_id="g"), 2)
    assert calls == [0, 1, 2]
    assert len(info.value.errors) == 3
