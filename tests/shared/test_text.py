"""The one OCR text grammar (iros.shared.text), table-driven on strings real OCR emits.

The plate rows are rapidocr's readings of the shared real door-sign photos
(../shared/data/real/door_signs, labels.json primary_text); the sign rows are the forms
signs take in the simulator and in buildings (glyph arrows, ASCII arrows, words).
"""

from __future__ import annotations

import pytest

from iros.shared import text
from iros.shared.text import Line, merge_lines, names_room, parse_room, read

pytestmark = pytest.mark.unit

# text, kind, rooms, ranges, arrow
READINGS = [
    ("A301-A310 <-", "sign", [], ["A301-A310"], "left"),
    ("A301-A310 ←", "sign", [], ["A301-A310"], "left"),
    ("301 to 310 →", "sign", [], ["301-310"], "right"),
    ("A301–A310 ➔", "sign", [], ["A301-A310"], "right"),
    ("303-306 ⇒", "sign", [], ["303-306"], "right"),
    ("^ 310-320", "sign", [], ["310-320"], "forward"),
    ("310-320 ↑", "sign", [], ["310-320"], "forward"),
    ("310-320 个", "sign", [], ["310-320"], "forward"),
    ("306 >", "sign", ["306"], [], "right"),  # a sign to the matcher and the reasoner alike
    ("< 305", "sign", ["305"], [], "left"),
    ("302<-", "sign", ["302"], [], "left"),
    ("Rooms 301-305 left", "sign", [], ["301-305"], "left"),
    ("301-305 straight on", "sign", [], ["301-305"], "forward"),
    ("301-305", "sign", [], ["301-305"], None),  # a range lists rooms: never a door plate
    ("381-303 ->", "text", [], [], "right"),  # descending ends: a misread, neither range nor room
    # rapidocr's misreads of sign lines in `iros eval` (residential, glass): never door plates
    ("503-517-2", "sign", [], ["503-517"], "right"),  # the arrow "->" read as "-2": still right
    ("503-517-7", "sign", [], ["503-517"], None),  # another tail: the range, no direction
    ("503-5172", "sign", [], ["503-517"], None),  # ... as a digit on the high end ('<-' too)
    # '305-332 ↑' read '305-3321': the '1' is its arrow, but a direction only guessed from a
    # digit sent the demo past its turn when the goal's own line ('304-306 <-') went unread
    ("305-3321", "sign", [], ["305-332"], None),
    ("305-3321 <-", "sign", [], ["305-332"], "left"),  # a glyph read beside it says more
    ("A307-A326(-", "sign", [], ["A307-A326"], "left"),  # '<-' read as '(-'
    ("201-202-)", "sign", [], ["201-202"], "right"),  # '->' read as '-)'
    ("501-502-7", "sign", [], ["501-502"], None),
    ("505-50", "text", [], [], None),  # the high end cut off at the image's edge
    ("503-51", "text", [], [], None),
    ("505-0", "text", [], [], None),
    ("581-58SL", "text", [], [], None),
    ("10-250", "plate", ["10-250"], [], None),  # a building-room id keeps its form
    ("Room 306", "plate", ["306"], [], None),
    ("306", "plate", ["306"], [], None),
    ("3O6", "plate", ["306"], [], None),  # letter O read inside a number
    ("A306", "plate", ["A306"], [], None),
    ("A-412", "plate", ["A412"], [], None),
    ("32-076", "plate", ["32-076"], [], None),  # MIT building-room, not the range 32..76
    ("76·155", "plate", ["76-155"], [], None),  # middle dot as separator
    ("E14-102", "plate", ["E14-102"], [], None),
    ("E25 125", "plate", ["E25-125"], [], None),  # building and room printed apart
    ("3103B", "plate", ["3103B"], [], None),
    ("102CCB", "plate", ["102"], [], None),  # lost space
    ("FLOOR1", "text", [], [], None),
    ("MEN", "text", [], [], None),
    ("SEMINAR", "text", [], [], None),
    ("EXIT →", "sign", [], [], "right"),
]


@pytest.mark.parametrize(("text", "kind", "rooms", "ranges", "arrow"), READINGS)
def test_reading(text: str, kind: str, rooms: list[str], ranges: list[str], arrow: str | None) -> None:
    r = read(text)
    assert (r.kind, [str(x) for x in r.rooms], [str(x) for x in r.ranges], r.arrow) == (
        kind, rooms, ranges, arrow,
    )  # fmt: skip


def test_lost_space_is_restored() -> None:
    assert read("FLOOR1").text == "FLOOR 1"
    assert read("ROOM306").rooms[0].number == 306


# OCR text, destination, is it that door's plate
PLATES = [
    ("Room 306", "306", True),
    ("306", "306", True),
    ("A306", "306", True),  # the goal names no wing
    ("A306", "B306", False),
    ("3061", "306", False),
    ("306 >", "306", False),  # an arrow: a sign pointing to the door, not the door
    ("303-306", "306", False),  # a range on a sign
    ("305", "306", False),
    ("E25 125", "E25-125", True),
    ("E25-125", "E25 125", True),
    ("32·076", "32-076", True),
    ("32-079", "32-076", False),
    ("102CCB", "102 CCB", True),
    ("3103B", "3103", False),  # another door (suffix)
    ("306.2", "306", False),  # another door (a sub-room), or a sign line's arrow read as '.2'
    ("306.", "306", True),  # a full stop after the number is no decimal part
    ("Conference Room", "Conference Room", True),  # a destination without a number
    ("Conference Room ->", "Conference Room", False),
]


@pytest.mark.parametrize(("text", "destination", "expected"), PLATES)
def test_names_room(text: str, destination: str, expected: bool) -> None:
    assert names_room(text, destination) is expected


def test_lists_room_in_range_and_wing() -> None:
    assert read("A301-A310 <-").lists(parse_room("306"))
    assert read("A301-A310 <-").lists(parse_room("A306"))
    assert not read("A301-A310 <-").lists(parse_room("B306"))
    assert not read("A301-A310 <-").lists(parse_room("311"))


def test_merge_lines_joins_parts_of_one_plate() -> None:
    # rapidocr on mit_E25-125_Women.jpg: the handwritten room id in two boxes on one line
    parts = [Line("E25", (0.30, 0.40, 0.38, 0.48)), Line("125", (0.40, 0.40, 0.49, 0.48))]
    assert any(names_room(ln.text, "E25-125") for ln in merge_lines(parts))
    # stacked: a name over the number
    stacked = [Line("MEN", (0.4, 0.30, 0.5, 0.36)), Line("E14-294", (0.38, 0.38, 0.55, 0.44))]
    assert "MEN E14-294" in [ln.text for ln in merge_lines(stacked)]
    # far apart: not one plate
    apart = [Line("E25", (0.05, 0.40, 0.12, 0.48)), Line("125", (0.80, 0.40, 0.89, 0.48))]
    assert not any(names_room(ln.text, "E25-125") for ln in merge_lines(apart))


# rapidocr (default models) on the 22 photos of ../shared/data/real/door_signs: every line it
# read per photo, and labels.json's primary_text. The old matching accepted 19 of 22.
REAL_PLATES = [
    (["32-076"], "32-076"), (["32-079", "ELE", "MAC"], "32-079"), (["32-080"], "32-080"),
    (["56-191"], "56-191"), (["8-111", "4NCE", "IT", "ALA"], "8-111"), (["8-113", "WOMEN"], "8-113"),
    (["8-140"], "8-140"), (["E14-102"], "E14-102"), (["MEN", "E14-294"], "E14-294"),
    (["E25 125", "Women"], "E25-125"), (["E25 143", "Whitaker College Computer Facility&"], "E25-143"),
    (["SCHOLARSHIPS.", "BBSI", "@Pitt2009", "102CCB"], "102 CCB"), (["103"], "103"),
    (["114", "KathyEarwood", "ProgramManager/HeadAdvisor"], "114"), (["3103B"], "3103B"),
    (["THESPONTANEOUSUSEOFCONFERENCE", "3108", "CONFERENCE", "InUse"], "3108"), (["3128"], "3128"),
    (["102A", "Conference Room"], "102A"),
]  # fmt: skip


@pytest.mark.parametrize(("lines", "primary"), REAL_PLATES)
def test_real_plates_accepted_and_others_not(lines: list[str], primary: str) -> None:
    assert any(names_room(t, primary) for t in lines)
    # ('102 CCB' names no building, so the door E14-102 would do for it: a goal's missing part
    # is not a mismatch; different numbers always are)
    number = parse_room(primary).number
    others = {p for _, p in REAL_PLATES if parse_room(p).number != number}
    assert not any(names_room(t, other) for t in lines for other in others)


def test_the_plates_note_carries_each_door_place_and_reads_back() -> None:
    note = text.plates_note([("305", 2.46), ("A306", None), ("307", 7.5)])
    assert note == text.PLATES_NOTE + "305 at 2.5 m, A306, 307 at 7.5 m"
    placed = text.placed_plates_from_notes(["Range: ...", note])
    assert [(str(r), at) for r, at in placed] == [("305", 2.5), ("A306", None), ("307", 7.5)]
    assert [str(r) for r in text.plates_from_notes([note])] == ["305", "A306", "307"]
    # a note of the former kind (room ids alone) still reads
    assert [str(r) for r in text.plates_from_notes([text.PLATES_NOTE + "101, 102"])] == ["101", "102"]
    assert text.placed_plates_from_notes([]) == []
