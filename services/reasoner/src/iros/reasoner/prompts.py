"""The prompts of System Two, rendered through the processor's own chat template.

Two prompts (paper §4.2): the Condition-to-Action table prompt (start images + goal, strict
JSON out) and the Additional Thinking prompt (goal, table, current images and — when
augmentation is on — System One's spatial and textual sentences, ending in ``ACTION: …``).
The thinking prompt is split into a static prefix (system prompt, goal, table, the views
heading) whose KV cache is reused across a trip's thinks, and a per-think suffix (images,
sentences).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from iros.reasoner.actions import ACTION_MARKER, DEFAULT_TURN_DEGREES, action_names
from iros.reasoner.table import MAX_PAIRS, MIN_PAIRS
from iros.shared.messages import ConditionActionTable, Goal

CAMERA_ORDER = ("left", "front", "right")


def action_set_text(turn_degrees: Sequence[int] = DEFAULT_TURN_DEGREES) -> str:
    return ", ".join(action_names(turn_degrees))


def system_prompt(turn_degrees: Sequence[int] = DEFAULT_TURN_DEGREES) -> str:
    return (
        "You are the navigation reasoner of an indoor mobile robot with three cameras "
        "(left, front, right). You choose the robot's next action to reach a goal inside a "
        "building without a map, reading signs and door plates as a person would. "
        f"The action set is: {action_set_text(turn_degrees)}. "
        "Forward follows the corridor; CW(N) turns right by N degrees; CCW(N) turns left by N "
        "degrees; TurnBack turns around; Idle means the goal is reached."
    )


def table_instruction(goal: Goal, cameras: Sequence[str], turn_degrees: Sequence[int]) -> str:
    views = ", ".join(cameras) if cameras else "no"
    example = {
        "destination_text": "306",
        "goal_description": "a door with the plate '306'",
        "conditions": [
            {"condition": "There is a floor on the front side.", "action": "Forward"},
            {"condition": "A sign with room 306 and an arrow to the right.", "action": "CW(90)"},
        ],
    }
    return (
        f"Goal: {goal.text}\n"
        f"The images are the robot's {views} camera views at the start of the trip.\n"
        "Anticipate the situations the robot will meet on the way (corridors, junctions, "
        "signs, door plates) and write a Condition-to-Action table.\n"
        f"Answer with JSON only, no other text, in exactly this form: {json.dumps(example)}\n"
        "Rules: destination_text is the text to read at the destination (e.g. the room "
        "number); goal_description describes what the destination looks like; conditions "
        f"has {MIN_PAIRS} to {MAX_PAIRS} pairs; each condition is one short sentence about what "
        f"the cameras see; each action is one of: {action_set_text(turn_degrees)}."
    )


def think_static_text(
    goal: Goal, table: ConditionActionTable | None, turn_degrees: Sequence[int], budget: int
) -> str:
    """Everything that stays the same across one trip's thinks: goal and table."""
    lines = [f"Goal: {goal.text}"]
    destination = goal.destination_text or (table.destination_text if table is not None else None)
    if destination:
        lines.append(f"Destination text: {destination}")
    if table is not None:
        lines.append(f"Goal description: {table.goal_description}")
        lines.append("Condition-to-Action rules for this trip:")
        lines += [f"- {entry.condition} -> {entry.action}" for entry in table.entries]
    lines.append(
        "The robot's quick matching could not decide on one action here, so think it through: "
        f"describe briefly what the views show and where the goal is likely to be (under "
        f"{budget} tokens), then end with one final line '{ACTION_MARKER} <action>' where "
        f"<action> is one of: {action_set_text(turn_degrees)}."
    )
    return "\n".join(lines)


def think_dynamic_text(sentences: Sequence[str], augment: bool) -> str:
    if not augment:
        return "Decide the next action."
    if not sentences:
        return "System One saw nothing it could describe.\nDecide the next action."
    cues = "\n".join(f"- {s}" for s in sentences)
    return f"System One's spatial and textual observations:\n{cues}\nDecide the next action."


def _messages(system: str, parts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [
        {"role": "system", "content": [{"type": "text", "text": system}]},
        {"role": "user", "content": parts},
    ]


def render(processor: Any, messages: list[dict[str, Any]]) -> str:
    """The prompt text by the processor's chat template (model-agnostic), generation cue on."""
    return processor.apply_chat_template(messages, tokenize=False, add_generation_prompt=True)


def table_prompt(
    processor: Any, goal: Goal, cameras: Sequence[str], turn_degrees: Sequence[int] = DEFAULT_TURN_DEGREES
) -> str:
    parts: list[dict[str, Any]] = [{"type": "image"} for _ in cameras]
    parts.append({"type": "text", "text": table_instruction(goal, cameras, turn_degrees)})
    return render(processor, _messages(system_prompt(turn_degrees), parts))


@dataclass(frozen=True)
class ThinkPrompt:
    """The thinking prompt, split where the per-think part starts."""

    prefix: str  # system prompt + goal + table + views heading: the same across a trip's thinks
    suffix: str  # images and System One's sentences
    n_images: int

    @property
    def text(self) -> str:
        return self.prefix + self.suffix


def think_prompt(
    processor: Any,
    goal: Goal,
    table: ConditionActionTable | None,
    sentences: Sequence[str],
    *,
    cameras: Sequence[str],
    augment: bool = True,
    turn_degrees: Sequence[int] = DEFAULT_TURN_DEGREES,
    budget: int = 150,
) -> ThinkPrompt:
    static = think_static_text(goal, table, turn_degrees, budget)
    views = views_heading(cameras)
    parts: list[dict[str, Any]] = [{"type": "text", "text": static}]
    if cameras:
        parts.append({"type": "text", "text": views})
        parts += [{"type": "image"} for _ in cameras]
    parts.append({"type": "text", "text": think_dynamic_text(sentences, augment)})
    rendered = render(processor, _messages(system_prompt(turn_degrees), parts))
    at = rendered.find(static)
    if at < 0:
        raise ValueError("the chat template rewrote the prompt text; cannot split off the static prefix")
    cut = at + len(static)
    # The views heading is as static as the goal (it names the configured cameras), so it
    # joins the reusable prefix when the template renders it right after the static text
    # (Gemma3's does): ~10 fewer tokens to prefill per think, the same text for the model.
    if views and rendered.startswith(views, cut):
        cut += len(views)
    return ThinkPrompt(prefix=rendered[:cut], suffix=rendered[cut:], n_images=len(cameras))


def views_heading(cameras: Sequence[str]) -> str:
    return "Current views (" + ", ".join(cameras) + "):" if cameras else ""
