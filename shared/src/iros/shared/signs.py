"""Which OCR texts a traveller on this corridor should trust (pure functions over OCR text).

Two cues a person uses without thinking about them:

- **A sign board for the other traffic.** A junction's sign for those arriving from another
  branch often hangs in view (on the far wall of the junction, or the opposite wall). Its
  lines send the rooms this robot has just walked past somewhere ahead, left or right: a
  sign never lists the rooms behind the reader. So a board (the lines of one sign, stacked in
  one camera's image) with a line naming only rooms already passed on this corridor is for
  someone else, and none of its lines is evidence (not even "the goal is not that way").
  Without a plate passed, its arrows give it away where it hangs on a side wall across from a
  side corridor's mouth (the wall those coming out of it face): it sends rooms left and right
  and none straight on, though this corridor goes on (glass 306 s5, office A308 s4 turned
  into the side corridor on its '302-321 <', meant for those coming out of it).
- **A room number that cannot be on the goal's floor.** Door numbers are compared with the
  goal's only when they could be its neighbours: as many digits, the same floor digit, the
  same building part and wing letter where both have one. Anything else is another floor, or
  OCR's misreading of a sign ('5172' of '517 ->', '28' of '208'), and says nothing about which
  way the goal lies.

The matcher's trip memory (what it remembers as signs) and the rule reasoner (what it votes
with) both use them, so a board means the same to both.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence

from iros.shared import text as grammar
from iros.shared.messages import OcrText

BOARD_GAP = 1.0  # lines of one board: stacked with at most this many line heights between them
BOARD_OVERLAP = 0.5  # ... and overlapping in x by at least this share of the narrower line
PLATE_MIN_CENTRE_Y = 0.25  # plates hang at eye height; signs hang higher (top of the image)
TREND_AGREEMENT = 0.75  # share of the steps between plates passed that must agree for a run
# Two plates placed on the corridor's walls this far apart (their doors, by bearing and the side
# sensor: a few cm) stand in a known order: a run, where two read in passing order are not.
PLACED_RUN_M = 2.0


def _same_board(a: OcrText, b: OcrText) -> bool:
    if a.camera != b.camera:
        return False
    ax0, ay0, ax1, ay1 = a.box
    bx0, by0, bx1, by1 = b.box
    narrower = max(min(ax1 - ax0, bx1 - bx0), 1e-6)
    if min(ax1, bx1) - max(ax0, bx0) < BOARD_OVERLAP * narrower:
        return False
    height = max(ay1 - ay0, by1 - by0, 1e-6)
    gap = max(ay0, by0) - min(ay1, by1)  # negative where they overlap
    return gap <= BOARD_GAP * height


def connected(n: int, pairs: Iterable[tuple[int, int]]) -> list[list[int]]:
    """The groups of 0..n-1 that ``pairs`` join, each in ascending order, groups ordered by
    their first member (union-find; an index no pair names is a group of its own)."""
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in pairs:
        parent[root(i)] = root(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


def boards(texts: Sequence[OcrText]) -> list[list[int]]:
    """The texts grouped into sign boards (indices into ``texts``; a lone text is its own)."""
    n = len(texts)
    pairs = ((i, j) for i in range(n) for j in range(i + 1, n) if _same_board(texts[i], texts[j]))
    return connected(n, pairs)


def names_only_passed(text: str, passed: Sequence[grammar.Room]) -> bool:
    """A line ('501-502 ->', '301 >'; '301-)', its arrow misread) whose every room was passed
    on this corridor."""
    reading = grammar.read(text)
    if not (reading.rooms or reading.ranges):
        return False

    def was_passed(room: grammar.Room) -> bool:
        return any(room.same_room(p) for p in passed)

    ends = [*reading.rooms, *(end for r in reading.ranges for end in (r.low, r.high))]
    return all(was_passed(r) for r in ends)


def crosswise(camera: str, lines: Sequence[grammar.Reading]) -> bool:
    """A board on a side wall (a side camera's) whose lines send rooms left and right and none
    ahead: the end wall of a side corridor's traffic, hung across from that corridor's mouth
    (module doc). A traveller passing along the wall would be told of no way on."""
    arrows = {r.arrow for r in lines if r.kind == "sign"}
    return camera in ("left", "right") and {"left", "right"} <= arrows and "forward" not in arrows


def other_traffic(texts: Sequence[OcrText], passed: Sequence[grammar.Room]) -> set[int]:
    """Indices of the texts on boards meant for traffic from another way (module doc)."""
    out: set[int] = set()
    for board in boards(texts):
        lines = [grammar.read(texts[i].text) for i in board]
        if not any(r.kind == "sign" for r in lines):
            continue  # a door plate (or a plate and its name) is no board
        if any(names_only_passed(texts[i].text, passed) for i in board) or crosswise(
            texts[board[0]].camera, lines
        ):
            out.update(board)
    return out


def at_eye_height(text: OcrText) -> bool:
    """A number read where door plates hang, not in the top of the image where signs do (a
    sign line's fragment, '501' of '501-502 ->', is no door)."""
    return (text.box[1] + text.box[3]) / 2 >= PLATE_MIN_CENTRE_Y


def comparable(room: grammar.Room, goal: grammar.Room) -> bool:
    """Whether door number ``room`` could be a neighbour of ``goal`` on its floor (module doc)."""
    a = room.digits or str(room.number)
    b = goal.digits or str(goal.number)
    if len(a) != len(b) or (len(b) >= 3 and a[0] != b[0]):
        return False
    if room.building != goal.building:
        return False
    return not (room.prefix and goal.prefix and room.prefix != goal.prefix)


def number_trend(numbers: Sequence[int], placed: Sequence[float | None] = ()) -> bool | None:
    """Whether door numbers read in passing order rise (True) or fall (False); None when they
    do not tell: fewer than three (two plates across the corridor are read in either order:
    101 on the left at 3 m and 102 on the right at 5.5 m often come 102 first), or steps that
    disagree more than TREND_AGREEMENT allows (a corridor numbered side by side, or a misread,
    is not a run). Two plates do tell when ``placed`` (each one's door along the corridor, in
    metres, aligned with ``numbers``) puts both on the corridor's walls PLACED_RUN_M apart or
    more: their order is where they stand, not when they were read."""
    steps = [b - a for a, b in itertools.pairwise(numbers) if b != a]
    if len(steps) == 1 and len(placed) == len(numbers):
        first, last = placed[0], placed[-1]
        if first is not None and last is not None and abs(last - first) >= PLACED_RUN_M:
            return (steps[0] > 0) == (last > first)
    if len(steps) < 2:
        return None
    up = sum(1 for d in steps if d > 0)
    down = len(steps) - up
    if max(up, down) < TREND_AGREEMENT * len(steps):
        return None
    return up > down


def plate_run(
    passed: Sequence[grammar.Room], goal: grammar.Room, placed: Sequence[float | None] = ()
) -> tuple[list[int], bool | None]:
    """The numbers of the plates passed that compare with the goal's (passing order, not the
    goal's own) and whether they rise (number_trend; ``placed`` aligned with ``passed``)."""
    keep = [i for i, r in enumerate(passed) if comparable(r, goal) and not r.same_room(goal)]
    numbers = [passed[i].number for i in keep]
    where = [placed[i] for i in keep] if len(placed) == len(passed) else []
    return numbers, number_trend(numbers, where)


def goal_behind(
    passed: Sequence[grammar.Room], goal: grammar.Room, placed: Sequence[float | None] = ()
) -> str | None:
    """Why the goal lies behind, when the plates passed on this corridor (passing order; their
    places as in plate_run) run away from its number and it is outside their run; None when
    they do not say so."""
    run, rising = plate_run(passed, goal, placed)
    if rising is None:
        return None
    if (goal.number < min(run)) if rising else (goal.number > max(run)):
        return f"plates passed run {run[0]}..{run[-1]}, away from {goal}: it is behind"
    return None
