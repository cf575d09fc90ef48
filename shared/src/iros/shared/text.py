"""The one grammar of the text a robot reads on walls: room numbers, ranges and arrows.

The matcher (conditions, arrival), the reasoner's rules and the evaluation all read OCR text
through this module, so a string means the same thing to every part: ``306 >`` is a sign
pointing right to all of them, ``Room 306`` a door plate, ``A301-A310 ←`` a sign listing ten
rooms. What it handles, each seen from a real OCR engine:

- arrows as glyphs (``→ ← ↑ ↓ ➔ ⇒ ⟵ ▶ 个``), as ASCII (``-> <- => > < ^``, and OCR's
  ``(-`` / ``-)``) and as words (``left``, ``right``, ``ahead``, ``straight on``) next to room
  numbers;
- separators OCR varies: middle dots (``76·155``), en/em dashes, tildes, ``to``;
- lost spaces (``FLOOR1``, ``102CCB``) and letters read into digits (``3O6``, ``1l4``);
- compound room ids (``32-076``, ``E14-102``, ``E25 125``) told from ranges (``301-310``):
  a range's ends have as many digits each and ascend;
- plates whose parts OCR returns as separate lines or boxes (:func:`merge_lines`).

    read("A301-A310 <-")      # Reading(ranges=(A301..A310,), arrow='left') -> a sign
    read("Room 306")          # Reading(rooms=(306,), arrow=None) -> a door plate
    names_room("E25 125", parse_room("E25-125"))  # True
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

Direction = Literal["left", "right", "forward"]

# Glyphs first, longest ASCII marks before their parts ("->" before ">").
ARROW_MARKS: tuple[tuple[str, Direction], ...] = (
    ("<--", "left"), ("-->", "right"), ("<=", "left"), ("=>", "right"), ("<-", "left"), ("->", "right"),
    ("←", "left"), ("⟵", "left"), ("⬅", "left"), ("⇐", "left"), ("◀", "left"), ("◄", "left"),
    ("↤", "left"), ("⇦", "left"), ("🡐", "left"),
    ("→", "right"), ("⟶", "right"), ("➡", "right"), ("➔", "right"), ("➜", "right"), ("➞", "right"),
    ("⇒", "right"), ("▶", "right"), ("►", "right"), ("↦", "right"), ("⇨", "right"), ("🡒", "right"),
    ("↑", "forward"), ("⬆", "forward"), ("⇑", "forward"), ("▲", "forward"), ("⇧", "forward"),
    # Overhead signs use a down arrow for "straight on / here" (ISO 7010 practice in many countries).
    ("↓", "forward"), ("⬇", "forward"), ("⇓", "forward"), ("▼", "forward"),
    ("个", "forward"),  # rapidocr's usual reading of a drawn up-arrow
    # rapidocr's reading of a drawn '<-' / '->' on the simulator's boards, every time its line
    # was read in `iros eval` traces ('305-332(-', 'A307-A326(-'; '201-202-)', 'A301-A302-)')
    ("(-", "left"), ("-)", "right"),
    ("^", "forward"), ("<", "left"), (">", "right"),
)  # fmt: skip
ARROW_WORDS: tuple[tuple[str, Direction], ...] = (
    (r"straight\s+on", "forward"),
    (r"straight\s+ahead", "forward"),
    (r"ahead", "forward"),
    (r"straight", "forward"),
    (r"left", "left"),
    (r"right", "right"),
)
_ARROW_GLYPHS = re.compile("|".join(re.escape(m) for m, _ in ARROW_MARKS))
_ARROW_OF = dict(ARROW_MARKS)
_ARROW_WORD = re.compile(r"\b(" + "|".join(w for w, _ in ARROW_WORDS) + r")\b", re.IGNORECASE)

# Separators OCR emits between the parts of one room id or the two ends of a range.
_DOTS = "·•∙‧⋅・．"
_DASHES = "–—−‐‑‒―~_"
_SEPARATORS = str.maketrans({c: "-" for c in _DOTS + _DASHES})
_LETTER_IN_DIGITS = {"O": "0", "o": "0", "D": "0", "I": "1", "l": "1", "|": "1"}


@dataclass(frozen=True, order=True)
class Room:
    """A room id: optional building part ('E14' of E14-102), letter prefix ('A' of A306),
    number (its digits as printed) and a one-letter suffix ('B' of 3103B)."""

    prefix: str
    number: int
    suffix: str = ""
    building: str = ""
    digits: str = ""

    def __str__(self) -> str:
        body = f"{self.prefix}{self.digits or self.number}{self.suffix}"
        return f"{self.building}-{body}" if self.building else body

    def same_room(self, other: Room) -> bool:
        """The same door: numbers equal; prefix, suffix and building equal where both name one."""

        def agree(a: str, b: str) -> bool:
            return not a or not b or a == b

        return (
            self.number == other.number
            and agree(self.prefix, other.prefix)
            and agree(self.building, other.building)
            and self.suffix == other.suffix
        )


@dataclass(frozen=True)
class RoomRange:
    low: Room
    high: Room

    def holds(self, room: Room) -> bool:
        wing = self.low.prefix or self.high.prefix
        if room.prefix and wing and room.prefix != wing:
            return False
        if room.building and self.low.building and room.building != self.low.building:
            return False
        return self.low.number <= room.number <= self.high.number

    def __str__(self) -> str:
        return f"{self.low}-{self.high}"


Kind = Literal["sign", "plate", "text"]


@dataclass(frozen=True)
class Reading:
    """What one OCR string says: the rooms it names, the ranges it lists, where it points."""

    text: str  # the normalised text
    rooms: tuple[Room, ...] = ()
    ranges: tuple[RoomRange, ...] = ()
    arrow: Direction | None = None
    words: tuple[str, ...] = ()  # other words (upper case), arrows and numbers removed

    @property
    def kind(self) -> Kind:
        """'sign': points a way (an arrow, with rooms or words); 'plate': names rooms without
        an arrow or a range (a door); 'text': anything else (a poster, a notice)."""
        if self.arrow is not None and (self.rooms or self.ranges or self.words):
            return "sign"
        if self.ranges:
            return "sign"  # a range without a readable arrow still lists rooms, it is no door
        if self.rooms:
            return "plate"
        return "text"

    def lists(self, room: Room) -> bool:
        """Whether this text names ``room`` or a range holding it."""
        return any(r.same_room(room) for r in self.rooms) or any(g.holds(room) for g in self.ranges)


def normalise(text: str) -> str:
    """Upper case, NFKC, one kind of separator ('-'), spaces restored (see the module doc)."""
    text = unicodedata.normalize("NFKC", text).translate(_SEPARATORS)
    text = text.replace("\n", " ").replace("\t", " ")
    # Letters OCR reads into a digit run: '3O6' -> '306', '1l4' -> '114'.
    text = re.sub(
        r"(?<=\d)[OoDIl|](?=\d)|(?<=\d\d)[Oo](?!\w)",
        lambda m: _LETTER_IN_DIGITS[m[0]],
        text,
    )
    text = text.upper()
    # Lost spaces between a word and a number: 'FLOOR1' -> 'FLOOR 1', '102CCB' -> '102 CCB'
    # (a letter prefix or suffix of up to two letters stays: A306, 3103B, E14).
    text = re.sub(r"([A-Z]{3,})(?=\d)", r"\1 ", text)
    text = re.sub(r"(\d)(?=[A-Z]{3,})", r"\1 ", text)
    text = re.sub(r"\s*-\s*", "-", text)
    text = re.sub(r"\bTO\b", " TO ", text)
    return " ".join(text.split())


def split_arrow(text: str) -> tuple[str, Direction | None]:
    """``text`` without its arrow marks (glyphs and ASCII) and the first one's direction."""
    found = _ARROW_GLYPHS.search(text)
    if found is None:
        return " ".join(text.split()), None
    return " ".join(_ARROW_GLYPHS.sub(" ", text).split()), _ARROW_OF[found[0]]


_ID = r"[A-Z]{0,2}\d{1,5}[A-Z]?"
# A range may carry a tail OCR made of its arrow ('503-517-2' for '503-517 ->'): the tail is
# dropped, the range kept; '-2' is the drawn '->' (every time in docs/ocr_read_distance.json's
# reads, 6 of 6, and in `iros eval` traces: '208-224-2' of '208-224 ->'), other tails say nothing.
ARROW_TAILS: dict[str, Direction] = {"-2": "right"}
_RANGE = re.compile(rf"(?<![A-Z0-9-])({_ID})\s?(?:-|\bTO\b)\s?({_ID})(-\d{{1,2}})?(?![A-Z0-9-])")
_COMPOUND = re.compile(
    r"(?<![A-Z0-9-])([A-Z]?\d{1,3}|[A-Z]\d{0,3})(?:-|\s)([A-Z]?)(\d{2,4})([A-Z]?)(?![A-Z0-9-])"
)
# A number joined by a dash to another number is part of a range or a compound id, misread
# when it is left over ('581-58SL', '505-0'): never a door plate of its own. Nor is one with
# a decimal part: '306.2' is another room (or a sign line's arrow read as '.2'), not 306.
_SINGLE = re.compile(r"(?<![A-Z0-9-])(?<!\d[.,])([A-Z]{0,2})(\d{2,5})([A-Z]?)(?![A-Z0-9]|-\d|[.,]\d)")
_PART = re.compile(r"^([A-Z]{0,2})(\d{1,5})([A-Z]?)$")


def _room(prefix: str, digits: str, suffix: str = "", building: str = "") -> Room:
    return Room(prefix=prefix, number=int(digits), suffix=suffix, building=building, digits=digits)


def parse_room(text: str) -> Room | None:
    """One room id ('306', 'A306', 'Room 306', '32-076', 'E25 125'), or None."""
    reading = read(text)
    if len(reading.rooms) == 1 and not reading.ranges:
        return reading.rooms[0]
    return None


def read(text: str) -> Reading:
    """Parse one OCR string (see :class:`Reading`)."""
    body, arrow = split_arrow(normalise(text))
    rooms: list[Room] = []
    ranges: list[RoomRange] = []
    tails: list[Direction] = []

    def take_range(m: re.Match[str]) -> str:
        a, b = _PART.match(m[1]), _PART.match(m[2])
        if a is None or b is None:
            return m[0]
        high_digits = b[2]
        # one digit more on the high end: its arrow read as a digit ('503-5172' of '503-517 ->')
        extra = len(high_digits) == len(a[2]) + 1 and len(a[2]) >= 3 and not b[3]
        if extra and int(high_digits[:-1]) > int(a[2]):
            high_digits = high_digits[:-1]
        if len(a[2]) == len(high_digits) and len(a[2]) >= 2:
            low, high = _room(a[1], a[2], a[3]), _room(b[1] or a[1], high_digits, b[3])
            if low.number < high.number:
                ranges.append(RoomRange(low, high))
                if m[3] in ARROW_TAILS:
                    tails.append(ARROW_TAILS[m[3]])
            # ends that descend are a misread ('381-303' of '301-303'): neither range nor room
            return " "
        if m[3]:
            return " "  # 'A-B-C' that is no range: a misread, no room id either
        return m[0]  # '32-076': one room id in two parts, read below

    body = _RANGE.sub(take_range, body)

    def take_compound(m: re.Match[str]) -> str:
        building = m[1]
        if " " in m[0] and not re.search(r"[A-Z]", building):
            return m[0]  # '3 306' is two numbers; only 'E25 125' joins over a space
        if building.isdigit() and len(building) >= len(m[3]):
            # a building part as long as the room number ('505-50', '503-51'): a range whose
            # high end was cut off at the image's edge, not a room id (buildings: '8-111', '32-076')
            return " "
        if building.isalpha():  # 'A-412', 'A 412': a wing letter, written apart
            rooms.append(_room(building + m[2], m[3], m[4]))
        else:
            rooms.append(_room(m[2], m[3], m[4], building))
        return " "

    body = _COMPOUND.sub(take_compound, body)

    def take_single(m: re.Match[str]) -> str:
        rooms.append(_room(m[1], m[2], m[3]))
        return " "

    body = _SINGLE.sub(take_single, body)
    words = [w for w in re.findall(r"[A-Z]+", body)]
    if arrow is None and tails:
        arrow = tails[0]
    if arrow is None and (rooms or ranges):
        found = _ARROW_WORD.search(body)
        if found is not None:
            phrase = " ".join(found[1].lower().split())
            arrow = next(d for w, d in ARROW_WORDS if re.fullmatch(w, phrase))
            words = [w for w in words if w.lower() not in phrase.split()]
    return Reading(
        text=normalise(text), rooms=tuple(rooms), ranges=tuple(ranges), arrow=arrow, words=tuple(words)
    )


def names_room(text: str, room: Room | str) -> bool:
    """Whether OCR ``text`` is a door plate of ``room``: names it, no arrow, no range."""
    wanted = parse_room(room) if isinstance(room, str) else room
    if wanted is None:
        return _names_words(text, str(room))
    reading = read(text)
    # A building part the goal names must be read too ('125' alone is not E25-125's door).
    return reading.kind == "plate" and any(
        r.same_room(wanted) and (not wanted.building or r.building == wanted.building) for r in reading.rooms
    )


def _names_words(text: str, destination: str) -> bool:
    """A destination with no number ('Conference Room'): its words, in order, as whole words."""
    if split_arrow(text)[1] is not None:
        return False
    wanted = re.findall(r"[A-Z0-9]+", normalise(destination))
    tokens = re.findall(r"[A-Z0-9]+", normalise(text))
    n = len(wanted)
    return bool(wanted) and any(tokens[i : i + n] == wanted for i in range(len(tokens) - n + 1))


_DESTINATION = re.compile(
    r"\b(?:room|office|door|lab|suite|unit|apartment|flat)\s*(?:no\.?|number|#)?\s*"
    r"((?:[A-Za-z]?\d{1,3}[-·.]\s?)?[A-Za-z]{0,2}\d{1,5}[A-Za-z]?)\b",
    re.IGNORECASE,
)
_ANY_NUMBER = re.compile(r"\b(?:[A-Za-z]?\d{1,3}-)?[A-Za-z]{0,2}\d{2,5}[A-Za-z]?\b")


def destination_from_goal(text: str) -> str | None:
    """'go to room 306' -> '306'; the first room-number-like token otherwise; None if none."""
    match = _DESTINATION.search(text)
    if match is not None:
        return match[1]
    match = _ANY_NUMBER.search(text)
    return match[0] if match is not None else None


@dataclass(frozen=True)
class Line:
    """One OCR detection: its text and box (x0, y0, x1, y1 as image fractions)."""

    text: str
    box: tuple[float, float, float, float]


def merge_lines(lines: Sequence[Line], *, gap: float = 0.6) -> list[Line]:
    """Join detections that are parts of one plate: side by side on one line ('E25' '125')
    or stacked with overlapping x ('MEN' over 'E14-294'), when the space between them is at
    most ``gap`` times the text height. Returns the joined lines (parts left alone as well:
    a consumer reads each of them and the joined text)."""
    out: list[Line] = list(lines)
    items = sorted(lines, key=lambda ln: (ln.box[1], ln.box[0]))
    for i, a in enumerate(items):
        for b in items[i + 1 :]:
            ax0, ay0, ax1, ay1 = a.box
            bx0, by0, bx1, by1 = b.box
            h = max(ay1 - ay0, by1 - by0, 1e-6)
            same_row = min(ay1, by1) - max(ay0, by0) > 0.5 * min(ay1 - ay0, by1 - by0)
            if same_row:
                left, right = (a, b) if ax0 <= bx0 else (b, a)
                if 0.0 <= right.box[0] - left.box[2] <= gap * h:
                    out.append(_joined(left, right))
                continue
            overlap_x = min(ax1, bx1) - max(ax0, bx0) > 0.3 * min(ax1 - ax0, bx1 - bx0)
            if overlap_x and 0.0 <= by0 - ay1 <= gap * h:
                out.append(_joined(a, b))
    return list(dict.fromkeys(out))


def _joined(a: Line, b: Line) -> Line:
    box = (min(a.box[0], b.box[0]), min(a.box[1], b.box[1]), max(a.box[2], b.box[2]), max(a.box[3], b.box[3]))
    return Line(f"{a.text} {b.text}", box)


# The trip memory's note on a turnover scene (matcher -> reasoner): plain text both System Two
# backends read, the VLM in its prompt and the rule reasoner through plates_from_notes.
MEMORY_NOTE = "Trip memory"
# In passing order: by where their doors stand along the corridor when the memory placed every
# one of them (metres of odometry from where the robot entered the corridor), else as first read.
PLATES_NOTE = f"{MEMORY_NOTE}: door plates passed on this corridor, in passing order: "
# Signs recalled from earlier key frames are appended to the scene's texts; the note says how
# many, so a reader can tell them from what is in view (their boxes are of other frames).
RECALLED_NOTE = f"{MEMORY_NOTE}: signs read earlier on this corridor, out of view now"
_RECALLED_COUNT = re.compile(re.escape(RECALLED_NOTE) + r" \(the last (\d+) texts\)")


def recalled_note(texts: Sequence[str]) -> str:
    """The note for recalled sign texts (as listed) appended at the end of a scene's texts."""
    return f"{RECALLED_NOTE} (the last {len(texts)} texts): " + "; ".join(texts)


def recalled_from_notes(notes: Sequence[str]) -> int:
    """How many of a scene's last texts the trip memory recalled (0 without its note)."""
    for note in notes:
        found = _RECALLED_COUNT.match(note)
        if found:
            return int(found[1])
    return 0


# The robot turned into this corridor the way a sign read before the turn sends the goal: the
# goal's door is in this branch (a junction's board lists its branches' rooms), so door plates
# passed on one side running away from its number do not send it back to that junction.
ENTERED_NOTE = f"{MEMORY_NOTE}: this corridor was entered as a sign read before the turn sends the goal: "


def entered_note(sign_text: str) -> str:
    """The entered-by-sign note, naming the sign line as read ('102-107 <-')."""
    return f"{ENTERED_NOTE}'{sign_text}'"


def entered_from_notes(notes: Sequence[str]) -> str | None:
    """The sign line of the entered-by-sign note, None without the note."""
    for note in notes:
        if note.startswith(ENTERED_NOTE):
            return note[len(ENTERED_NOTE) :].strip().strip("'")
    return None


JUNCTION_NOTE = f"{MEMORY_NOTE}: ways already taken from this junction (relative to the heading now): "
# A turn System Two planned (Decision.then) was carried out by the matcher, or the robot left
# that junction without it: a reasoner that keeps the plan itself must drop it.
PLAN_ENDED_NOTE = f"{MEMORY_NOTE}: the turn planned at the last junction is done or was passed by"
WAYS = ("forward", "left", "right", "back")


def side_missing_note(lines: Sequence[str], way: str, other: str) -> str:
    """The sign lines a planned turn followed, left out: the junction crossed since opened on
    the ``other`` side only, so they hang across from that side corridor's mouth (a board for
    the traffic coming out of it) and their ``way`` is not this corridor's."""
    listed = ", ".join(f"'{t}'" for t in lines)
    return (
        f"{MEMORY_NOTE}: {listed} sent the goal {way}, but the junction just crossed opened on the "
        f"{other} only: a board for the traffic coming out of that side, left out"
    )


# The executor's protective stop, told to System Two: the floor a camera sees ahead can be a
# wall at arm's length (after a recovery), and "Forward" would only push into it again.
BLOCKED_NOTE = "Safety: the way ahead is blocked (ultrasonic range under the stop distance)"


def blocked_from_notes(notes: Sequence[str]) -> bool:
    return any(note.startswith(BLOCKED_NOTE) for note in notes)


# The executor's ultrasonic range straight ahead, told to System Two: a corridor whose floor
# the camera misses (a misread frame) is no dead end while the way ahead measures clear.
RANGE_NOTE = "Range: the way straight ahead is clear for"


def range_note(metres: float) -> str:
    return f"{RANGE_NOTE} {metres:.1f} m (ultrasonic)"


def range_from_notes(notes: Sequence[str]) -> float | None:
    """The metres of the range note, None when there is none."""
    for note in notes:
        if note.startswith(RANGE_NOTE):
            try:
                return float(note[len(RANGE_NOTE) :].split()[0])
            except (IndexError, ValueError):
                return None
    return None


# The executor's side ranges, told to System Two: with the wall's distance a door plate's
# bearing places its door along the corridor (iros.shared.doors), which its size does not.
WALLS_NOTE = "Walls: side walls measured from the cameras (ultrasonic):"


def walls_note(walls: Mapping[str, float]) -> str:
    sides = ", ".join(f"{side} {walls[side]:.2f} m" for side in ("left", "right") if side in walls)
    return f"{WALLS_NOTE} {sides}"


def walls_from_notes(notes: Sequence[str]) -> dict[str, float]:
    """The side walls' distances of the walls note by side, {} when there is none."""
    for note in notes:
        if note.startswith(WALLS_NOTE):
            out: dict[str, float] = {}
            for part in note[len(WALLS_NOTE) :].split(","):
                words = part.split()
                if len(words) == 3 and words[0] in ("left", "right") and words[2] == "m":
                    try:
                        out[words[0]] = float(words[1])
                    except ValueError:
                        continue
            return out
    return {}


def ways_from_notes(notes: Sequence[str]) -> list[str]:
    """The ways of the junction note ('forward', 'left', 'right', 'back'), [] when there is none."""
    for note in notes:
        if note.startswith(JUNCTION_NOTE):
            return [w.strip() for w in note[len(JUNCTION_NOTE) :].split(",") if w.strip() in WAYS]
    return []


def plates_note(plates: Sequence[tuple[str, float | None]]) -> str:
    """The plates-passed note: room ids in passing order, each with its door's place along the
    corridor where the memory placed it ('305 at 9.5 m')."""
    return PLATES_NOTE + ", ".join(r if at is None else f"{r} at {at:.1f} m" for r, at in plates)


def placed_plates_from_notes(notes: Sequence[str]) -> list[tuple[Room, float | None]]:
    """The plates-passed note's rooms in passing order, each with its place (metres) or None
    ([] when there is none)."""
    for note in notes:
        if note.startswith(PLATES_NOTE):
            out: list[tuple[Room, float | None]] = []
            for item in note[len(PLATES_NOTE) :].split(","):
                found = _PLACED_PLATE.fullmatch(item.strip())
                room = parse_room(found[1] if found else item)
                if room is not None:
                    out.append((room, float(found[2]) if found else None))
            return out
    return []


_PLACED_PLATE = re.compile(r"(.+?) at (-?\d+(?:\.\d+)?) m")


def plates_from_notes(notes: Sequence[str]) -> list[Room]:
    """The rooms of the plates-passed note, in passing order ([] when there is none)."""
    return [room for room, _ in placed_plates_from_notes(notes)]
