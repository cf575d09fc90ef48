"""The paper's §6 metrics (DESIGN.md §6), computed from episode records. Pure functions.

Definitions used here:

- per-frame decision accuracy: over labelled processed frames, the share whose action in
  force (see :class:`FrameRecord`) equals the label (kind and angle); a frame before any
  decision counts as wrong;
- System One occupancy: share of final decisions made by System One (matching + arrival);
- turnover confusion matrix over key frames (scenes that reached the matcher): rows needed
  yes/no (the label's turnover flag), columns taken yes/no (the scene went to System Two);
- recall of needed turnovers **per frame** (the paper's definition, Fig. 7): TP / (TP + FN)
  of that matrix, the headline;
- recall of needed turnovers **per junction encounter** (ours, beside it): a run of
  consecutive frames in sight of one branching junction needs a turnover; it is recalled
  when any of its frames took one;
- time per metre: simulated episode time over distance travelled, per episode (median and
  quartiles) and pooled (all episodes summed); a robot that keeps moving without arriving
  (the VLM-only baseline drives past doors) has a low time per metre, so it is not the
  travel-time comparison;
- travel-time reduction (the paper's "travel time"): per route (preset, goal, seed), 1 -
  (IROS's time to arrive) / (the baseline's), an episode that did not succeed counted at its
  time limit (censored: where the baseline never arrives the reduction is a lower bound);
  median and quartiles over the routes both ran;
- VLM calls per metre: System Two requests (tables + thinks) over distance travelled.

Rates come as k of n with a 95 % Wilson score interval; times as medians with quartiles.
Frames of one episode are not independent draws, so the interval of a per-frame rate is
narrower than its real uncertainty; the per-episode rates (success) have no such caveat.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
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


Z95 = 1.959963984540054  # two-sided 95 % normal quantile


@dataclass(frozen=True)
class Rate:
    """k of n, with the 95 % Wilson score interval (sound at k = 0 or k = n and small n)."""

    k: int
    n: int

    @property
    def value(self) -> float | None:
        return self.k / self.n if self.n else None

    @property
    def interval(self) -> tuple[float, float] | None:
        return wilson(self.k, self.n)

    def to_json(self) -> dict[str, Any]:
        return {"k": self.k, "n": self.n, "value": self.value, "ci95": self.interval}


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float] | None:
    """The Wilson score interval of a binomial proportion k/n; None for n = 0."""
    if n <= 0:
        return None
    if not 0 <= k <= n:
        raise ValueError(f"wilson: need 0 <= k <= n, got k={k}, n={n}")
    p = k / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def quartiles(values: Sequence[float]) -> dict[str, float | None]:
    """n, median and the quartiles (numpy's linear interpolation)."""
    if not values:
        return {"n": 0, "q1": None, "median": None, "q3": None}
    q1, med, q3 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return {"n": len(values), "q1": float(q1), "median": float(med), "q3": float(q3)}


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
        return {"n": 0, "p25": None, "p50": None, "p75": None, "p95": None, "mean": None}
    a = np.asarray(values, dtype=float)
    p25, p50, p75, p95 = np.percentile(a, [25, 50, 75, 95])
    return {
        "n": int(a.size),
        "p25": float(p25),
        "p50": float(p50),
        "p75": float(p75),
        "p95": float(p95),
        "mean": float(a.mean()),
    }


def episode_time_per_m(record: EpisodeRecord) -> float | None:
    """Simulated time over distance travelled; None for a robot that never moved (10 cm)."""
    return record.sim_time_s / record.distance_m if record.distance_m > 0.1 else None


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
    # k of n with a 95 % Wilson interval ({"k", "n", "value", "ci95"}) and median/quartiles
    success: dict[str, Any] = field(default_factory=dict)
    accuracy_rate: dict[str, Any] = field(default_factory=dict)
    system_one_rate: dict[str, Any] = field(default_factory=dict)
    recall_frames: dict[str, Any] = field(default_factory=dict)  # the paper's definition
    recall_encounters: dict[str, Any] = field(default_factory=dict)
    false_positive_rate: dict[str, Any] = field(default_factory=dict)
    time_per_m_episodes: dict[str, float | None] = field(default_factory=dict)
    latency_all_s: dict[str, float | None] = field(default_factory=dict)
    success_time_s: dict[str, float | None] = field(default_factory=dict)
    # episodes that walk some corridor more than twice (iros.eval.corridors), k of n
    corridor_over_twice: dict[str, Any] = field(default_factory=dict)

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
    decisions = sum(len(r.decisions) for r in records)
    s1_decisions = sum(1 for r in records for d in r.decisions if d.source in SYSTEM_ONE)
    per_episode = [t for t in (episode_time_per_m(r) for r in records) if t is not None]
    walked = [r.corridor_walks_max for r in records if r.corridor_walks_max is not None]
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
        success=Rate(len(ok), len(records)).to_json(),
        accuracy_rate=Rate(correct, labelled).to_json(),
        system_one_rate=Rate(s1_decisions, decisions).to_json(),
        recall_frames=Rate(conf.tp, conf.tp + conf.fn).to_json(),
        recall_encounters=Rate(sum(taken for _, taken in encounters), len(encounters)).to_json(),
        false_positive_rate=Rate(conf.fp, conf.fp + conf.tn).to_json(),
        time_per_m_episodes=quartiles(per_episode),
        latency_all_s=quartiles(all_latency),
        success_time_s=quartiles([r.sim_time_s for r in ok]),
        corridor_over_twice=Rate(len([w for w in walked if w > 2]), len(walked)).to_json(),
    )


def time_to_arrive(record: EpisodeRecord, limit_s: Callable[[EpisodeRecord], float]) -> float:
    """Simulated time to a successful arrival; an episode that did not succeed counts at its
    time limit (a lower bound on its real time to arrive)."""
    return record.sim_time_s if record.success else max(record.sim_time_s, limit_s(record))


def paired_reduction(
    records: Sequence[EpisodeRecord],
    fast: str = "iros",
    slow: str = "vlm_only",
    limit_s: Callable[[EpisodeRecord], float] | None = None,
) -> dict[str, float | None]:
    """1 - (time to arrive of ``fast``) / (that of ``slow``) on the same route (preset, goal,
    seed), median and quartiles over the routes both ran, plus ``censored``: the routes where
    ``slow`` never arrived (its time is its limit, so the reduction there is a lower bound).
    ``limit_s`` gives an episode's time limit (default: its simulated time)."""
    limit = limit_s or (lambda r: r.sim_time_s)
    times: dict[tuple[str, str, int], dict[str, EpisodeRecord]] = {}
    for r in records:
        if r.variant in (fast, slow):
            times.setdefault((r.preset, r.goal, r.seed), {})[r.variant] = r
    pairs = [v for v in times.values() if fast in v and slow in v]
    out: dict[str, float | None] = dict(
        quartiles([1.0 - time_to_arrive(v[fast], limit) / time_to_arrive(v[slow], limit) for v in pairs])
    )
    out["censored"] = sum(not v[slow].success for v in pairs)
    return out
