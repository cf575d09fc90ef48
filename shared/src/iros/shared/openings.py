"""Which ways look open, from System One's spatial facts: the floor each camera sees.

One reading of the facts for both places that judge a junction: the offline System Two
(iros.reasoner.rules) and the matcher when it carries out a turn System Two planned before
that side was open (iros.matcher.trip). Pure functions over SpatialFacts.
"""

from __future__ import annotations

from collections.abc import Sequence

from iros.shared.messages import SpatialFact

Direction = str  # "forward" | "left" | "right" | "back"
DIRECTIONS: tuple[Direction, ...] = ("forward", "left", "right", "back")
FLOOR_LABELS = frozenset({"floor", "rug", "carpet"})


def floor_by_direction(facts: Sequence[SpatialFact]) -> dict[Direction, float]:
    """How open each direction looks from the floor System One sees.

    Forward: the front camera's floor straight ahead (its ``front`` zone: the VP box and the
    path below it), the distant part (the corridor going on beyond a few metres) counting four
    times the immediate part, so a wall 3 m ahead closes the way. Left/right: all floor the
    side camera sees, distant floor counting double: beside a plain corridor wall a side
    camera sees only a strip of floor at its feet; where a branch opens it sees the branch.
    """
    score = dict.fromkeys(DIRECTIONS, 0.0)
    for fact in facts:
        if fact.label not in FLOOR_LABELS:
            continue
        distant = fact.region == "distant"
        if fact.camera == "front":
            if fact.side == "front":
                score["forward"] += fact.coverage * (1.0 if distant else 0.25)
            elif fact.side in ("left", "right"):
                score[fact.side] += fact.coverage * (0.5 if distant else 0.25)
        else:
            score[fact.camera] += fact.coverage * (1.0 if distant else 0.5)
    return score


def floor_ahead(facts: Sequence[SpatialFact]) -> float:
    """Floor straight ahead at any distance (can the robot drive on toward a junction?)."""
    return (
        sum(
            f.coverage
            for f in facts
            if f.label in FLOOR_LABELS and f.camera == "front" and f.side in ("front", "down")
        )
        / 2.0
    )


def opening_ahead(facts: Sequence[SpatialFact], direction: Direction, min_coverage: float = 0.05) -> bool:
    """Whether the front camera still sees the floor of a side opening ahead of the robot (its
    left or right zone): the mouth is not beside the robot yet, and a turn on the spot would
    face the wall before it. Once the robot is abreast, only the side camera sees it."""
    return any(
        f.label in FLOOR_LABELS and f.camera == "front" and f.side == direction and f.coverage >= min_coverage
        for f in facts
    )


OPEN_FLOOR: dict[Direction, float] = {"forward": 0.3, "left": 0.25, "right": 0.25}
"""Openness a direction needs to count as a way to go (calibrated on the simulator's
corridors: a plain side wall scores ~0.1-0.15, an opening branch 0.3-1.2)."""

APPROACH_FLOOR = 0.3  # front-camera floor (any distance) that lets the robot drive on to a junction
