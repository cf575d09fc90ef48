"""The thinking prompt's reusable prefix: everything static, the same text for the model."""

from __future__ import annotations

from typing import Any

import pytest

from iros.reasoner.actions import DEFAULT_TURN_DEGREES
from iros.reasoner.prompts import (
    _messages,
    render,
    system_prompt,
    think_dynamic_text,
    think_prompt,
    think_static_text,
    views_heading,
)
from tests.reasoner.scenes import GOAL, t_junction

pytestmark = pytest.mark.unit

CAMERAS = ["left", "front", "right"]


def test_the_views_heading_is_part_of_the_reusable_prefix(tiny_vlm: Any) -> None:
    processor = tiny_vlm.processor
    sentences = t_junction("A301-A310 <-").sentences()
    prompt = think_prompt(processor, GOAL, None, sentences, cameras=CAMERAS, budget=150)
    assert prompt.prefix.endswith(views_heading(CAMERAS))
    assert "Current views" not in prompt.suffix
    # The per-think part starts with the first image: nothing static is prefilled per think.
    assert prompt.suffix.lstrip().startswith("<start_of_image>")
    # Another think of the same trip (other sentences) shares the prefix exactly.
    other = think_prompt(processor, GOAL, None, ["A wall is on the left side, near."], cameras=CAMERAS)
    assert other.prefix == prompt.prefix and other.suffix != prompt.suffix


def test_the_split_does_not_change_the_prompt_text(tiny_vlm: Any) -> None:
    processor = tiny_vlm.processor
    sentences = t_junction("A301-A310 <-").sentences()
    prompt = think_prompt(processor, GOAL, None, sentences, cameras=CAMERAS, budget=150)
    parts: list[dict[str, Any]] = [
        {"type": "text", "text": think_static_text(GOAL, None, DEFAULT_TURN_DEGREES, 150)},
        {"type": "text", "text": views_heading(CAMERAS)},
        *({"type": "image"} for _ in CAMERAS),
        {"type": "text", "text": think_dynamic_text(sentences, True)},
    ]
    assert prompt.text == render(processor, _messages(system_prompt(), parts))


def test_without_cameras_there_is_no_heading(tiny_vlm: Any) -> None:
    prompt = think_prompt(tiny_vlm.processor, GOAL, None, [], cameras=[])
    assert views_heading([]) == "" and "Current views" not in prompt.text
