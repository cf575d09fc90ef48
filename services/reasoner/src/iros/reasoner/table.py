"""Parse and validate the Condition-to-Action table the VLM writes (paper §4.2.1).

The prompt demands strict JSON ``{destination_text, goal_description, conditions: [{condition,
action}]}``; models often wrap it in a Markdown fence or add a sentence, so the first JSON
object in the text is taken. Anything that does not validate raises :class:`TableFormatError`
whose message names the field, so the retry loop (and the final error reply) can say why.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from iros.reasoner.actions import DEFAULT_TURN_DEGREES, allowed_action
from iros.shared.messages import Action, ConditionAction, ConditionActionTable

MIN_PAIRS = 6  # paper §6.4: the VLM wrote 6-9 condition-action pairs per trip
MAX_PAIRS = 9


class TableFormatError(ValueError):
    """Model output that is not a valid table; the message names the field and the problem."""


class _DraftPair(BaseModel):
    model_config = ConfigDict(extra="ignore")
    condition: str = Field(min_length=1, max_length=256)
    action: str = Field(min_length=1, max_length=32)


class _Draft(BaseModel):
    model_config = ConfigDict(extra="ignore")
    destination_text: str = Field(min_length=1, max_length=64)
    goal_description: str = Field(min_length=1, max_length=512)
    conditions: list[_DraftPair]

    @field_validator("destination_text", "goal_description")
    @classmethod
    def _not_blank(cls, value: str) -> str:
        if not value.strip():
            raise ValueError("is blank")
        return value.strip()


def first_json_object(text: str) -> str:
    """The first balanced ``{...}`` in ``text`` (string-aware), or raise TableFormatError."""
    start = text.find("{")
    if start < 0:
        raise TableFormatError('no JSON object in the output (expected {"destination_text": …})')
    depth = 0
    in_string = False
    escaped = False
    for i in range(start, len(text)):
        ch = text[i]
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch == "{":
            depth += 1
        elif ch == "}":
            depth -= 1
            if depth == 0:
                return text[start : i + 1]
    raise TableFormatError("the JSON object is not closed (output cut off?)")


def parse_table(
    text: str,
    *,
    request_id: str,
    goal_id: str,
    min_pairs: int = MIN_PAIRS,
    max_pairs: int = MAX_PAIRS,
    turn_degrees: Sequence[int] = DEFAULT_TURN_DEGREES,
    backend: str = "unknown",
    generation_s: float = 0.0,
) -> ConditionActionTable:
    """Model output -> validated ConditionActionTable, or raise TableFormatError."""
    raw = first_json_object(text)
    try:
        data = json.loads(raw)
    except json.JSONDecodeError as exc:
        raise TableFormatError(f"not valid JSON at character {exc.pos}: {exc.msg}") from None
    try:
        draft = _Draft.model_validate(data)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        field = ".".join(str(p) for p in error["loc"]) or "<root>"
        raise TableFormatError(f"field {field}: {error['msg']}") from None
    if not min_pairs <= len(draft.conditions) <= max_pairs:
        raise TableFormatError(
            f"field conditions: {len(draft.conditions)} pairs, expected {min_pairs}-{max_pairs}"
        )
    entries: list[ConditionAction] = []
    for i, pair in enumerate(draft.conditions):
        try:
            action = Action.parse(pair.action)
        except ValueError:
            raise TableFormatError(
                f"field conditions.{i}.action: {pair.action!r} is not an action "
                "(Forward, CW(N), CCW(N), TurnBack, Idle)"
            ) from None
        if not allowed_action(action, turn_degrees):
            raise TableFormatError(
                f"field conditions.{i}.action: {pair.action!r} is outside the action set "
                f"(turns of {list(turn_degrees)} degrees)"
            )
        entries.append(ConditionAction(condition=pair.condition.strip(), action=action))
    return ConditionActionTable(
        request_id=request_id,
        goal_id=goal_id,
        destination_text=draft.destination_text,
        goal_description=draft.goal_description,
        entries=entries,
        generation_s=generation_s,
        backend=backend,
    )


class TableGenerationFailed(RuntimeError):
    """Every try produced an invalid table; ``errors`` holds each try's reason."""

    def __init__(self, errors: list[str]) -> None:
        tries = len(errors)
        super().__init__(f"no valid Condition-to-Action table after {tries} tries; last error: {errors[-1]}")
        self.errors = errors


def generate_valid_table(
    generate: Callable[[int], str],
    parse: Callable[[str], ConditionActionTable],
    retries: int,
) -> tuple[ConditionActionTable, int]:
    """Call ``generate(attempt)`` until ``parse`` accepts its text, at most ``retries + 1``
    times (the paper regenerates until valid; bounded here so a reply always comes).
    Returns the table and the number of tries."""
    errors: list[str] = []
    for attempt in range(retries + 1):
        text = generate(attempt)
        try:
            return parse(text), attempt + 1
        except TableFormatError as exc:
            errors.append(str(exc))
    raise TableGenerationFailed(errors)
