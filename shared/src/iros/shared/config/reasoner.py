"""Settings of the reasoner service (System Two, paper §4.2)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from iros.shared.config.base import Fraction, ModelRef, Settings


class ReasonerSettings(Settings):
    backend: Literal["rules", "gemma3"] = Field(
        default="rules", description="offline rule-based reasoner, or the Gemma3 VLM"
    )
    model: ModelRef = ModelRef(repo_id="google/gemma-3-4b-it", dtype="bfloat16")
    token_budget: int = Field(
        default=150, ge=8, le=4096, description="Additional Thinking's maximum new tokens (paper: 150)"
    )
    suppress_from: Fraction = Field(
        default=0.8,
        description="share of the token budget after which non-action tokens are "
        "progressively suppressed (paper: ~80 %)",
    )
    table_retries: int = Field(default=3, ge=0, le=10, description="regenerations on a bad table")
    augment: bool = Field(default=True, description="put System One's sentences in the prompt")
