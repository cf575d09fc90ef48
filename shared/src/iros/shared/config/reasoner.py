"""Settings of the reasoner service (System Two, paper §4.2)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from iros.shared.config.base import Fraction, ModelRef, Seconds, Settings

ReasonerCamera = Literal["left", "front", "right"]


class ReasonerSettings(Settings):
    backend: Literal["rules", "gemma3"] = Field(
        default="rules", description="offline rule-based reasoner, or the Gemma3 VLM"
    )
    model: ModelRef = ModelRef(repo_id="google/gemma-3-4b-it", dtype="bfloat16")
    quantization: Literal["none", "8bit", "4bit"] = Field(
        default="none", description="load the VLM quantised with bitsandbytes (CUDA only)"
    )
    token_budget: int = Field(
        default=150, ge=8, le=4096, description="Additional Thinking's maximum new tokens (paper: 150)"
    )
    suppress_from: Fraction = Field(
        default=0.8,
        description="share of the token budget after which non-action tokens are "
        "progressively suppressed (paper: ~80 %); the KV checkpoint is taken there too",
    )
    suppress_margin: float = Field(
        default=1.0,
        gt=0.0,
        le=100.0,
        description="logits by which the best action token leads at the end of the budget",
    )
    temperature: float = Field(
        default=0.0, ge=0.0, le=2.0, description="Additional Thinking sampling temperature; 0 = greedy"
    )
    seed: int = Field(default=0, ge=0, description="sampling seed (temperature > 0)")
    turn_degrees: list[int] = Field(
        default_factory=lambda: [45, 90],
        min_length=1,
        description="turn angles the VLM may answer with CW(N)/CCW(N)",
    )
    think_cameras: list[ReasonerCamera] = Field(
        default_factory=lambda: ["left", "front", "right"],
        description="camera images put in the Additional Thinking prompt",
    )
    table_cameras: list[ReasonerCamera] = Field(
        default_factory=lambda: ["left", "front", "right"],
        description="start images put in the Condition-to-Action table prompt",
    )
    table_retries: int = Field(default=3, ge=0, le=10, description="regenerations on a bad table")
    table_max_tokens: int = Field(default=512, ge=16, le=8192, description="new tokens per table try")
    table_temperature: float = Field(
        default=0.7, ge=0.0, le=2.0, description="sampling temperature of table retries (the first is greedy)"
    )
    table_min_pairs: int = Field(default=6, ge=1, le=32, description="paper: 6-9 condition-action pairs")
    table_max_pairs: int = Field(default=9, ge=1, le=32)
    table_deadline_s: Seconds = Field(
        default=120.0, description="a table request not answered by then gets a timeout error"
    )
    prefix_cache: bool = Field(
        default=True, description="reuse the KV cache of the static prompt prefix across a trip's thinks"
    )
    augment: bool = Field(default=True, description="put System One's sentences in the prompt")

    @field_validator("turn_degrees")
    @classmethod
    def _degrees(cls, degrees: list[int]) -> list[int]:
        bad = [d for d in degrees if not 0 < d <= 180]
        if bad:
            raise ValueError(f"turn angles {bad} outside (0, 180]")
        return sorted(set(degrees))

    @model_validator(mode="after")
    def _pairs(self) -> ReasonerSettings:
        if self.table_min_pairs > self.table_max_pairs:
            raise ValueError(
                f"table_min_pairs {self.table_min_pairs} > table_max_pairs {self.table_max_pairs}"
            )
        return self
