"""System One's verdict on one scene: arrival first, then Vision-Condition Matching.

The trip state machine and the offline evaluation (calibration, benchmarks) both call
:func:`system_one`, so what is measured is what the robot runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from iros.matcher.arrival import ArrivalCheck, check_arrival
from iros.matcher.embedding import TextEmbedder
from iros.matcher.matching import CompiledTable, MatchResult, match_scene
from iros.shared.config import MatcherSettings
from iros.shared.doors import door_geometry
from iros.shared.messages import Action, ActionKind, SceneDescription

IDLE = Action(kind=ActionKind.IDLE)


@dataclass(frozen=True)
class Verdict:
    """``action`` is System One's decision, or None for a turnover to System Two."""

    action: Action | None
    source: Literal["arrival", "system1", "turnover"]
    reason: str
    arrival: ArrivalCheck
    match: MatchResult | None


def system_one(
    scene: SceneDescription,
    compiled: CompiledTable | None,
    destination_text: str | None,
    embedder: TextEmbedder,
    settings: MatcherSettings,
    *,
    threshold: float | None = None,
    speed_mps: float | None = None,
    walls: Mapping[str, float] | None = None,
) -> Verdict:
    """``speed_mps``: the robot's speed now (odometry), which scales the arrival lead
    (matcher.arrival_lead_speed_mps); None: the whole lead. ``walls``: the side walls'
    distances (executor/state), which place the goal's door by its plate's bearing."""
    full = settings.arrival_lead_speed_mps
    lead_share = 1.0 if speed_mps is None or not full else speed_mps / full
    arrival = check_arrival(
        scene,
        destination_text,
        threshold=settings.arrival_threshold,
        offline_cameras=settings.arrival_cameras,
        offline_region=settings.arrival_region,
        door=door_geometry(settings),
        lead_share=lead_share,
        walls=walls,
    )
    if arrival.arrived:
        return Verdict(IDLE, "arrival", arrival.reason, arrival, None)
    if compiled is None:
        return Verdict(None, "turnover", "no condition-action table yet", arrival, None)
    result = match_scene(
        scene,
        compiled,
        embedder,
        settings.threshold if threshold is None else threshold,
        method=settings.matcher,
        min_coverage=settings.min_coverage,
    )
    return verdict_from_match(result, arrival)


def verdict_from_match(result: MatchResult, arrival: ArrivalCheck) -> Verdict:
    action = result.unique
    if action is not None:
        return Verdict(action, "system1", result.summary(), arrival, result)
    n = len(result.actions)
    why = "no condition matched" if n == 0 else f"{n} actions matched"
    return Verdict(None, "turnover", f"{why}: {result.summary()}", arrival, result)
