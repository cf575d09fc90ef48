"""The offline System Two: a rule-based reasoner over the same text cues the VLM reads.

It reads only what would be in the VLM's prompt as text — the goal, the destination text,
OCR results such as ``A301-A310 <-`` and System One's spatial facts — never the simulator's
ground truth. Its order of evidence is a person's: the goal's door plate close by means
arrived; a sign whose room range holds the goal points the way (a line that writes the goal
out as an end first, else the narrowest range; turn when that side is open, else keep
approaching the junction; two lines that list it about as narrowly: straight on),
unless its board lists only rooms already passed (it faces traffic from another way); a far
plate of the goal draws the robot toward it; then door numbers (the plates passed, the first
plate of each arm; only numbers that could be the goal's neighbours); otherwise straight on
while the corridor goes on, else the open side with the most floor, else turn back. What it
knows of the trip comes in the matcher's notes (signs out of view, plates passed, the ways
already taken from a junction).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from iros.shared import signs
from iros.shared import text as text_grammar
from iros.shared.doors import DoorGeometry, at_door, bearing_deg
from iros.shared.messages import (
    Action,
    ActionKind,
    ConditionAction,
    ConditionActionTable,
    Goal,
    OcrText,
    SceneDescription,
)
from iros.shared.openings import (
    APPROACH_FLOOR,
    DIRECTIONS,
    OPEN_FLOOR,
    Direction,
    floor_ahead,
    floor_by_direction,
    opening_ahead,
)

_DIRECTION: dict[str, Direction] = {"left": "left", "right": "right", "forward": "forward"}
Room = text_grammar.Room  # 'A306' -> Room(prefix='A', number=306): the grammar's, as the matcher's


@dataclass(frozen=True)
class Sign:
    """A directional sign read by OCR: the rooms it lists and where its arrow points."""

    low: Room
    high: Room
    direction: Direction
    text: OcrText

    def lists(self, room: Room) -> bool:
        return text_grammar.RoomRange(self.low, self.high).holds(room)

    def names(self, room: Room) -> bool:
        """The line writes the room out: one end of its range (or its one room) is the goal."""
        return self.low.same_room(room) or self.high.same_room(room)

    def numbered_like(self, room: Room) -> bool:
        """Both ends have as many digits as ``room``: a line of its floor's numbering, not a
        fragment OCR cut ('05-20(-' of '205-220 <-' at the image's edge)."""
        width = len(room.digits or str(room.number))
        return all(len(end.digits or str(end.number)) == width for end in (self.low, self.high))

    def specificity(self) -> float:
        """1 for one room, less for a wide range: when two arms' lines both span the goal
        ('203-227 <-' and '205-208 ^' for 207), the narrower one is the better guide, as a
        person reads it (a range is a summary; the wide one holds rooms best reached elsewhere).
        A line that writes the goal out as an end ('304-306 <-' for 306) names a door that
        is that way and outweighs both (``decide``)."""
        span = max(0, self.high.number - self.low.number)
        return SIGN_SPAN_SCALE / (SIGN_SPAN_SCALE + span)


def goal_room(goal: Goal, destination_text: str | None = None) -> Room | None:
    """The room the goal names: the destination text first, else a number in the goal."""
    for text in (destination_text, goal.destination_text):
        if text:
            room = text_grammar.parse_room(text)
            if room is not None:
                return room
    found = text_grammar.destination_from_goal(goal.text)
    return text_grammar.parse_room(found) if found else None


def parse_sign(text: OcrText) -> Sign | None:
    """'A301-A310 <-' -> Sign(A301..A310, left); a room range or number with an arrow
    (iros.shared.text: glyph, ASCII and word arrows)."""
    reading = text_grammar.read(text.text)
    if reading.arrow is None:
        return None
    direction = _DIRECTION[reading.arrow]
    if reading.ranges:
        first = reading.ranges[0]
        return Sign(first.low, first.high, direction, text)
    if reading.rooms:
        room = reading.rooms[0]
        return Sign(room, room, direction, text)
    return None


def is_door_plate(text: OcrText, room: Room) -> bool:
    """An OCR text that names exactly ``room`` without an arrow or a range (a door plate)."""
    return text_grammar.names_room(text.text, room)


_TOWARD: dict[str, Direction] = {"front": "forward", "left": "left", "right": "right"}


# A plate seen within this of the heading hangs in the arm straight on. At a crossing 2 m wide
# a forward arm's first plates (2.6 m in) are within 16° from its mouth on, a side arm's beyond
# 23° from 5 m before it: the side camera's inner edge (15°) and the front camera's outer ones
# (45°) see into the other arms, so the camera alone misplaces them.
ARM_BEARING_DEG = 20.0
# The goal's plate seen within this of the heading is on a wall ahead (1 m aside, 1 m or more
# along); a plate in a side corridor is seen beyond it from that corridor's mouth.
GOAL_PLATE_AHEAD_DEG = 45.0


def plate_direction(text: OcrText, door: DoorGeometry | None) -> Direction:
    """The way a plate's arm goes: by its bearing with the camera geometry, else its camera."""
    if door is None:
        return _TOWARD[text.camera]
    bearing = bearing_deg(text, door)
    if abs(bearing) <= ARM_BEARING_DEG:
        return "forward"
    return "left" if bearing > 0.0 else "right"


def plates_by_direction(
    texts: Sequence[OcrText], room: Room, passed: Sequence[Room] = (), door: DoorGeometry | None = None
) -> dict[Direction, list[Room]]:
    """Door plates in view, by the way they are seen (plate_direction): at eye height, not the
    goal's, not one already passed, and only numbers that could be the goal's neighbours
    (iros.shared.signs)."""
    out: dict[Direction, list[Room]] = {}
    for t in texts:
        reading = text_grammar.read(t.text)
        if reading.kind != "plate" or not signs.at_eye_height(t):
            continue
        for r in reading.rooms:
            if r.same_room(room) or not signs.comparable(r, room) or any(r.same_room(p) for p in passed):
                continue
            out.setdefault(plate_direction(t, door), []).append(r)
    return out


def number_direction(
    room: Room,
    texts: Sequence[OcrText],
    passed: Sequence[Room],
    open_dirs: Sequence[Direction],
    door: DoorGeometry | None = None,
    placed: Sequence[float | None] = (),
    run: bool = True,
) -> tuple[Direction, str] | None:
    """Which way the goal's number lies when no sign lists it, from door numbers alone.

    Door numbers run in order along a corridor: if the plates passed on this corridor (passing
    order; ``placed``: their doors' places, signs.plate_run) climb toward the goal, it is ahead;
    if they run away from it, it is behind. At a
    junction, the first plate of each open arm says which arm's numbers are nearest the goal
    (arms by bearing with the camera geometry ``door``); arms read below and above the goal
    leave the one open arm not read. Returns None when the numbers do not tell (no plates, or a
    tie). ``run=False``: the arms alone (a sign says the goal is not behind)."""
    target = room.number
    numbers, rising = signs.plate_run(passed, room, placed) if run else ([], None)
    if rising is not None:
        low, high = min(numbers), max(numbers)
        ahead = target > high if rising else target < low
        behind = target < low if rising else target > high
        trend = f"plates passed run {numbers[0]}..{numbers[-1]}"
        if ahead and "forward" in open_dirs and len(open_dirs) == 1:
            return "forward", f"{trend}, toward {room}: it is ahead"
        if behind:  # signs.goal_behind's verdict and words, from the run computed here
            return "back", f"{trend}, away from {room}: it is behind"
    arms = plates_by_direction(texts, room, passed, door)
    gaps = {d: min(abs(r.number - target) for r in rs) for d, rs in arms.items() if d in open_dirs}
    if len(open_dirs) >= 2 and gaps:
        best = min(gaps, key=lambda d: gaps[d])
        others = [g for d, g in gaps.items() if d != best]
        unseen = [d for d in open_dirs if d not in gaps]
        # the nearest numbers, clearly nearer than every other arm's (an arm with no plate read
        # may hold the goal too: only a near miss decides against it)
        seen = ", ".join(f"{d}: {min(arms[d], key=lambda r: abs(r.number - target))}" for d in gaps)
        if (not others or gaps[best] < min(others)) and (not unseen or gaps[best] <= NEAR_NUMBERS):
            return best, f"no sign lists {room}; nearest door numbers by arm ({seen}) point {best}"
        # No arm nearest, but the arms read run below the goal and above it (north 11x, east 13x
        # for 122): the goal's numbers are the one arm not read yet. Only with the plates' arms
        # by bearing: by camera, the side cameras' inner edges put the arm ahead to a side.
        below = any(all(r.number < target for r in arms[d]) for d in gaps)
        above = any(all(r.number > target for r in arms[d]) for d in gaps)
        if door is not None and below and above and len(unseen) == 1:
            way = unseen[0]
            return way, f"no sign lists {room}; the arms read ({seen}) run either side of it: {way}"
    return None


def is_close_plate(text: OcrText) -> bool:
    """A plate read large and at eye height: the robot is at that door."""
    _, y0, _, y1 = text.box
    return (y1 - y0) >= PLATE_MIN_HEIGHT and signs.at_eye_height(text)


def goal_door(
    plates: Sequence[OcrText],
    room: Room,
    door: DoorGeometry | None,
    open_dirs: Sequence[Direction],
    walls: Mapping[str, float] | None = None,
) -> RuleDecision | None:
    """Idle at the goal's door; None when no plate of the goal is close.

    With the door geometry a close plate is placed: its door beside the robot is arrival, a
    door still ahead (the plate hangs on the near side of it, or the front camera reads it) is
    driven up to, a door passed is turned back to. A plate read large is up to ~2.5 m from its
    door, so stopping at the plate alone leaves the robot short of it. ``walls`` (the matcher's
    walls note) place a plate by its bearing, as System One's arrival check does."""
    close = [t for t in plates if is_close_plate(t)]
    if not close:
        return None
    if door is None:
        t = close[0]
        why = f"door plate '{t.text}' of room {room} close on the {t.camera} camera"
        return RuleDecision(Action(kind=ActionKind.IDLE), why)
    walls = walls or {}
    placed = [(t, *at_door(t, door, moving=False, wall_m=walls.get(t.camera))) for t in close]  # held
    beside = [(t, off) for t, ok, off in placed if ok]
    if beside:
        t, off = beside[0]
        why = f"door of room {room} beside the robot ({off:+.1f} m; plate '{t.text}', {t.camera} camera)"
        return RuleDecision(Action(kind=ActionKind.IDLE), why)
    offsets = [off for _, _, off in placed if off is not None]
    if offsets and max(offsets) < 0.0:
        passed = f"door of room {room} passed ({max(offsets):+.1f} m along the corridor): turn back"
        return RuleDecision(action_for("back"), passed)
    where = f"{min(o for o in offsets if o > 0):.1f} m ahead" if any(o > 0 for o in offsets) else "ahead"
    if "forward" not in open_dirs:
        t = close[0]
        why = f"door plate '{t.text}' of room {room} close, the way ahead closed: stop here"
        return RuleDecision(Action(kind=ActionKind.IDLE), why)
    return RuleDecision(action_for("forward"), f"door of room {room} {where}: drive up to it")


SIGN_SPAN_SCALE = 10.0  # a 10-room range counts half a single room's line
NEAR_NUMBERS = 20  # an arm's first plate this close to the goal's number outweighs an arm unread
DEAD_END_RANGE_M = 1.0  # a dead end's wall is this close on the range sensor (matcher.dead_end_approach_m)
SIGN_TIE = 0.15  # a turn's sign vote within this share of straight on's is a tie: straight on
PLATE_MIN_HEIGHT = 0.08  # a door plate this tall (image fraction) is within ~1.5 m


def action_for(direction: Direction, turn_degrees: int = 90) -> Action:
    if direction == "left":
        return Action(kind=ActionKind.CCW, degrees=float(turn_degrees))
    if direction == "right":
        return Action(kind=ActionKind.CW, degrees=float(turn_degrees))
    if direction == "back":
        return Action(kind=ActionKind.TURN_BACK)
    return Action(kind=ActionKind.FORWARD)


@dataclass(frozen=True)
class RuleDecision:
    action: Action
    reason: str
    pending: Direction | None = None  # a sign's turn still to take once that side opens


# Signs are read as written for the traveller they face: one mounted on the right-hand wall
# or straight ahead (the keep-right convention of the simulator and most buildings). A sign
# on the left wall faces the other direction of travel, and its arrows would mislead.
SIGN_CAMERAS: tuple[str, ...] = ("front", "right")


def faces_traveller(text: OcrText, sign_cameras: Sequence[str] = SIGN_CAMERAS) -> bool:
    """A sign read by one of ``sign_cameras`` that is not on the left wall of the front view
    (there it faces the traffic coming the other way, as a left camera's sign does)."""
    return text.camera in sign_cameras and not (text.camera == "front" and text.side == "left")


IMAGE_EDGE = 0.01  # a text box this close to the image's left or right border may be cut by it


def at_image_edge(text: OcrText) -> bool:
    """The text's box touches the image's left or right border. A side camera reads a whole
    side-wall board at its inner edge, so such a line still lists what it lists; but what the
    border cut off may be the goal, so it never says the goal is not that way."""
    return text.box[0] <= IMAGE_EDGE or text.box[2] >= 1.0 - IMAGE_EDGE


def _range_listing(
    texts: Sequence[OcrText], room: Room, others: set[int], sign_cameras: Sequence[str]
) -> OcrText | None:
    """A sign line on this traveller's boards (in view and not another traffic's, or recalled)
    whose range or rooms hold ``room``, with or without a readable arrow."""
    for i, text in enumerate(texts):
        if i in others or not faces_traveller(text, sign_cameras):
            continue
        reading = text_grammar.read(text.text)
        if reading.kind == "sign" and reading.lists(room):
            return text
    return None


def _entered_for(notes: Sequence[str], room: Room) -> str | None:
    """The sign line this corridor was entered by (the trip memory's note), if it lists ``room``."""
    line = text_grammar.entered_from_notes(notes)
    return line if line is not None and text_grammar.read(line).lists(room) else None


FRONT_BOARD_WEIGHT = 1.5  # a board the front camera reads faces the traveller; side cameras see others'


def _board_weights(texts: Sequence[OcrText], lines: Mapping[int, Sign]) -> dict[int, float]:
    """Each sign line's weight: its confidence times its board's camera weight
    (FRONT_BOARD_WEIGHT for the front camera's), where a board read by two cameras (a line of
    it read on both) weighs as the better one for all its lines. Two lines of one board are
    then compared by their ranges alone: textureless_a 205 s15 read its board's '204-221 <-' on
    the right camera only and '202-229 ↑' on the front one as well, and straight on outvoted the
    narrower left the same board had given on the right camera alone (44 m for 16.5)."""
    pairs = [(board[0], i) for board in signs.boards(texts) for i in board[1:]]
    first: dict[tuple[str, str, Direction], int] = {}
    for i, sign in lines.items():  # the same line read twice joins its two readings' boards
        pairs.append((first.setdefault((str(sign.low), str(sign.high), sign.direction), i), i))
    factor: dict[int, float] = {}
    for group in signs.connected(len(texts), pairs):
        members = [i for i in group if i in lines]
        best = max((FRONT_BOARD_WEIGHT if texts[i].camera == "front" else 1.0 for i in members), default=1.0)
        factor.update(dict.fromkeys(members, best))
    return {i: texts[i].confidence * factor[i] for i in lines}


def _once_per_line(read: Iterable[tuple[float, Sign]]) -> list[tuple[float, Sign]]:
    """Each line (its rooms and arrow) once, at its best reading's weight: a line read on three
    key frames (now and remembered, as '305-332 ↑' and '305-3321') is one line of a board, and
    must not outvote another line read once."""
    best: dict[tuple[str, str, Direction], tuple[float, Sign]] = {}
    for weight, sign in read:
        key = (str(sign.low), str(sign.high), sign.direction)
        if key not in best or weight > best[key][0]:
            best[key] = (weight, sign)
    return list(best.values())


def decide(
    goal: Goal,
    scene: SceneDescription,
    *,
    destination_text: str | None = None,
    turn_degrees: int = 90,
    pending: Direction | None = None,
    sign_cameras: Sequence[str] = SIGN_CAMERAS,
    door: DoorGeometry | None = None,
) -> RuleDecision:
    """Choose an action from the goal and System One's text cues alone.

    ``pending`` is the trip's memory: a turn a sign asked for before that side was open (the
    sign stands before the junction, so it is out of view by the time the branch opens).
    ``door`` is the matcher's door geometry (iros.shared.doors): with it, the goal's plate
    means arrival only with its door beside the robot, as System One's arrival check says;
    without it, wherever the plate is read close."""
    room = goal_room(goal, destination_text)
    floor = floor_by_direction(scene.spatial)
    ahead = floor_ahead(scene.spatial)
    open_dirs = [d for d in ("forward", "left", "right") if floor[d] >= OPEN_FLOOR[d]]
    # The junction memory (the matcher's note): a way already taken from here led back here,
    # so an untried open way goes first; when every open way was tried, all count again.
    tried = set(text_grammar.ways_from_notes(scene.notes))
    fresh = [d for d in open_dirs if d not in tried]
    if tried and fresh:
        open_dirs = fresh
    again = tried if fresh else set()
    # The executor's protective stop: whatever floor the camera sees, forward only pushes again.
    blocked = text_grammar.blocked_from_notes(scene.notes)
    if blocked:
        open_dirs = [d for d in open_dirs if d != "forward"]
        again = again | {"forward"}

    if room is not None:
        plates = [t for t in scene.texts if is_door_plate(t, room)]
        at_goal = goal_door(plates, room, door, open_dirs, text_grammar.walls_from_notes(scene.notes))
        if at_goal is not None:
            return at_goal
        votes = dict.fromkeys(DIRECTIONS, 0.0)
        cited: dict[Direction, tuple[float, Sign]] = {}
        placed_plates = text_grammar.placed_plates_from_notes(scene.notes)
        passed = [r for r, _ in placed_plates]
        # Boards for another way's traffic, among the texts in view: recalled ones (the trip
        # memory's, vetted when read) carry boxes of other frames and would join a board here.
        in_view = scene.texts[: len(scene.texts) - text_grammar.recalled_from_notes(scene.notes)]
        others = signs.other_traffic(in_view, passed)
        candidates = {
            i: sign
            for i, text in enumerate(scene.texts)
            if (sign := parse_sign(text)) is not None
            and faces_traveller(text, sign_cameras)
            and i not in others
        }
        weights = _board_weights(scene.texts, candidates)
        read = _once_per_line((weights[i], sign) for i, sign in candidates.items())
        # A line that writes the goal out outweighs every line whose range merely spans it.
        named = any(sign.lists(room) and sign.names(room) for _, sign in read)
        # A way's vote is its best line's, not the sum of its lines: the narrowest range is the
        # guide, and two wide lines (one a misread: '301-382 ↑' of '301-302 ↑', glass 305 s14)
        # must not outvote it.
        listing = dict.fromkeys(DIRECTIONS, 0.0)
        against: dict[Direction, list[str]] = {}  # the lines that say the goal is not that way
        for weight, sign in read:
            if not sign.lists(room):
                # A fragment ('05-20'), or a line the image's side border cuts ('43-322(-' of
                # '303-322 <-', glass 305 s14), may hide the goal in what is cut off: no cue.
                if sign.numbered_like(room) and not at_image_edge(sign.text):
                    votes[sign.direction] -= 0.25 * weight  # the goal is not that way
                    against.setdefault(sign.direction, []).append(sign.text.text)
            elif (sign.names(room) or not named) and weight * sign.specificity() > listing[sign.direction]:
                listing[sign.direction] = weight * sign.specificity()
                cited[sign.direction] = (weight, sign)
        for way, vote in listing.items():
            votes[way] += vote
        best = max(DIRECTIONS, key=lambda d: (votes[d], d == "forward"))
        if best != "forward" and votes["forward"] > 0.0 and votes["forward"] >= (1 - SIGN_TIE) * votes[best]:
            best = "forward"  # two lines list the goal about as well (wide ranges): straight on
        if votes[best] > 0.0 and best not in again:
            sign = cited[best][1]
            where = f"sign '{sign.text.text}' on the {sign.text.camera} camera lists room {room}"
            if best in ("left", "right") and ahead >= APPROACH_FLOOR:
                if best not in open_dirs:
                    return RuleDecision(
                        action_for("forward"),
                        f"{where} and points {best}, but the {best} is not open yet: approach the junction",
                        pending=best,
                    )
                if opening_ahead(scene.spatial, best):
                    # The executor's turn drives up to the branch's centre line itself (its side
                    # sensor, at 20 Hz: executor.turn_entry_m); a Forward left the turn to the
                    # next key frame, which on a loaded CPU came with the mouth already behind.
                    return RuleDecision(
                        action_for(best, turn_degrees),
                        f"{where} and points {best}; the opening is just ahead: the turn drives up to it",
                    )
            return RuleDecision(action_for(best, turn_degrees), f"{where} and points {best}")
        if pending is not None and pending in open_dirs:
            if opening_ahead(scene.spatial, pending) and ahead >= APPROACH_FLOOR:
                return RuleDecision(
                    action_for(pending, turn_degrees),
                    f"the {pending} is opening, as the last sign said; just ahead: the turn drives up to it",
                )
            return RuleDecision(
                action_for(pending, turn_degrees), f"the {pending} is open now, as the last sign said"
            )
        if plates:
            # A far plate of the goal: head toward the camera that sees it, if that way is open;
            # with the camera geometry, one seen within GOAL_PLATE_AHEAD_DEG of the heading
            # hangs on a wall of the corridor ahead, whatever camera read it: drive up to it
            # (a side camera's inner edge sees ahead, and a just-left corridor opens beside).
            t = plates[0]
            toward = _TOWARD[t.camera]
            if door is not None and abs(bearing_deg(t, door)) <= GOAL_PLATE_AHEAD_DEG:
                toward = "forward"
            way = toward if toward in open_dirs else "forward"
            if not (blocked and way == "forward"):
                return RuleDecision(
                    action_for(way, turn_degrees), f"door plate '{t.text}' of room {room} seen {toward}"
                )
        avoid = {d for d, v in votes.items() if v < 0.0}
        if len(open_dirs) >= 2 and all(d in avoid for d in open_dirs) and not blocked:
            # The junction's board gives every open way a line of the goal's floor, and none
            # lists the goal: a board lists the rooms ahead of its reader, so the goal is behind
            # (textureless_b 105 s17: '114-115 ↑', '116-117 ->' at a crossing, walked on into a
            # dead end and out of time; the first junction's overlapping '104-122 <-' and
            # '103-117 ↑' had sent it on).
            lines = ", ".join(f"'{line}'" for d in open_dirs for line in against.get(d, []))
            return RuleDecision(
                action_for("back"),
                f"the board lists every open way ({lines}) and none holds room {room}: it is behind",
            )
        open_dirs = [d for d in open_dirs if d not in avoid] or open_dirs
        by_number = number_direction(
            room, scene.texts, passed, open_dirs, door, [at for _, at in placed_plates]
        )
        if by_number is not None and by_number[0] == "back":
            listing = _range_listing(scene.texts, room, others, sign_cameras) or _entered_for(
                scene.notes, room
            )
            if listing is not None:
                # A junction's sign lists the rooms of its branches, never those behind its
                # reader: the goal's range on this traveller's board (its arrow unread) outweighs
                # two plates across the corridor (textureless_a 205 s6: 204 right, 203 left, each
                # side numbered on its own, turned back under '205-227 ^'). So does the sign this
                # corridor was entered by (the trip memory's note): textureless_b 102 s10 turned
                # back on 103, 104 passed on the right under '102-107 <-', 102 on the left ahead.
                by_number = number_direction(
                    room, scene.texts, passed, open_dirs, door, [at for _, at in placed_plates], run=False
                )
        if by_number is not None and by_number[0] not in again:
            way, why = by_number
            return RuleDecision(action_for(way, turn_degrees), why)

    if not open_dirs:
        if blocked:
            return RuleDecision(action_for("back"), "blocked ahead and no open side: turn back")
        clear = text_grammar.range_from_notes(scene.notes)
        if clear is not None and clear > DEAD_END_RANGE_M:
            return RuleDecision(
                action_for("forward"),
                f"no open floor seen, but the range ahead is clear for {clear:.1f} m: on up to the end "
                "before turning back",
                pending=pending,
            )
        return RuleDecision(action_for("back"), "no open floor ahead, left or right: turn back")
    before = f"; taken from here before: {', '.join(sorted(again))}" if again else ""
    if "forward" in open_dirs:  # no cue says turn: keep going, as a person would
        on = f"no sign for the goal; the corridor goes on ahead{before}"
        return RuleDecision(action_for("forward"), on, pending=pending)
    best = max(open_dirs, key=lambda d: floor[d])
    return RuleDecision(
        action_for(best, turn_degrees),
        f"no sign for the goal; most open floor is {best} ({floor[best]:.2f}){before}",
    )


def goal_description(room: Room | None, goal: Goal) -> str:
    if room is None:
        return goal.text
    return f"a door with the room plate '{room}'"


def make_table(goal: Goal, *, request_id: str, turn_degrees: int = 90) -> ConditionActionTable:
    """The rule-based Condition-to-Action table for a goal like "go to room 306"."""
    room = goal_room(goal)
    label = str(room) if room is not None else (goal.destination_text or goal.text[:64])
    turn_r = Action(kind=ActionKind.CW, degrees=float(turn_degrees))
    turn_l = Action(kind=ActionKind.CCW, degrees=float(turn_degrees))
    forward = Action(kind=ActionKind.FORWARD)
    # As the paper's tables (Figure 7): openings map to turns, so a junction, where several
    # rows hold at once, is a turnover; the dead-end row says what makes it a dead end.
    pairs = [
        ("There is a floor on the front side, distant.", forward),
        ("A hallway opens on the left side.", turn_l),
        ("A hallway opens on the right side.", turn_r),
        (f"A sign listing room {label} with an arrow to the left.", turn_l),
        (f"A sign listing room {label} with an arrow to the right.", turn_r),
        (f"A sign listing room {label} with an arrow straight ahead.", forward),
        (
            "A wall is on the front side, immediate; no floor on the front side, distant; "
            "no hallway on the left or right.",
            Action(kind=ActionKind.TURN_BACK),
        ),
        (f"The door plate '{label}' is close.", Action(kind=ActionKind.IDLE)),
    ]
    return ConditionActionTable(
        request_id=request_id,
        goal_id=goal.id,
        destination_text=label,
        goal_description=goal_description(room, goal),
        entries=[ConditionAction(condition=c, action=a) for c, a in pairs],
        backend="rules",
    )
