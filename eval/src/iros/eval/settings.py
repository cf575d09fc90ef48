"""What an evaluation run compares and how it models time.

The latency model is what makes simulated travel time mean what it means on the robot:
by default System One takes the paper's 0.7-0.9 s per frame set and System Two 17-19 s per
request (§6.3), drawn from a per-episode seeded generator; ``latency: measured`` uses the
wall time this machine's cores really took instead.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

Mode = Literal["vlm_only", "vlm_kfc", "iros"]


@dataclass(frozen=True)
class Variant:
    """One configuration of the comparison."""

    name: str
    mode: Mode  # vlm_only: every frame to System Two; vlm_kfc: every key frame; iros: dual process
    kfc_threshold: float = 0.45
    augment: bool = True
    title: str = ""
    # VLM-only modes: between inferences the robot keeps executing the last action (the
    # paper's baseline), or stops and waits for each answer (``stop_and_wait``).
    stop_and_wait: bool = False
    # Perception's segmentation backend for this variant alone (None: the config's). Only the
    # oracle row sets it: ``sim_labels`` reads the simulator's label images.
    segmentation: Literal["sim_labels"] | None = None


VARIANTS: dict[str, Variant] = {
    v.name: v
    for v in (
        Variant("vlm_only", "vlm_only", 1.0, True, "VLM-only (every frame to System Two, keeps moving)"),
        Variant("vlm_kfc", "vlm_kfc", 0.45, True, "VLM + KFC (key frames to System Two, keeps moving)"),
        Variant(
            "vlm_only_stop", "vlm_only", 1.0, True, "VLM-only, stop-and-wait (stops for every answer)", True
        ),
        Variant("iros", "iros", 0.45, True, "IROS full (KFC 45 %)"),
        Variant(
            "iros_gt_masks",
            "iros",
            0.45,
            True,
            "IROS with ground-truth masks (oracle)",
            segmentation="sim_labels",
        ),
        Variant("iros_noaug", "iros", 0.45, False, "IROS without augmentation"),
        Variant("iros_kfc30", "iros", 0.30, True, "IROS, KFC 30 %"),
        Variant("iros_kfc60", "iros", 0.60, True, "IROS, KFC 60 %"),
    )
}


class EvalSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    latency: Literal["modelled", "measured"] = Field(
        default="modelled",
        description="modelled: simulated stage times drawn from the ranges below; measured: the "
        "wall time the cores took on this machine",
    )
    system_one_s: tuple[float, float] = Field(
        default=(0.7, 0.9), description="System One end-to-end per frame set (paper §6.3: 0.7-0.9 s)"
    )
    system_two_s: tuple[float, float] = Field(
        default=(17.0, 19.0), description="System Two per think request (paper §6.3: 17-19 s)"
    )
    table_s: tuple[float, float] = Field(
        default=(17.0, 19.0), description="System Two writing the condition-action table at trip start"
    )
    width: int = Field(default=320, ge=64, le=1280, description="simulated camera width (px)")
    height: int = Field(default=240, ge=48, le=960, description="simulated camera height (px)")
    camera_hz: float = Field(default=10.0, gt=0.0, le=60.0, description="frame sets per simulated second")
    time_limit_s: float = Field(default=120.0, gt=0.0, description="episode time limit floor (simulated)")
    time_limit_s_per_m: float = Field(
        default=10.0,
        ge=0.0,
        description="plus this much simulated time per metre of the shortest route (a walker "
        "needs ~1 s/m; IROS at 0.4 m/s with turnovers ~4-6 s/m)",
    )
    success_radius_m: float = Field(
        default=2.0,
        gt=0.0,
        description="an episode succeeds when the robot stops (Idle) this close to the door",
    )
    path_every_s: float = Field(default=0.25, gt=0.0, description="sampling of the recorded path")

    @model_validator(mode="after")
    def _ranges(self) -> EvalSettings:
        for name in ("system_one_s", "system_two_s", "table_s"):
            lo, hi = getattr(self, name)
            if not 0.0 <= lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got ({lo}, {hi})")
        return self


class LatencyModel:
    """Simulated stage latencies; one seeded generator per episode keeps episodes reproducible."""

    def __init__(self, settings: EvalSettings, seed: int) -> None:
        self.settings = settings
        self.rng = random.Random(seed)

    def _draw(self, bounds: tuple[float, float], measured_s: float) -> float:
        if self.settings.latency == "measured":
            return measured_s
        lo, hi = bounds
        return self.rng.uniform(lo, hi)

    def system_one(self, measured_s: float) -> float:
        return self._draw(self.settings.system_one_s, measured_s)

    def system_two(self, measured_s: float) -> float:
        return self._draw(self.settings.system_two_s, measured_s)

    def table(self, measured_s: float) -> float:
        return self._draw(self.settings.table_s, measured_s)
