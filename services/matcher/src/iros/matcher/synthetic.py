"""A seeded, labelled set of corridor scenes as perception describes them, for calibration.

Each scene is what System One's perception would say about one place in a corridor
building (straight corridor, corners, dead ends, T-junctions, side branches, signs, door
plates), written through the same SpatialFact/OcrText types and zone conventions as
``iros.perception.zones`` (side cameras: their front and outer zones are that side), with
the noise the paper reports: floor slivers bleeding into side zones (phantom junctions),
missed detections, OCR misreads and lost arrows, irrelevant plates and signs. Labels say
what a person would do there and whether it needs System Two.

The simulator's labelled export replaces this set where it exists; this one needs nothing
but numpy, so tests and a fresh machine can calibrate.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np

from iros.matcher.arrival import destination_from_goal
from iros.matcher.dataset import LabelledScene
from iros.shared.messages import (
    Action,
    CameraName,
    ConditionAction,
    ConditionActionTable,
    Goal,
    OcrText,
    Region,
    SceneDescription,
    Side,
    SpatialFact,
)

GOAL = Goal(id="synthetic-306", text="go to room 306", destination_text="306")
FORWARD = Action.parse("Forward")
LEFT = Action.parse("CCW(90)")
RIGHT = Action.parse("CW(90)")
BACK = Action.parse("TurnBack")
IDLE = Action.parse("Idle")


def synthetic_table(goal: Goal = GOAL) -> ConditionActionTable:
    """A table like the ones the VLM writes for "go to room 306" (paper Figure 7).

    Unlike the offline rule-based reasoner's table it also maps side openings to turns and
    says when a wall ahead is a dead end, as the paper's example tables do.
    """
    room = goal.destination_text or destination_from_goal(goal.text) or "306"
    rows = [
        ("There is a floor on the front side, distant.", FORWARD),
        ("A hallway opens on the left side.", LEFT),
        ("A hallway opens on the right side.", RIGHT),
        ("A wall is on the front side, immediate, and no hallway on the front, left or right.", BACK),
        (f"A sign listing room {room} with an arrow to the left.", LEFT),
        (f"A sign listing room {room} with an arrow to the right.", RIGHT),
        (f"A sign listing room {room} with an arrow straight ahead.", FORWARD),
        (f"The door plate '{room}' is close.", IDLE),
        ("An elevator is on the right side.", RIGHT),
    ]
    return ConditionActionTable(
        request_id=f"synthetic-table-{goal.id}"[:64],
        goal_id=goal.id,
        destination_text=room,
        goal_description=f"a door with the room plate '{room}'",
        entries=[ConditionAction(condition=c, action=a) for c, a in rows],
        backend="synthetic",
    )


@dataclass(frozen=True)
class Place:
    """What a kind of place looks like and what a person does there."""

    ahead: bool
    left: bool
    right: bool
    action: Action | None
    turnover: bool
    sign: str | None = None  # arrow of a sign listing the goal: left/right/front
    plate: Region | None = None  # the goal's door plate on the front camera


PLACES: dict[str, tuple[float, Place]] = {
    "corridor": (0.28, Place(True, False, False, FORWARD, False)),
    "corner_left": (0.08, Place(False, True, False, LEFT, False)),
    "corner_right": (0.08, Place(False, False, True, RIGHT, False)),
    "dead_end": (0.05, Place(False, False, False, BACK, False)),
    "t_junction": (0.09, Place(False, True, True, None, True)),
    "t_junction_sign": (0.09, Place(False, True, True, LEFT, True, sign="left")),
    "branch_left": (0.06, Place(True, True, False, None, True)),
    "branch_right": (0.06, Place(True, False, True, None, True)),
    "corridor_sign_ahead": (0.07, Place(True, False, False, FORWARD, False, sign="front")),
    "approach_plate": (0.05, Place(True, False, False, FORWARD, False, plate="distant")),
    "arrival": (0.05, Place(True, False, False, IDLE, False, plate="immediate")),
    "passing_plates": (0.04, Place(True, False, False, FORWARD, False)),
}

_ARROW_MARKS = {"left": ("←", "<-"), "right": ("→", "->"), "front": ("↑", "↑")}
_MISREADS = {"0": "O", "1": "l", "3": "8", "A": "4"}


class _Scene:
    def __init__(self, rng: np.random.Generator, drop_p: float) -> None:
        self.rng = rng
        self.drop_p = drop_p
        self.facts: dict[tuple[str, CameraName, Side, Region], float] = {}
        self.texts: list[OcrText] = []

    def fact(
        self, label: str, camera: CameraName, side: Side, region: Region, low: float, high: float
    ) -> None:
        if self.rng.random() < self.drop_p:
            return  # a missed detection
        key = (label, camera, side, region)
        self.facts[key] = max(self.facts.get(key, 0.0), float(self.rng.uniform(low, high)))

    def text(self, text: str, camera: CameraName, side: Side, region: Region, misread_p: float) -> None:
        if self.rng.random() < misread_p:
            chars = [c for c in text if c in _MISREADS]
            if chars:
                victim = chars[int(self.rng.integers(len(chars)))]
                text = text.replace(victim, _MISREADS[victim], 1)
        x0 = float(self.rng.uniform(0.1, 0.6))
        y0 = float(self.rng.uniform(0.1, 0.5))
        self.texts.append(
            OcrText(
                text=text,
                camera=camera,
                box=(x0, y0, x0 + 0.2, y0 + 0.08),
                confidence=float(self.rng.uniform(0.6, 0.99)),
                side=side,
                region=region,
            )
        )

    def spatial(self) -> list[SpatialFact]:
        return [
            SpatialFact(label=label, camera=camera, side=side, region=region, coverage=round(cov, 3))
            for (label, camera, side, region), cov in sorted(self.facts.items())
        ]


def _describe(place: Place, rng: np.random.Generator, noise: float) -> _Scene:
    s = _Scene(rng, drop_p=0.04 * noise)
    # Front camera: floor under it always; ahead a distant floor, or a facing wall.
    s.fact("floor", "front", "down", "immediate", 0.4, 0.7)
    s.fact("ceiling", "front", "front", "distant", 0.05, 0.2)
    if place.ahead:
        s.fact("floor", "front", "front", "distant", 0.12, 0.35)
        s.fact("wall", "front", "front", "distant", 0.05, 0.2)
    else:
        s.fact("wall", "front", "front", "immediate", 0.5, 0.85)
        s.fact("wall", "front", "front", "distant", 0.3, 0.6)
    for side, open_ in (("left", place.left), ("right", place.right)):
        cam: CameraName = side  # type: ignore[assignment]
        s.fact("floor", cam, "down", "immediate", 0.3, 0.6)
        if open_:
            s.fact("floor", "front", side, "distant", 0.08, 0.3)  # type: ignore[arg-type]
            s.fact("wall", "front", side, "immediate", 0.2, 0.45)  # type: ignore[arg-type]
            s.fact("floor", cam, "front", "distant", 0.15, 0.4)
            s.fact("floor", cam, side, "distant", 0.08, 0.3)  # type: ignore[arg-type]
            s.fact("wall", cam, "front", "immediate", 0.1, 0.3)
        else:
            s.fact("wall", "front", side, "immediate", 0.4, 0.7)  # type: ignore[arg-type]
            s.fact("wall", "front", side, "distant", 0.3, 0.6)  # type: ignore[arg-type]
            s.fact("wall", cam, "front", "immediate", 0.5, 0.85)
            s.fact("wall", cam, side, "immediate", 0.4, 0.7)  # type: ignore[arg-type]
            if rng.random() < 0.35 * noise:
                # Floor bleeding into a side zone: the paper's phantom side passage.
                s.fact("floor", cam, "front", "immediate", 0.01, 0.09)
            if rng.random() < 0.4:
                s.fact("door", cam, "front", "immediate", 0.1, 0.35)
    if rng.random() < 0.1:
        s.fact("person", "front", "front", "distant", 0.02, 0.1)
    if rng.random() < 0.15:
        s.fact("poster", "front", "left" if rng.random() < 0.5 else "right", "immediate", 0.03, 0.1)
    return s


def _texts(s: _Scene, kind: str, place: Place, noise: float) -> None:
    rng = s.rng
    misread = 0.25 * noise
    if place.sign is not None:
        arrow = _ARROW_MARKS[place.sign][int(rng.integers(2))]
        text = "A301-A310" if rng.random() < 0.5 else "301-310"
        body = f"{text} {arrow}" if rng.random() > 0.08 * noise else text  # arrow lost
        s.fact("signboard", "front", "front", "distant", 0.02, 0.08)
        s.text(body, "front", "front", "distant", misread)
        if rng.random() < 0.5:  # the other wing's sign points elsewhere
            other = {"left": "right", "right": "left", "front": "left"}[place.sign]
            s.text(f"A311-A320 {_ARROW_MARKS[other][0]}", "front", "front", "distant", misread)
    if place.plate is not None:
        s.fact("door", "front", "front", place.plate, 0.1, 0.3)
        s.text("306" if rng.random() < 0.7 else "Room 306", "front", "front", place.plate, misread)
    if kind == "passing_plates" or rng.random() < 0.15:
        room = str(int(rng.choice([302, 304, 308, 312, 314])))
        cam: CameraName = "left" if rng.random() < 0.5 else "right"
        s.text(room, cam, "front", "immediate", misread)
    if rng.random() < 0.05:
        s.text("EXIT", "front", "front", "distant", misread)


def _goal_similarity(rng: np.random.Generator, place: Place) -> float | None:
    if rng.random() < 0.5:
        return None  # the offline encoder: no vision-text similarity
    if place.plate == "immediate":
        return round(float(rng.uniform(0.82, 0.95)), 3)
    # Corridors near the goal look like it: similarity alone must never mean arrival.
    return round(float(rng.uniform(0.3, 0.9)), 3)


def generate(n: int, seed: int = 0, *, noise: float = 1.0, goal: Goal = GOAL) -> Iterator[LabelledScene]:
    """``n`` labelled scenes; ``noise`` scales slivers, drops and misreads (0 = clean)."""
    rng = np.random.default_rng(seed)
    kinds = list(PLACES)
    weights = np.array([PLACES[k][0] for k in kinds])
    table = synthetic_table(goal)
    for i in range(n):
        kind = kinds[int(rng.choice(len(kinds), p=weights / weights.sum()))]
        place = PLACES[kind][1]
        if place.sign in ("left", "right") and rng.random() < 0.5:  # mirror the junction's sign
            flipped = "right" if place.sign == "left" else "left"
            place = replace(place, sign=flipped, action=RIGHT if flipped == "right" else LEFT)
        s = _describe(place, rng, noise)
        _texts(s, kind, place, noise)
        scene = SceneDescription(
            seq=i,
            stamp=1000.0 + i * 0.5,
            spatial=s.spatial(),
            texts=s.texts,
            goal_similarity=_goal_similarity(rng, place),
        )
        yield LabelledScene(scene, table, goal, place.action, place.turnover, kind)
