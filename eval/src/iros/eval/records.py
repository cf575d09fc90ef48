"""What an episode leaves behind: one record per processed frame set and per decision.

Plain dataclasses of numbers and strings, so they pickle across 'spawn' workers, round-trip
through JSON, and the metrics can be computed (and tested) on hand-made records.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any


@dataclass(frozen=True)
class FrameRecord:
    """One frame set that perception processed, with its ground truth and what came of it.

    ``decided`` is the action in force for this frame: the final decision on its own scene
    (System One at once, System Two when it answers) or else the last final decision.
    """

    seq: int
    t: float  # simulated capture time
    x: float
    y: float
    yaw: float
    is_key: bool
    label_action: str | None  # None where the pose has no label (outside any corridor)
    label_turnover: bool
    junction: str | None
    distance_to_goal: float | None
    turnover_taken: bool = False  # this frame's scene went to System Two
    decided: str | None = None
    decided_source: str | None = None


@dataclass(frozen=True)
class DecisionRecord:
    """A final decision as the executor received it."""

    seq: int
    t: float  # simulated time the decision reached the executor
    action: str
    source: str  # system1 | system2 | arrival | timeout
    latency_s: float  # simulated latency of the stage that produced it
    x: float
    y: float
    yaw: float
    reason: str = ""  # the decision's own reason (why this action): what a reader of a route asks


@dataclass
class EpisodeRecord:
    variant: str
    preset: str
    goal: str
    seed: int
    success: bool
    arrived: bool  # some decision said Idle (the robot believes it arrived)
    sim_time_s: float
    distance_m: float  # travelled
    route_length_m: float  # the shortest route at the start
    final_distance_to_goal_m: float | None
    vlm_calls: int
    collisions: int
    wall_s: float
    end_reason: str
    frames: list[FrameRecord] = field(default_factory=list)
    decisions: list[DecisionRecord] = field(default_factory=list)
    stage_ms: dict[str, list[float]] = field(default_factory=dict)  # measured, per key frame
    system_two_wait_s: float = 0.0  # simulated time spent waiting on System Two
    path: list[tuple[float, float, float]] = field(default_factory=list)  # sampled (x, y, yaw)
    # the walks of the corridor walked most often, and which (iros.eval.corridors; scoring
    # only); None in records written before it was scored
    corridor_walks_max: int | None = None
    corridor_most_walked: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> EpisodeRecord:
        data = dict(data)
        frames = [FrameRecord(**f) for f in data.pop("frames", [])]
        decisions = [DecisionRecord(**d) for d in data.pop("decisions", [])]
        path = [tuple(p) for p in data.pop("path", [])]
        return cls(**data, frames=frames, decisions=decisions, path=path)  # type: ignore[arg-type]
