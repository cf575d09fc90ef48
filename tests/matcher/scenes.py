"""Hand-written scenes and tables for the matcher tests."""

from __future__ import annotations

from iros.shared.messages import (
    Action,
    CameraName,
    ConditionAction,
    ConditionActionTable,
    OcrText,
    Region,
    SceneDescription,
    Side,
    SpatialFact,
)

FORWARD = Action.parse("Forward")
LEFT = Action.parse("CCW(90)")
RIGHT = Action.parse("CW(90)")
BACK = Action.parse("TurnBack")
IDLE = Action.parse("Idle")


def fact(label: str, camera: CameraName, side: Side, region: Region, coverage: float = 0.3) -> SpatialFact:
    return SpatialFact(label=label, camera=camera, side=side, region=region, coverage=coverage)


def ocr(text: str, camera: CameraName = "front", side: Side = "front", region: Region = "distant") -> OcrText:
    return OcrText(
        text=text, camera=camera, box=(0.4, 0.3, 0.6, 0.35), confidence=0.9, side=side, region=region
    )


def table(
    *rows: tuple[str, Action], goal_id: str = "g-1", request_id: str = "t1-g-1"
) -> ConditionActionTable:
    return ConditionActionTable(
        request_id=request_id,
        goal_id=goal_id,
        destination_text="306",
        goal_description="a door with the room plate '306'",
        entries=[ConditionAction(condition=c, action=a) for c, a in rows],
        backend="test",
    )


TURNS = table(
    ("There is a floor on the front side, distant.", FORWARD),
    ("There is a floor on the left side.", LEFT),
    ("There is a floor on the right side.", RIGHT),
    ("A sign listing room 306 with an arrow to the left.", LEFT),
    ("A sign listing room 306 with an arrow to the right.", RIGHT),
)


def walls(*, left: bool = True, right: bool = True) -> list[SpatialFact]:
    out = [fact("floor", "front", "down", "immediate", 0.6)]
    if left:
        out += [
            fact("wall", "front", "left", "immediate", 0.5),
            fact("wall", "left", "front", "immediate", 0.7),
        ]
    if right:
        out += [
            fact("wall", "front", "right", "immediate", 0.5),
            fact("wall", "right", "front", "immediate", 0.7),
        ]
    return out


def scene(
    seq: int, spatial: list[SpatialFact], texts: list[OcrText] | None = None, **kw: object
) -> SceneDescription:
    return SceneDescription(seq=seq, stamp=100.0 + seq, spatial=spatial, texts=texts or [], **kw)  # type: ignore[arg-type]


def corridor(seq: int = 1) -> SceneDescription:
    """Straight corridor: floor ahead, walls both sides."""
    return scene(seq, [*walls(), fact("floor", "front", "front", "distant", 0.25)])


def left_corner(seq: int = 2) -> SceneDescription:
    """Wall ahead, the corridor turns left (the left camera looks down it)."""
    return scene(
        seq,
        [
            *walls(left=False),
            fact("wall", "front", "front", "immediate", 0.7),
            fact("floor", "left", "front", "distant", 0.3),
            fact("floor", "front", "left", "distant", 0.2),
        ],
    )


def t_junction(seq: int = 3, texts: list[OcrText] | None = None) -> SceneDescription:
    return scene(
        seq,
        [
            fact("floor", "front", "down", "immediate", 0.6),
            fact("wall", "front", "front", "immediate", 0.7),
            fact("floor", "left", "front", "distant", 0.3),
            fact("floor", "right", "front", "distant", 0.3),
        ],
        texts,
    )


def dead_end(seq: int = 4) -> SceneDescription:
    return scene(seq, [*walls(), fact("wall", "front", "front", "immediate", 0.8)])
