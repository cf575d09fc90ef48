"""Vision-Condition Matching (paper §4.1.3): scene sentences against the table, UniqueActions.

Two matchers share one result type:

- :func:`match_literal` is the paper read literally: cosine similarity of every scene
  sentence against every whole condition; each condition whose best score reaches the
  threshold adds its action to UniqueActions. It is the baseline, and it confuses
  directions (DESIGN.md §4).
- :func:`match_structured` (the default) checks each condition's parsed slots
  (:mod:`iros.matcher.conditions`) against the SpatialFacts and OCR texts themselves, and
  uses embedding similarity only for the open-vocabulary parts: a landmark word with no
  segmentation class, and text read by OCR.

Exactly one action in UniqueActions is System One's decision; zero or several are a
turnover to System Two.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from iros.matcher.conditions import (
    ParsedCondition,
    SpatialClause,
    TextCue,
    normalise_text,
    parse_condition,
    room_in_range,
    room_number,
    split_arrow,
)
from iros.matcher.embedding import TextEmbedder, cosine_matrix
from iros.shared.messages import (
    Action,
    CameraName,
    ConditionActionTable,
    MatchedCondition,
    OcrText,
    SceneDescription,
    Side,
    SpatialFact,
)

MatcherKind = Literal["structured", "literal"]
_DIGITS = re.compile(r"\d")


def robot_direction(camera: CameraName, side: Side) -> Side | None:
    """Where a zone of a camera lies relative to the robot; None when it is no direction.

    The front camera's zones are the robot's own. The side cameras look ±60° away from the
    heading: their front and outer zones show what is on that side (a side passage, or a
    wall); their inner zone looks back across the heading and names no direction. A
    "down" wedge is the floor under a camera. This is the reading the rule-based reasoner
    uses too (iros.shared.openings.floor_by_direction).
    """
    if side == "down":
        return "down"
    if camera == "front":
        return side
    inner = "right" if camera == "left" else "left"
    return None if side == inner else camera


@dataclass(frozen=True)
class CompiledCondition:
    index: int
    condition: str
    action: Action
    parsed: ParsedCondition
    embedding: np.ndarray  # the whole condition (literal matching and fallback)
    subjects: dict[str, np.ndarray]  # open-vocabulary clause subjects
    cues: dict[str, np.ndarray]  # text cues


@dataclass(frozen=True)
class CompiledTable:
    """A table with its parsed conditions and embeddings, computed once per trip."""

    table: ConditionActionTable
    conditions: tuple[CompiledCondition, ...]
    matrix: np.ndarray  # conditions x dimension

    @property
    def actions(self) -> tuple[Action, ...]:
        return tuple(dict.fromkeys(c.action for c in self.conditions))


def compile_table(table: ConditionActionTable, embedder: TextEmbedder) -> CompiledTable:
    parsed = [parse_condition(entry.condition) for entry in table.entries]
    texts = [entry.condition for entry in table.entries]
    subjects = sorted({c.subject for p in parsed for c in p.clauses if c.labels is None})
    cues = sorted({cue.text for p in parsed for cue in p.cues})
    vectors = embedder.embed([*texts, *subjects, *cues])
    n, m = len(texts), len(subjects)
    subject_vec = dict(zip(subjects, vectors[n : n + m], strict=True))
    cue_vec = dict(zip(cues, vectors[n + m :], strict=True))
    compiled = tuple(
        CompiledCondition(
            index=i,
            condition=entry.condition,
            action=entry.action,
            parsed=p,
            embedding=vectors[i],
            subjects={c.subject: subject_vec[c.subject] for c in p.clauses if c.labels is None},
            cues={cue.text: cue_vec[cue.text] for cue in p.cues},
        )
        for i, (entry, p) in enumerate(zip(table.entries, parsed, strict=True))
    )
    return CompiledTable(table=table, conditions=compiled, matrix=vectors[:n])


@dataclass(frozen=True)
class ConditionScore:
    index: int
    condition: str
    action: Action
    score: float
    passed: bool
    sentence: str | None  # the scene sentence that supports (or best approaches) it
    mode: Literal["literal", "slots"]


@dataclass(frozen=True)
class MatchResult:
    scores: tuple[ConditionScore, ...]
    threshold: float
    method: MatcherKind

    @property
    def matched(self) -> tuple[ConditionScore, ...]:
        return tuple(s for s in self.scores if s.passed)

    @property
    def actions(self) -> tuple[Action, ...]:
        """UniqueActions: the distinct actions of the matched conditions, in table order."""
        return tuple(dict.fromkeys(s.action for s in self.matched))

    @property
    def unique(self) -> Action | None:
        actions = self.actions
        return actions[0] if len(actions) == 1 else None

    def at(self, threshold: float) -> MatchResult:
        """The same scores judged at another threshold (scores do not depend on it)."""
        scores = tuple(
            ConditionScore(s.index, s.condition, s.action, s.score, s.score >= threshold, s.sentence, s.mode)
            for s in self.scores
        )
        return MatchResult(scores=scores, threshold=threshold, method=self.method)

    def matched_conditions(self, limit: int = 64) -> list[MatchedCondition]:
        ranked = (
            sorted(self.matched, key=lambda s: -s.score) or sorted(self.scores, key=lambda s: -s.score)[:3]
        )
        return [
            MatchedCondition(
                condition=s.condition, action=s.action, score=round(s.score, 4), sentence=s.sentence
            )
            for s in ranked[:limit]
        ]

    def summary(self) -> str:
        actions = ", ".join(str(a) for a in self.actions) or "none"
        return (
            f"{self.method} matching at {self.threshold:.2f}: {len(self.matched)} conditions -> {{{actions}}}"
        )


def _literal_scores(
    compiled: CompiledTable, sentences: Sequence[str], embedder: TextEmbedder
) -> tuple[np.ndarray, np.ndarray]:
    """Best cosine per condition over the scene sentences, and which sentence gave it."""
    if not sentences:
        n = len(compiled.conditions)
        return np.zeros(n, dtype=np.float32), np.full(n, -1)
    sims = cosine_matrix(compiled.matrix, embedder.embed(list(sentences)))
    return sims.max(axis=1), sims.argmax(axis=1)


def match_literal(
    scene: SceneDescription, compiled: CompiledTable, embedder: TextEmbedder, threshold: float
) -> MatchResult:
    sentences = scene.sentences()
    best, which = _literal_scores(compiled, sentences, embedder)
    scores = tuple(
        ConditionScore(
            index=c.index,
            condition=c.condition,
            action=c.action,
            score=float(best[c.index]),
            passed=bool(best[c.index] >= threshold),
            sentence=sentences[which[c.index]] if which[c.index] >= 0 else None,
            mode="literal",
        )
        for c in compiled.conditions
    )
    return MatchResult(scores=scores, threshold=threshold, method="literal")


@dataclass(frozen=True)
class _Evidence:
    score: float
    sentence: str | None


class _SceneView:
    """The scene's facts and texts, indexed by robot-relative direction, embedded lazily."""

    def __init__(self, scene: SceneDescription, embedder: TextEmbedder, min_coverage: float) -> None:
        self.embedder = embedder
        self.facts: list[tuple[Side | None, SpatialFact]] = [
            (robot_direction(f.camera, f.side), f) for f in scene.spatial if f.coverage >= min_coverage
        ]
        # Text keeps its camera's direction: a plate read by the left camera is on the left.
        self.texts: list[tuple[Side | None, OcrText]] = [
            (robot_direction(t.camera, t.side) or t.camera, t) for t in scene.texts
        ]

    def facts_at(self, side: Side | None, region: str | None) -> list[SpatialFact]:
        return [
            f
            for direction, f in self.facts
            if (direction == side if side is not None else direction not in ("down", None))
            and (region is None or f.region == region)
        ]

    def texts_at(self, sides: tuple[Side, ...], region: str | None) -> list[OcrText]:
        return [
            t
            for direction, t in self.texts
            if (not sides or direction in sides) and (region is None or t.region == region)
        ]


def _clause_evidence(clause: SpatialClause, subject_vec: np.ndarray | None, view: _SceneView) -> _Evidence:
    per_side: list[_Evidence] = []
    for side in clause.sides or (None,):
        facts = view.facts_at(side, clause.region)
        if clause.labels is not None:
            hit = next((f for f in facts if f.label in clause.labels), None)
            found = _Evidence(1.0 if hit else 0.0, hit.sentence() if hit else None)
        elif facts and subject_vec is not None:
            sims = cosine_matrix(subject_vec[None, :], view.embedder.embed([f.label for f in facts]))[0]
            best = int(sims.argmax())
            found = _Evidence(float(sims[best]), facts[best].sentence())
        else:
            found = _Evidence(0.0, None)
        if clause.negated:  # absence: 1 - the best evidence of presence
            found = _Evidence(1.0 - max(found.score, 0.0), found.sentence)
        per_side.append(found)
    # "on the left or right": one side is enough; "no hallway left or right": none on either
    pick = max if clause.any_side and not clause.negated else min
    return pick(per_side, key=lambda e: e.score)


def _cue_evidence(cue: TextCue, cue_vec: np.ndarray, view: _SceneView) -> _Evidence:
    texts = view.texts_at(cue.sides, cue.region)
    if not texts:
        return _Evidence(0.0, None)
    pattern = f" {normalise_text(cue.text)} "
    room = room_number(cue.text)
    best = _Evidence(0.0, None)
    stripped = [split_arrow(t.text) for t in texts]
    sims = cosine_matrix(cue_vec[None, :], view.embedder.embed([s for s, _ in stripped]))[0]
    for text, (body, arrow), sim in zip(texts, stripped, sims, strict=True):
        if arrow != cue.arrow:
            # A sign pointing the other way is not this sign, and a sign is not a door plate.
            continue
        exact = pattern in f" {normalise_text(text.text)} "
        listed = arrow is not None and room is not None and room_in_range(room, body)
        if exact or listed:
            score = 1.0
        elif room is not None and _DIGITS.search(body):
            # Another number is another room: '302' is not the plate of 303, however close
            # their embeddings (MiniLM puts them at ~0.9), and a partial read ('30') is no proof.
            score = 0.0
        else:
            score = float(sim)
        if score > best.score:
            best = _Evidence(score, text.sentence())
    return best


def match_structured(
    scene: SceneDescription,
    compiled: CompiledTable,
    embedder: TextEmbedder,
    threshold: float,
    *,
    min_coverage: float = 0.0,
) -> MatchResult:
    view = _SceneView(scene, embedder, min_coverage)
    # One batched embedding call for everything open-vocabulary in this scene, not one per cue.
    wanted: list[str] = []
    if any(c.cues for c in compiled.conditions):
        wanted += [split_arrow(t.text)[0] for _, t in view.texts]
    if any(c.subjects for c in compiled.conditions):
        wanted += [f.label for _, f in view.facts]
    if wanted:
        embedder.embed(list(dict.fromkeys(wanted)))
    literal: tuple[np.ndarray, np.ndarray] | None = None
    sentences: list[str] = []
    scores: list[ConditionScore] = []
    for c in compiled.conditions:
        if not c.parsed.structured:
            if literal is None:
                sentences = scene.sentences()
                literal = _literal_scores(compiled, sentences, embedder)
            best, which = literal
            score = float(best[c.index])
            sentence = sentences[which[c.index]] if which[c.index] >= 0 else None
            scores.append(
                ConditionScore(c.index, c.condition, c.action, score, score >= threshold, sentence, "literal")
            )
            continue
        parts = [_clause_evidence(cl, c.subjects.get(cl.subject), view) for cl in c.parsed.clauses]
        parts += [_cue_evidence(cue, c.cues[cue.text], view) for cue in c.parsed.cues]
        weakest = min(parts, key=lambda e: e.score)
        support = next((p.sentence for p in parts if p.sentence), None)
        scores.append(
            ConditionScore(
                c.index,
                c.condition,
                c.action,
                weakest.score,
                weakest.score >= threshold,
                weakest.sentence or support,
                "slots",
            )
        )
    return MatchResult(scores=tuple(scores), threshold=threshold, method="structured")


def match_scene(
    scene: SceneDescription,
    compiled: CompiledTable,
    embedder: TextEmbedder,
    threshold: float,
    *,
    method: MatcherKind = "structured",
    min_coverage: float = 0.0,
) -> MatchResult:
    if method == "literal":
        return match_literal(scene, compiled, embedder, threshold)
    return match_structured(scene, compiled, embedder, threshold, min_coverage=min_coverage)
