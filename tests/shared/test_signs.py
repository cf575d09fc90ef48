"""Which OCR texts a traveller should trust (iros.shared.signs), table-driven.

The board rows are rapidocr's readings in `iros eval` (glass seed 0, residential seed 0): the
junction's sign for traffic arriving from the other branch hangs in view of the front and
right cameras, and sends the rooms just passed 'right' or 'ahead'.
"""

from __future__ import annotations

import pytest

from iros.shared.messages import OcrText
from iros.shared.signs import boards, comparable, connected, goal_behind, number_trend, other_traffic
from iros.shared.text import parse_room

pytestmark = pytest.mark.unit


def text(t: str, camera: str, box: tuple[float, float, float, float]) -> OcrText:
    return OcrText(text=t, camera=camera, box=box, confidence=0.9)


def rooms(*labels: str) -> list:
    return [parse_room(x) for x in labels]


# glass seed 0 at its first junction, 301 passed: the far wall's board ('302-318 <', '301 ->'
# with its arrow misread, 'Exit ->') is for traffic from the left branch; the right camera's
# '302-318' (the robot's own sign, its arrow unread) is another board.
GLASS = [
    text("302-318<", "front", (0.71, 0.0, 0.87, 0.2)),
    text("301-)", "front", (0.73, 0.09, 0.85, 0.24)),
    text("Exit-)", "front", (0.74, 0.18, 0.84, 0.3)),
    text("308", "left", (0.59, 0.43, 0.63, 0.48)),
    text("→TE-0", "right", (0.0, 0.16, 0.1, 0.27)),
    text("302-318", "right", (0.0, 0.22, 0.09, 0.33)),
]


CROSSWISE = [
    text("302-321<", "right", (0.18, 0.0, 0.37, 0.15)),
    text("301->", "right", (0.21, 0.07, 0.35, 0.2)),
    text("Exit->", "right", (0.22, 0.16, 0.34, 0.27)),
]


def test_boards_group_stacked_lines_of_one_camera() -> None:
    assert sorted(sorted(b) for b in boards(GLASS)) == [[0, 1, 2], [3], [4, 5]]


@pytest.mark.parametrize(("texts", "passed", "expected"), [
    (GLASS, ["301"], {0, 1, 2}),
    (GLASS, [], set()),  # nothing passed yet: no board can be told for the other traffic
    (GLASS, ["301", "302"], {0, 1, 2}),  # '302-318' lists rooms not passed (303..318)
    # residential seed 0: '501-502 ->' over '505-507 <-', 501 and 502 passed
    ([text("505-507<-", "right", (0.15, 0.0, 0.33, 0.17)),
      text("501-502->", "right", (0.15, 0.08, 0.33, 0.23))], ["501", "502"], {0, 1}),
    # only one end of the range passed: the line lists rooms ahead too, the board is the robot's
    ([text("501-509->", "right", (0.15, 0.08, 0.33, 0.23)), text("511 ^", "right", (0.15, 0.0, 0.33, 0.1))],
     ["501", "502"], set()),
    # glass s5, 301 misread as '3017': the board across from the left branch's mouth sends rooms
    # left and right and none ahead, on a side wall: the end wall of that branch's traffic
    (CROSSWISE, [], {0, 1, 2}),
    ([t.model_copy(update={"camera": "front"}) for t in CROSSWISE], [], set()),  # facing the robot
    ([*CROSSWISE, text("303-320 ^", "right", (0.2, 0.25, 0.36, 0.3))], [], set()),  # a way on ahead
    # a door plate passed is no board, even with its name under it
    ([text("301", "right", (0.4, 0.4, 0.5, 0.45)), text("OFFICE", "right", (0.4, 0.46, 0.5, 0.5))],
     ["301"], set()),
])  # fmt: skip
def test_other_traffic(texts: list[OcrText], passed: list[str], expected: set[int]) -> None:
    assert other_traffic(texts, rooms(*passed)) == expected


@pytest.mark.parametrize(("room", "goal", "expected"), [
    ("504", "510", True),
    ("581", "510", True),  # a misread of 501 looks like a neighbour: two-frame confirmation's job
    ("28", "207", False),  # a digit lost
    ("5172", "510", False),  # a digit gained (an arrow read as '2')
    ("310", "510", False),  # another floor
    ("A305", "A310", True),
    ("B305", "A310", False),  # another wing
    ("305", "A310", True),  # a wing not printed
    ("32-076", "32-079", True),
    ("E14-102", "32-079", False),
])  # fmt: skip
def test_comparable(room: str, goal: str, expected: bool) -> None:
    assert comparable(parse_room(room), parse_room(goal)) is expected


@pytest.mark.parametrize(("numbers", "expected"), [
    ([501, 502, 503], True),
    ([230, 226, 222], False),
    ([508, 509, 511, 510, 512], True),  # 3 of 4 steps agree
    ([503, 510, 504, 511], None),  # side by side: up, down, up
    ([505], None),
    ([505, 505], None),
    ([102, 101], None),  # signless_crossing: two plates across the corridor, read 102 first
])  # fmt: skip
def test_number_trend(numbers: list[int], expected: bool | None) -> None:
    assert number_trend(numbers) is expected


@pytest.mark.parametrize(("numbers", "placed", "expected"), [
    ([305, 306], [2.5, 5.3], True),  # dead_end_behind: both doors placed on the walls, 2.8 m apart
    ([102, 101], [5.5, 3.0], True),  # read 102 first, but 101 stands first: they rise
    ([305, 306], [2.5, 3.8], None),  # 1.3 m apart: a placement's error could swap them
    ([305, 306], [2.5, None], None),  # one not placed (no side wall measured)
    ([305, 306], [], None),  # not placed at all: read order
    ([305, 306, 307], [None, None, None], True),  # three: a run as before
])  # fmt: skip
def test_number_trend_of_two_placed_plates(
    numbers: list[int], placed: list[float | None], expected: bool | None
) -> None:
    assert number_trend(numbers, placed) is expected


def test_goal_behind() -> None:
    assert goal_behind(rooms("305", "306", "307"), parse_room("301")) is not None
    assert goal_behind(rooms("305", "306", "307"), parse_room("309")) is None  # ahead
    assert goal_behind(rooms("305", "306"), parse_room("301")) is None  # two plates: no run yet
    assert goal_behind(rooms("305", "306"), parse_room("301"), [2.5, 5.3]) is not None  # placed
    assert goal_behind(rooms("305", "306"), parse_room("307"), [2.5, 5.3]) is None  # ahead
    # misreads and other floors are not a run
    assert goal_behind(rooms("305", "28", "3061"), parse_room("301")) is None


def test_connected_groups_what_pairs_join_even_through_a_chain() -> None:
    # 0-2 and 2-4 join 0, 2 and 4 though no pair names 0 and 4; 1 and 3 stand alone
    assert connected(5, [(0, 2), (4, 2)]) == [[0, 2, 4], [1], [3]]
    assert connected(3, []) == [[0], [1], [2]]
