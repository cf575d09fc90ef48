"""Settings of the camera source (simulator, replay or live cameras)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from iros.shared.config.base import Settings


class CameraSettings(Settings):
    source: Literal["sim", "replay", "live"] = "sim"
    rate_hz: float = Field(default=10.0, gt=0.0, le=120.0, description="frame sets per second")
    width: int = Field(default=640, ge=32, le=4096)
    height: int = Field(default=480, ge=32, le=4096)
    jpeg_quality: int = Field(default=85, ge=10, le=100)
