"""Threshold calibration (paper §6.2): sweep 100 % -> 0 % on a labelled set, hold out 20 %.

For every threshold System One either decides a scene (arrival, or exactly one action in
UniqueActions) or turns it over. On the 80 % calibration split the sweep picks the
threshold with the highest precision (the share of System One's decisions that are
right, the paper's per-frame accuracy) among those that still decide at least
``min_coverage`` of the scenes, ties going to wider coverage; the 20 % held out then says
how that choice does on scenes it was not chosen on.

Scores do not depend on the threshold, so each scene is matched once and re-judged at
every threshold (``MatchResult.at``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from iros.matcher.arrival import ArrivalCheck, check_arrival
from iros.matcher.dataset import LabelledScene
from iros.matcher.decide import IDLE
from iros.matcher.embedding import TextEmbedder
from iros.matcher.matching import CompiledTable, MatcherKind, MatchResult, compile_table, match_scene
from iros.shared.config import MatcherSettings
from iros.shared.messages import Action

THRESHOLDS: tuple[float, ...] = tuple(round(1.0 - i / 100, 2) for i in range(101))  # 1.00 … 0.00


@dataclass(frozen=True)
class ScoredScene:
    record: LabelledScene
    arrival: ArrivalCheck
    match: MatchResult  # threshold-free scores

    def decide(self, threshold: float) -> Action | None:
        """System One's action at ``threshold``, or None for a turnover."""
        if self.arrival.arrived:
            return IDLE
        return self.match.at(threshold).unique


def _table_key(record: LabelledScene) -> tuple[str, str, tuple[str, ...]]:
    table = record.table
    return (table.request_id, table.goal_id, tuple(f"{e.condition}->{e.action}" for e in table.entries))


def score_scenes(
    records: Sequence[LabelledScene], embedder: TextEmbedder, settings: MatcherSettings, method: MatcherKind
) -> list[ScoredScene]:
    tables: dict[tuple[str, str, tuple[str, ...]], CompiledTable] = {}
    scored = []
    for record in records:
        key = _table_key(record)
        if key not in tables:
            tables[key] = compile_table(record.table, embedder)
        arrival = check_arrival(
            record.scene,
            record.table.destination_text,
            threshold=settings.arrival_threshold,
            offline_cameras=settings.arrival_cameras,
            offline_region=settings.arrival_region,
        )
        result = match_scene(
            record.scene, tables[key], embedder, 0.0, method=method, min_coverage=settings.min_coverage
        )
        scored.append(ScoredScene(record, arrival, result))
    return scored


@dataclass(frozen=True)
class SweepPoint:
    threshold: float
    frames: int
    decided: int  # System One decided (arrival or a unique action)
    correct: int  # …and the action was the labelled one
    needed: int  # scenes labelled as needing System Two
    caught: int  # …that System One did turn over
    false_turnovers: int  # scenes System One could have decided but turned over

    @property
    def coverage(self) -> float:
        """System One's share of the decisions (the paper's System One occupancy)."""
        return self.decided / self.frames if self.frames else 0.0

    @property
    def precision(self) -> float:
        """Per-frame accuracy of the scenes System One decided."""
        return self.correct / self.decided if self.decided else 0.0

    @property
    def turnover_recall(self) -> float:
        return self.caught / self.needed if self.needed else 1.0

    @property
    def turnover_accuracy(self) -> float:
        """Needed-vs-taken agreement over all scenes (the paper's ~72 %)."""
        taken_right = self.caught + (self.frames - self.needed - self.false_turnovers)
        return taken_right / self.frames if self.frames else 0.0

    def as_dict(self) -> dict[str, float]:
        return {
            **asdict(self),
            "coverage": round(self.coverage, 4),
            "precision": round(self.precision, 4),
            "turnover_recall": round(self.turnover_recall, 4),
            "turnover_accuracy": round(self.turnover_accuracy, 4),
        }


def evaluate(scored: Sequence[ScoredScene], threshold: float) -> SweepPoint:
    decided = correct = needed = caught = false_turnovers = 0
    for s in scored:
        action = s.decide(threshold)
        if s.record.turnover:
            needed += 1
            caught += action is None
        elif action is None:
            false_turnovers += 1
        if action is not None:
            decided += 1
            correct += action == s.record.action
    return SweepPoint(threshold, len(scored), decided, correct, needed, caught, false_turnovers)


def sweep(scored: Sequence[ScoredScene], thresholds: Sequence[float] = THRESHOLDS) -> list[SweepPoint]:
    return [evaluate(scored, t) for t in thresholds]


def choose(points: Sequence[SweepPoint], min_coverage: float) -> SweepPoint:
    """Highest precision with at least ``min_coverage``, ties to wider coverage.

    Thresholds that tie on both form a plateau the data cannot tell apart; its middle is
    the choice furthest from either edge (a sturdier pick for scenes not yet seen).
    """
    usable = [p for p in points if p.coverage >= min_coverage and p.decided > 0]
    if not usable:
        usable = [p for p in points if p.decided > 0] or list(points)

    def key(p: SweepPoint) -> tuple[float, float]:
        return (round(p.precision, 6), round(p.coverage, 6))

    best = max(key(p) for p in usable)
    plateau = sorted((p for p in usable if key(p) == best), key=lambda p: p.threshold)
    return plateau[len(plateau) // 2]


def holdout_split(n: int, fraction: float = 0.2, seed: int = 0) -> tuple[list[int], list[int]]:
    """Shuffled (calibration, held-out) indices; the held-out part is ``fraction`` of ``n``."""
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"holdout fraction {fraction} must be between 0 and 1 (the paper holds out 0.2)")
    order = np.random.default_rng(seed).permutation(n)
    n_test = max(1, round(n * fraction)) if n > 1 else 0
    return sorted(order[n_test:].tolist()), sorted(order[:n_test].tolist())


@dataclass(frozen=True)
class CalibrationReport:
    method: MatcherKind
    threshold: float
    calibration: SweepPoint  # at the chosen threshold, on the 80 %
    held_out: SweepPoint  # at the chosen threshold, on the 20 %
    curve: list[SweepPoint] = field(repr=False)  # the sweep on the 80 %
    held_out_curve: list[SweepPoint] = field(repr=False)

    def as_dict(self) -> dict[str, object]:
        return {
            "method": self.method,
            "threshold": self.threshold,
            "calibration": self.calibration.as_dict(),
            "held_out": self.held_out.as_dict(),
            "curve": [p.as_dict() for p in self.curve],
            "held_out_curve": [p.as_dict() for p in self.held_out_curve],
        }


def calibrate(
    records: Sequence[LabelledScene],
    embedder: TextEmbedder,
    settings: MatcherSettings,
    method: MatcherKind,
    *,
    holdout: float = 0.2,
    seed: int = 0,
    min_coverage: float = 0.05,
    thresholds: Sequence[float] = THRESHOLDS,
) -> CalibrationReport:
    if len(records) < 5:
        raise ValueError(f"calibration needs at least 5 labelled scenes, got {len(records)}")
    scored = score_scenes(records, embedder, settings, method)
    train_idx, test_idx = holdout_split(len(scored), holdout, seed)
    train = [scored[i] for i in train_idx]
    test = [scored[i] for i in test_idx]
    curve = sweep(train, thresholds)
    best = choose(curve, min_coverage)
    test_curve = sweep(test, thresholds)
    return CalibrationReport(
        method=method,
        threshold=best.threshold,
        calibration=best,
        held_out=evaluate(test, best.threshold),
        curve=curve,
        held_out_curve=test_curve,
    )


def markdown_summary(reports: Sequence[CalibrationReport]) -> str:
    lines = [
        "| matcher | threshold | split | frames | System One share | precision | turnover recall "
        "| turnover accuracy |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in reports:
        for name, p in (("calibration 80 %", r.calibration), ("held out 20 %", r.held_out)):
            lines.append(
                f"| {r.method} | {r.threshold:.2f} | {name} | {p.frames} | {p.coverage:.1%} | "
                f"{p.precision:.1%} | {p.turnover_recall:.1%} | {p.turnover_accuracy:.1%} |"
            )
    return "\n".join(lines)


def plot_reports(reports: Sequence[CalibrationReport], path: Path) -> Path:
    """Precision and coverage against threshold, one colour per matcher (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5), dpi=110)
    colours = {"structured": "tab:blue", "literal": "tab:red"}
    for r in reports:
        colour = colours.get(r.method, "tab:gray")
        xs = [p.threshold for p in r.curve]
        ax.plot(xs, [p.precision for p in r.curve], color=colour, label=f"{r.method}: precision")
        coverage = [p.coverage for p in r.curve]
        ax.plot(xs, coverage, color=colour, linestyle="--", label=f"{r.method}: coverage")
        ax.axvline(r.threshold, color=colour, linestyle=":", linewidth=1)
        if not math.isnan(r.held_out.precision):
            ax.plot([r.threshold], [r.held_out.precision], marker="o", color=colour)
    ax.set_xlim(1.0, 0.0)  # the sweep goes from 100 % down to 0 %
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("matching threshold (swept 100 % -> 0 %)")
    ax.set_ylabel("share")
    ax.set_title("System One: precision of its decisions and its coverage (dots: held-out 20 %)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path
