"""Settings of the executor service (action FSM, VP tracker, safety; paper §4.3)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from iros.shared.config.base import Seconds, Settings


class ExecutorSettings(Settings):
    control_hz: float = Field(default=20.0, gt=0.0, le=200.0, description="control loop rate")
    cmd_ttl_s: float = Field(default=0.3, gt=0.0, le=2.0, description="time-to-live of each velocity command")
    max_speed_mps: float = Field(default=0.5, gt=0.0, le=3.0)
    max_accel_mps2: float = Field(default=0.5, gt=0.0, le=10.0)
    max_turn_rate_rps: float = Field(default=0.8, gt=0.0, le=6.0)
    stop_distance_m: float = Field(
        default=0.35, gt=0.0, le=5.0, description="ultrasonic range under which the robot e-stops"
    )
    estop_requires_reset: bool = Field(
        default=False, description="after an e-stop clears, wait for an operator reset"
    )
    deadman_s: Seconds = Field(
        default=1.5, description="no decision or perception heartbeat for this long -> stop"
    )
    required_services: list[str] = Field(
        default_factory=lambda: ["perception", "matcher"],
        description="services whose liveliness token must be present for the robot to move",
    )
    turnover_behaviour: Literal["stop", "creep"] = Field(
        default="stop", description="what the base does while System Two thinks"
    )
    creep_speed_mps: float = Field(default=0.1, ge=0.0, le=0.5)
