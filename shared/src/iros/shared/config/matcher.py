"""Settings of the matcher service (condition matching, arrival, turnover; paper §4.1.3)."""

from __future__ import annotations

from pydantic import Field

from iros.shared.config.base import Fraction, ModelRef, Seconds, Settings


class MatcherSettings(Settings):
    threshold: Fraction = Field(
        default=0.6,
        description="Vision-Condition Matching: a condition whose cosine similarity to a "
        "scene sentence reaches this contributes its action (calibrate with `iros calibrate`)",
    )
    arrival_threshold: Fraction = Field(
        default=0.8,
        description="Destination Arrival: vision-text similarity of view and goal "
        "description needed to arrive (paper: 80 %)",
    )
    text_model: ModelRef = ModelRef(repo_id="sentence-transformers/all-MiniLM-L6-v2")
    think_deadline_s: Seconds = Field(
        default=25.0, description="how long a turnover waits for System Two before 'hold'"
    )
    table_timeout_s: Seconds = Field(default=60.0, description="per try of reasoner/table")
    table_retries: int = Field(default=3, ge=0, le=20)
