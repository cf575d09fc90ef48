"""Settings of the camera source (simulator, replay or live cameras)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from iros.shared.config.base import Seconds, Settings

CameraKey = Literal["left", "front", "right"]


class CameraSettings(Settings):
    source: Literal["sim", "replay", "live"] = Field(
        default="sim",
        description="sim: the simulator in closed loop with base/cmd; replay: a dataset folder, "
        "an MCAP log or one video per camera; live: V4L2 cameras through OpenCV",
    )
    rate_hz: float = Field(default=10.0, gt=0.0, le=120.0, description="frame sets per second")
    width: int = Field(default=640, ge=32, le=4096)
    height: int = Field(default=480, ge=32, le=4096)
    jpeg_quality: int = Field(default=85, ge=10, le=100)

    # -- camera rig (sim; also the intrinsics reported for replay/live images)
    hfov_deg: float = Field(default=90.0, gt=10.0, lt=170.0, description="horizontal field of view")
    side_yaw_deg: float = Field(default=60.0, ge=0.0, le=120.0, description="left/right camera mount yaw")
    camera_height_m: float = Field(default=1.2, gt=0.1, lt=2.5)

    # -- simulator
    preset: str = Field(default="tiny", description="building preset (iros.camera.sim.building.PRESETS)")
    building_file: Path | None = Field(default=None, description="hand-written building YAML/JSON instead")
    seed: int = Field(default=0, ge=0, description="building generation and sensor noise seed")
    goal_room: str | None = Field(
        default=None, description="room of the trip; the base log then records the ground truth per frame"
    )
    start_pose: tuple[float, float, float] | None = Field(
        default=None, description="x, y (m), yaw (deg) overriding the building's start"
    )
    range_hz: float = Field(default=10.0, gt=0.0, le=100.0, description="ultrasonic range publish rate")
    base_log: Path | None = Field(
        default=None, description="JSON-lines log of the simulated base (moving/stopped/collision, poses)"
    )

    # -- replay
    dataset: Path | None = Field(
        default=None, description="replay: a folder written by `iros sim export`, or an .mcap log"
    )
    videos: dict[CameraKey, Path] = Field(
        default_factory=dict, description="replay: one video file per camera"
    )
    replay_rate_hz: float | None = Field(
        default=None, gt=0.0, le=120.0, description="replay rate; default: the recorded rate (else rate_hz)"
    )
    replay_loop: bool = Field(default=False, description="start over at the end instead of stopping")

    # -- live
    devices: dict[CameraKey, str] = Field(
        default_factory=dict,
        description="live: V4L2 device path or index per camera, e.g. front: /dev/video0",
    )
    stall_timeout_s: Seconds = Field(
        default=0.8,
        description="a camera without a new frame for this long marks the source unhealthy; with the "
        "0.1 s health poll a stall shows within 1 s",
    )

    @model_validator(mode="after")
    def _source_inputs(self) -> CameraSettings:
        if self.source == "replay" and self.dataset is None and not self.videos:
            raise ValueError("source 'replay' needs camera.dataset (folder or .mcap) or camera.videos")
        if self.source == "live" and not self.devices:
            raise ValueError("source 'live' needs camera.devices, e.g. {front: /dev/video0}")
        return self
