"""Room-number reasoning when no sign lists the goal (door numbers alone, OCR text only)."""

from __future__ import annotations

import pytest

from iros.reasoner import rules
from iros.shared.doors import DoorGeometry
from iros.shared.messages import Action, ActionKind, Goal, OcrText
from iros.shared.text import PLATES_NOTE, entered_note, parse_room, plates_from_notes, plates_note
from tests.reasoner.scenes import floor, ocr, scene, t_junction, wall

pytestmark = pytest.mark.unit

GOAL = Goal(id="g", text="go to room 214")
ROOM = parse_room("214")
LEFT = Action(kind=ActionKind.CCW, degrees=90.0)
RIGHT = Action(kind=ActionKind.CW, degrees=90.0)
FORWARD = Action(kind=ActionKind.FORWARD)
BACK = Action(kind=ActionKind.TURN_BACK)


EYE = (0.45, 0.40, 0.5, 0.46)  # a door plate's box: at eye height (signs hang in the top of the image)


def rooms(*labels: str) -> list:
    return [parse_room(x) for x in labels]


def plate(label: str, camera: str) -> OcrText:
    return ocr(label, camera=camera, box=EYE)


@pytest.mark.parametrize(("passed", "open_dirs", "expected"), [
    (["201", "203", "205"], ["forward"], "forward"),  # climbing toward 214
    (["230", "226", "222"], ["forward"], "forward"),  # falling toward 214
    (["220", "222", "224"], ["forward"], "back"),  # climbing away: it is behind
    (["212", "210", "208"], ["forward", "left"], "back"),
    (["210", "208"], ["forward", "left"], None),  # two plates (across the corridor?) are no run
    (["205"], ["forward"], None),  # one plate gives no direction
    ([], ["forward"], None),
])  # fmt: skip
def test_numbers_passed_give_the_direction(
    passed: list[str], open_dirs: list[str], expected: str | None
) -> None:
    found = rules.number_direction(ROOM, [], rooms(*passed), open_dirs)
    assert (found[0] if found else None) == expected


def test_first_plate_of_each_arm_at_a_signless_crossing() -> None:
    texts = [plate("230", "left"), plate("210", "right"), plate("250", "front")]
    found = rules.number_direction(ROOM, texts, [], ["forward", "left", "right"])
    assert found is not None and found[0] == "right" and "nearest door numbers" in found[1]
    # an arm not read at all may hold it: a far miss on the arms read decides nothing
    far = [plate("299", "left")]
    assert rules.number_direction(ROOM, far, [], ["left", "right"]) is None


# signless_crossing (services/camera/examples), 0.7 m before the crossing: OCR's boxes as read.
# 112 hangs in the north arm, seen at the front camera's left edge (+42°); 132 in the east arm
# straight on, at the right camera's left edge (-20°); 121 (south arm) faces away, unread.
CROSSING = [
    ocr("112", camera="front", box=(0.0, 0.37, 0.09, 0.46)),
    ocr("132", camera="right", box=(0.05, 0.40, 0.10, 0.46)),
]


def test_a_plates_arm_is_the_way_it_is_seen_not_its_camera() -> None:
    door = DoorGeometry()
    assert [rules.plate_direction(t, door) for t in CROSSING] == ["left", "forward"]
    assert [rules.plate_direction(t, None) for t in CROSSING] == ["forward", "right"]  # by camera
    assert rules.plate_direction(ocr("101", camera="left", box=EYE), door) == "left"  # beside: +63°
    assert rules.plate_direction(ocr("102", camera="right", box=EYE), door) == "right"
    goal = parse_room("122")
    arms = rules.plates_by_direction(CROSSING, goal, door=door)
    assert {d: [str(r) for r in rs] for d, rs in arms.items()} == {"left": ["112"], "forward": ["132"]}


def test_arms_read_either_side_of_the_goal_leave_the_arm_unread() -> None:
    goal, door, three = parse_room("122"), DoorGeometry(), ["forward", "left", "right"]
    found = rules.number_direction(goal, CROSSING, [], three, door)
    assert found is not None and found[0] == "right" and "either side" in found[1], found
    # both arms far below the goal: nothing says which way
    low = [
        ocr("101", camera="front", box=(0.0, 0.37, 0.09, 0.46)),
        ocr("100", camera="right", box=(0.05, 0.40, 0.10, 0.46)),
    ]
    assert rules.number_direction(goal, low, [], three, door) is None
    # two arms unread: either could hold it
    assert rules.number_direction(goal, CROSSING, [], [*three, "back"], door) is None
    # without the camera geometry the arms are by camera, and nothing is inferred by elimination
    assert rules.number_direction(goal, CROSSING, [], three) is None
    # the crossing as the rule reasoner sees it: turn right
    crossing = t_junction(None).model_copy(update={"texts": CROSSING})
    crossing = crossing.model_copy(
        update={"spatial": [*crossing.spatial, floor("front", "front", "distant", 0.5)]}
    )
    decided = rules.decide(Goal(id="g", text="go to room 122"), crossing, door=door)
    assert decided.action == RIGHT, decided


def test_decide_uses_numbers_when_no_sign_lists_the_goal() -> None:
    crossing = t_junction(None)
    crossing = crossing.model_copy(update={"texts": [plate("232", "left"), plate("212", "right")]})
    assert rules.decide(GOAL, crossing).action == RIGHT
    # a sign listing the goal still wins over numbers
    signed = crossing.model_copy(update={"texts": [*crossing.texts, ocr("210-220 <-")]})
    assert rules.decide(GOAL, signed).action == LEFT


def test_decide_turns_back_when_the_plates_passed_run_away_from_the_goal() -> None:
    corridor = scene([floor("front", "front", "distant", 0.6), wall("left", "front"), wall("right", "front")])
    away = corridor.model_copy(update={"notes": [PLATES_NOTE + "220, 222, 224"]})
    assert rules.decide(GOAL, away).action == BACK
    toward = corridor.model_copy(update={"notes": [PLATES_NOTE + "206, 208, 210"]})
    assert rules.decide(GOAL, toward).action == FORWARD
    assert plates_from_notes(toward.notes) == rooms("206", "208", "210")
    # two plates whose doors the trip memory placed 2.8 m apart are a run (dead_end_behind)
    placed = corridor.model_copy(update={"notes": [plates_note([("220", 2.5), ("222", 5.3)])]})
    assert rules.decide(GOAL, placed).action == BACK
    read = corridor.model_copy(update={"notes": [PLATES_NOTE + "220, 222"]})  # not placed
    assert rules.decide(GOAL, read).action == FORWARD
    # textureless_a 205 s6: a board for this traveller lists the goal's range (its arrow unread):
    # a sign never lists the rooms behind its reader, so the run says nothing of "behind"
    for line in ("210-220", "210-220 ↑"):
        listed = placed.model_copy(update={"texts": [ocr(line, camera="right", box=(0.1, 0.05, 0.3, 0.2))]})
        assert rules.decide(GOAL, listed).action == FORWARD, line
    # ... but not another traffic's board (on the left wall) or a range that misses the goal
    for camera, line in (("left", "210-220"), ("right", "201-209")):
        other = placed.model_copy(update={"texts": [ocr(line, camera=camera, box=(0.1, 0.05, 0.3, 0.2))]})
        assert rules.decide(GOAL, other).action == BACK, (camera, line)
    # textureless_b 102 s10: the corridor was entered under a sign for the goal's range (the trip
    # memory's note): the goal is in this branch, one side's run says nothing of "behind"
    entered = placed.model_copy(update={"notes": [*placed.notes, entered_note("210-220 <-")]})
    assert rules.decide(GOAL, entered).action == FORWARD
    elsewhere = placed.model_copy(update={"notes": [*placed.notes, entered_note("221-230 <-")]})
    assert rules.decide(GOAL, elsewhere).action == BACK


# residential seed 0 in `iros eval` (goal 510): what OCR made of the junction's signs, in view
# of the side cameras, beside the real first plates of the arms
@pytest.mark.parametrize(("texts", "passed", "expected"), [
    ([plate("504", "left"), plate("5172", "front")], [], "left"),  # 5172: '517 ->' misread
    ([plate("504", "left"), plate("503-5172", "front")], [], "left"),  # a range, no plate
    ([plate("504", "left"), plate("28", "front")], [], "left"),  # a digit lost
    ([plate("504", "left"), plate("310", "front")], [], "left"),  # another floor's number
    ([plate("504", "left"), plate("502", "front")], ["501", "502"], "left"),  # passed: no arm's
    ([plate("504", "left"), ocr("509", camera="front", box=(0.4, 0.0, 0.5, 0.1))], [], "left"),  # a sign's
    ([plate("504", "left"), plate("509", "front")], [], "forward"),
])  # fmt: skip
def test_arms_read_only_plausible_plates(texts: list[OcrText], passed: list[str], expected: str) -> None:
    found = rules.number_direction(parse_room("510"), texts, rooms(*passed), ["forward", "left"])
    assert found is not None and found[0] == expected, found


def test_plates_passed_ignore_misreads_and_a_side_by_side_run() -> None:
    room = parse_room("510")
    # the trace of residential seed 0: '2' and '5176' of sign lines turned the run to 'behind'
    assert rules.number_direction(room, [], rooms("507", "5176", "28"), ["forward"]) is None
    # one side then the other (503, 504 then 503, 505): no run, no 'behind' from it
    assert rules.number_direction(room, [], rooms("504", "503", "506", "505"), ["forward"]) is None


def test_the_other_traffic_board_is_no_evidence() -> None:
    # glass seed 0, goal 303: at the junction the far wall's board ('302-318 <', '301 ->' with its
    # arrow misread) is for traffic from the left branch; 301 was passed. The robot's own sign
    # says ahead.
    goal = Goal(id="g", text="go to room 303")
    crossing = t_junction(None)
    spatial = [*crossing.spatial, floor("front", "front", "distant", 0.6)]
    board = [
        ocr("302-318<", box=(0.71, 0.0, 0.87, 0.2)),
        ocr("301-)", box=(0.73, 0.09, 0.85, 0.24)),
        ocr("Exit-)", box=(0.74, 0.18, 0.84, 0.3)),
    ]
    own = [ocr("307-321 <-", camera="right", box=(0.1, 0.0, 0.3, 0.1)),
           ocr("302-318 ^", camera="right", box=(0.1, 0.1, 0.3, 0.2))]  # fmt: skip
    passed = [PLATES_NOTE + "301"]
    seen = crossing.model_copy(update={"spatial": spatial, "texts": board + own, "notes": passed})
    decision = rules.decide(goal, seen)
    assert decision.action == FORWARD and "302-318 ^" in decision.reason
    # without the plates passed, the board cannot be told apart: its left arrow is read
    unknown = seen.model_copy(update={"texts": board, "notes": []})
    assert rules.decide(goal, unknown).action != FORWARD


def test_the_board_across_a_side_corridor_is_no_evidence_without_plates_passed() -> None:
    # glass s5, goal 306: on the right wall across from the left branch's mouth, the board for
    # those coming out of it ('302-321 <', '301 ->', 'Exit ->': left and right, none ahead); 301
    # passed but misread '3017', so no plate tells it apart. The corridor goes on: straight on.
    goal = Goal(id="g", text="go to room 306")
    crossing = t_junction(None)
    spatial = [*crossing.spatial, floor("front", "front", "distant", 0.6)]
    board = [
        ocr("302-321<", camera="right", box=(0.18, 0.0, 0.37, 0.15)),
        ocr("301->", camera="right", box=(0.21, 0.07, 0.35, 0.2)),
        ocr("Exit->", camera="right", box=(0.22, 0.16, 0.34, 0.27)),
    ]
    seen = crossing.model_copy(update={"spatial": spatial, "texts": board, "notes": [PLATES_NOTE + "3017"]})
    assert rules.decide(goal, seen).action == FORWARD
    # the same lines facing the robot (the front camera: the end wall of a T) are its own sign
    facing = [t.model_copy(update={"camera": "front", "side": "front"}) for t in board]
    assert rules.decide(goal, seen.model_copy(update={"texts": facing})).action == LEFT


def test_two_wide_ranges_that_both_hold_the_goal_go_straight_on() -> None:
    # textureless_a seed 0, goal 207: '204-226 <-' and '203-227 ^' on one board
    goal = Goal(id="g", text="go to room 207")
    crossing = t_junction(None)
    spatial = [*crossing.spatial, floor("front", "front", "distant", 0.6)]
    board = [ocr("204-226 <-", camera="right", box=(0.1, 0.0, 0.3, 0.1)),
             ocr("203-227 ^", camera="right", box=(0.1, 0.1, 0.3, 0.2))]  # fmt: skip
    seen = crossing.model_copy(update={"spatial": spatial, "texts": board})
    assert rules.decide(goal, seen).action == FORWARD
    # a clearly narrower line still wins: '205-209 <-'
    narrow = [ocr("205-209 <-", camera="right", box=(0.1, 0.0, 0.3, 0.1)), board[1]]
    assert rules.decide(goal, seen.model_copy(update={"texts": narrow})).action == LEFT
