"""The paper's §6 metrics (DESIGN.md §6), computed from episode records. Pure functions.

Definitions used here:

- per-frame decision accuracy: over labelled processed frames, the share whose action in
  force (see :class:`FrameRecord`) equals the label (kind and angle); a frame before any
  decision counts as wrong;
- System One occupancy: share of final decisions made by System One (matching + arrival);
- turnover confusion matrix over key frames (scenes that reached the matcher): rows needed
  yes/no (the label's turnover flag), columns taken yes/no (the scene went to System Two);
- recall of needed turnovers per junction encounter: a run of consecutive frames in sight
  of one branching junction needs a turnover; it is recalled when any of its frames took one;
- time per metre: simulated episode time over distance travelled (all episodes, summed);
- VLM calls per metre: System Two requests (tables + thinks) over distance travelled.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from iros.eval.records import EpisodeRecord, FrameRecord

SYSTEM_ONE = frozenset({"system1", "arrival"})
SYSTEM_TWO = frozenset({"system2", "timeout"})


@dataclass(frozen=True)
class Confusion:
    """Rows: needed / not needed; columns: taken / not taken."""

    tp: int = 0  # needed and taken
    fn: int = 0  # needed, not taken
    fp: int = 0  # taken, not needed
    tn: int = 0

    def matrix(self) -> list[list[int]]:
        return [[self.tp, self.fn], [self.fp, self.tn]]

    @property
    def recall(self) -> float | None:
        n = self.tp + self.fn
        return self.tp / n if n else None

    @property
    def accuracy(self) -> float | None:
        n = self.tp + self.fn + self.fp + self.tn
        return (self.tp + self.tn) / n if n else None

    @property
    def false_positive_rate(self) -> float | None:
        n = self.fp + self.tn
        return self.fp / n if n else None


def confusion(frames: Iterable[FrameRecord]) -> Confusion:
    tp = fn = fp = tn = 0
    for f in frames:
        if not f.is_key or f.label_action is None:
            continue
        if f.label_turnover and f.turnover_taken:
            tp += 1
        elif f.label_turnover:
            fn += 1
        elif f.turnover_taken:
            fp += 1
        else:
            tn += 1
    return Confusion(tp, fn, fp, tn)


def junction_encounters(frames: Sequence[FrameRecord]) -> list[tuple[str, bool]]:
    """(junction, recalled) per run of consecutive frames in sight of one branching junction."""
    out: list[tuple[str, bool]] = []
    current: str | None = None
    taken = False
    for f in frames:
        junction = f.junction if f.label_turnover else None
        if junction != current:
            if current is not None:
                out.append((current, taken))
            current, taken = junction, False
        if current is not None and f.turnover_taken:
            taken = True
    if current is not None:
        out.append((current, taken))
    return out


def accuracy(frames: Iterable[FrameRecord]) -> tuple[int, int]:
    """(correct, labelled) over processed frames."""
    correct = total = 0
    for f in frames:
        if f.label_action is None:
            continue
        total += 1
        correct += int(f.decided == f.label_action)
    return correct, total


def occupancy(records: Iterable[EpisodeRecord]) -> dict[str, float]:
    counts: dict[str, int] = {}
    for r in records:
        for d in r.decisions:
            counts[d.source] = counts.get(d.source, 0) + 1
    total = sum(counts.values())
    return {k: v / total for k, v in sorted(counts.items())} if total else {}


def percentiles(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"n": 0, "p50": None, "p95": None, "mean": None}
    a = np.asarray(values, dtype=float)
    return {
        "n": int(a.size),
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "mean": float(a.mean()),
    }


def _ratio(a: float, b: float) -> float | None:
    return a / b if b > 0 else None


@dataclass
class Summary:
    """Every metric for one configuration over its episodes."""

    variant: str
    episodes: int
    successes: int
    success_rate: float | None
    accuracy: float | None
    frames_labelled: int
    system_one_share: float | None
    occupancy: dict[str, float]
    confusion: list[list[int]]
    turnover_recall_frames: float | None
    turnover_accuracy: float | None
    junctions: int
    junction_recall: float | None
    decision_latency_s: dict[str, dict[str, float | None]]
    stage_ms: dict[str, dict[str, float | None]]
    sim_time_s: float
    distance_m: float
    time_per_m: float | None
    time_per_m_success: float | None
    vlm_calls: int
    vlm_calls_per_m: float | None
    mean_latency_per_decision_s: float | None
    system_two_wait_share: float | None
    collisions: int
    end_reasons: dict[str, int] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def summarise(variant: str, records: Sequence[EpisodeRecord]) -> Summary:
    frames = [f for r in records for f in r.frames]
    correct, labelled = accuracy(frames)
    conf = confusion(frames)
    encounters = [e for r in records for e in junction_encounters(r.frames)]
    occ = occupancy(records)
    by_source: dict[str, list[float]] = {}
    for r in records:
        for d in r.decisions:
            by_source.setdefault(d.source, []).append(d.latency_s)
    all_latency = [v for vs in by_source.values() for v in vs]
    stages: dict[str, list[float]] = {}
    for r in records:
        for stage, values in r.stage_ms.items():
            stages.setdefault(stage, []).extend(values)
    sim_time = sum(r.sim_time_s for r in records)
    distance = sum(r.distance_m for r in records)
    ok = [r for r in records if r.success]
    vlm_calls = sum(r.vlm_calls for r in records)
    reasons: dict[str, int] = {}
    for r in records:
        reasons[r.end_reason] = reasons.get(r.end_reason, 0) + 1
    return Summary(
        variant=variant,
        episodes=len(records),
        successes=len(ok),
        success_rate=_ratio(len(ok), len(records)),
        accuracy=_ratio(correct, labelled),
        frames_labelled=labelled,
        system_one_share=sum(v for k, v in occ.items() if k in SYSTEM_ONE) if occ else None,
        occupancy=occ,
        confusion=conf.matrix(),
        turnover_recall_frames=conf.recall,
        turnover_accuracy=conf.accuracy,
        junctions=len(encounters),
        junction_recall=_ratio(sum(taken for _, taken in encounters), len(encounters)),
        decision_latency_s={k: percentiles(v) for k, v in sorted(by_source.items())},
        stage_ms={k: percentiles(v) for k, v in stages.items()},
        sim_time_s=sim_time,
        distance_m=distance,
        time_per_m=_ratio(sim_time, distance),
        time_per_m_success=_ratio(sum(r.sim_time_s for r in ok), sum(r.distance_m for r in ok)),
        vlm_calls=vlm_calls,
        vlm_calls_per_m=_ratio(vlm_calls, distance),
        mean_latency_per_decision_s=float(np.mean(all_latency)) if all_latency else None,
        system_two_wait_share=_ratio(sum(r.system_two_wait_s for r in records), sim_time),
        collisions=sum(r.collisions for r in records),
        end_reasons=reasons,
    )
