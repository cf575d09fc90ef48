"""Common base for settings models: strict, documented, finite."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Seconds = Annotated[float, Field(gt=0.0)]
Device = Literal["cpu", "cuda", "auto"]
DType = Literal["float32", "float16", "bfloat16"]


class Settings(BaseModel):
    """Settings forbid unknown keys, so a typo in the YAML stops start-up instead of being ignored."""

    model_config = ConfigDict(extra="forbid", validate_default=True, allow_inf_nan=False)


class ModelRef(Settings):
    """Where a model's weights are: a local directory, or a repo id already in the HF cache."""

    path: Path | None = Field(default=None, description="local directory with config + weights")
    repo_id: str | None = Field(
        default=None, description="e.g. google/gemma-3-4b-it, read from the HF cache only"
    )
    dtype: DType = "float32"
    device: Device = "auto"
