"""The rule-based System Two on junction scenes with signs (text cues only)."""

from __future__ import annotations

import re

import pytest

from iros.reasoner import rules
from iros.reasoner.backends import RuleBackend, memory_cues
from iros.shared import text as text_grammar
from iros.shared.config import ReasonerSettings
from iros.shared.doors import DoorGeometry
from iros.shared.messages import Action, ActionKind, Goal, OcrText, SceneDescription, ThinkRequest
from tests.plates import plate
from tests.reasoner.scenes import GOAL, floor, ocr, scene, t_junction, wall

pytestmark = pytest.mark.unit

LEFT = Action(kind=ActionKind.CCW, degrees=90.0)
RIGHT = Action(kind=ActionKind.CW, degrees=90.0)
FORWARD = Action(kind=ActionKind.FORWARD)


@pytest.mark.parametrize(
    ("sign", "expected"),
    [
        ("A301-A310 <-", LEFT),
        ("A301-A310 ->", RIGHT),
        ("← 301-310", LEFT),
        ("Rooms 300~309 →", RIGHT),
        ("306 ->", RIGHT),
    ],
)
def test_t_junction_sign_with_the_goal_room_picks_its_arrow(sign: str, expected: Action) -> None:
    assert rules.decide(GOAL, t_junction(sign)).action == expected


def test_sign_for_other_rooms_sends_the_robot_the_other_way() -> None:
    decision = rules.decide(GOAL, t_junction("A311-A320 <-"))
    assert decision.action == RIGHT


def test_two_signs_the_one_listing_the_goal_wins() -> None:
    s = t_junction(None)
    s = s.model_copy(
        update={"texts": [ocr("A311-A320 ->", confidence=0.95), ocr("A301-A310 <-", confidence=0.7)]}
    )
    decision = rules.decide(GOAL, s)
    assert decision.action == LEFT
    assert "A301-A310" in decision.reason


def test_two_lines_listing_the_goal_the_narrower_range_wins() -> None:
    # A sign's wide range can hold rooms best reached another way (the simulator's and real
    # buildings' signs summarise); the narrower line is the better guide, whatever its camera.
    s = t_junction(None)
    wide, narrow = ocr("301-327 <-", confidence=0.95), ocr("305-308 ->", confidence=0.7, camera="right")
    s = s.model_copy(update={"texts": [wide, narrow]})
    decision = rules.decide(GOAL, s)
    assert decision.action == RIGHT and "305-308" in decision.reason


def test_two_lines_of_one_board_are_compared_by_their_ranges_whichever_camera_read_them() -> None:
    # textureless_a 205 s15: the side-wall board '204-221 <-' / '202-229 ↑' read whole on the
    # right camera, its ahead line also on the front camera. The front camera's weight goes to
    # the whole board, so the narrower left line still wins (straight on outvoted it: 44 m for
    # 16.5 m). A board the front camera reads on its own still outweighs another board seen on
    # a side camera (tiny: the T's '305-307 <-' ahead, the other way's '305-307 ↑' at the right).
    goal = Goal(id="trip-1", text="go to room 205", destination_text="205")
    board = [
        ocr("204-221 <-", camera="right", box=(0.05, 0.09, 0.19, 0.23), confidence=0.9),
        ocr("202-229 ↑", camera="right", box=(0.05, 0.14, 0.23, 0.30), confidence=0.9),
    ]
    also = ocr("202-229 ↑", camera="front", box=(0.67, 0.14, 0.81, 0.32), confidence=0.9)
    seen = t_junction(None).model_copy(update={"texts": [*board, also]})
    decision = rules.decide(goal, seen)
    assert decision.action == LEFT and "204-221" in decision.reason
    ahead = ocr("305-307 <-", camera="front", box=(0.4, 0.13, 0.59, 0.17), confidence=0.98)
    other = [
        ocr("304-306 <-", camera="right", box=(0.29, 0.18, 0.42, 0.3), confidence=0.88),
        ocr("305-307 ↑", camera="right", box=(0.28, 0.24, 0.41, 0.33), confidence=1.0),
    ]
    room_305 = Goal(id="trip-1", text="go to room 305", destination_text="305")
    tee = t_junction(None).model_copy(update={"texts": [ahead, *other]})
    assert rules.decide(room_305, tee).action == LEFT


def test_a_board_that_gives_every_open_way_without_the_goal_sends_the_robot_back() -> None:
    # textureless_b 105 s17: at a crossing open ahead and right, its board read '114-115 ↑' and
    # '116-117 ->'; a board lists the rooms ahead of its reader, so 105 is behind. One open way
    # without a line, a line that lists the goal, or a lone open way (a junction still ahead,
    # its side not open yet): no such conclusion.
    goal = Goal(id="trip-1", text="go to room 105", destination_text="105")
    crossing = [floor("front", "front", "distant", 0.4), floor("right", "front", "distant", 0.35)]
    ahead = ocr("114-115 ↑", box=(0.4, 0.10, 0.6, 0.16))
    right = ocr("116-117 ->", box=(0.4, 0.18, 0.6, 0.24))
    decision = rules.decide(goal, scene(crossing, [ahead, right]))
    assert decision.action.kind is ActionKind.TURN_BACK and "it is behind" in decision.reason
    assert rules.decide(goal, scene(crossing, [ahead])).action.kind is not ActionKind.TURN_BACK
    listed = ocr("101-117 ->", box=(0.4, 0.18, 0.6, 0.24))
    assert rules.decide(goal, scene(crossing, [ahead, listed])).action == RIGHT
    corridor = [floor("front", "front", "distant", 0.4)]
    assert rules.decide(goal, scene(corridor, [ahead, right])).action.kind is not ActionKind.TURN_BACK


def test_the_narrowest_line_guides_however_many_wide_lines_point_elsewhere() -> None:
    # glass 305 s14: the board's '304-317 <-' against its '303-322 ↑' and a misread '301-382 ↑'
    # (of another board's '301-302 ↑'): a way's vote is its best line's, so the two wide lines
    # do not add up past the narrow one; and a line the image's border cuts ('43-322(-' of
    # '303-322 <-', read as room 322 to the left) does not say the goal is not left. A whole
    # line at the border still lists what it lists (a side camera's inner edge, office A314 s0).
    goal = Goal(id="trip-1", text="go to room 305", destination_text="305")
    narrow = ocr("304-317 <-", camera="right", box=(0.12, 0.01, 0.30, 0.19), confidence=0.99)
    wide = ocr("303-322 ↑", camera="right", box=(0.10, 0.05, 0.36, 0.29), confidence=0.89)
    misread = ocr("301-382 ↑", camera="left", box=(0.88, 0.14, 0.97, 0.24), confidence=0.9)
    cut = ocr("43-322(-", camera="right", box=(0.0, 0.18, 0.07, 0.27), confidence=0.81)
    seen = t_junction(None).model_copy(update={"texts": [narrow, wide, misread, cut]})
    decision = rules.decide(goal, seen)
    assert decision.action == LEFT and "304-317" in decision.reason
    at_edge = narrow.model_copy(update={"box": (0.0, 0.15, 0.11, 0.27)})
    seen = t_junction(None).model_copy(update={"texts": [at_edge, wide]})
    assert rules.decide(goal, seen).action == LEFT


def test_a_line_read_on_several_key_frames_is_still_one_line() -> None:
    # office A314: the board's '303-329 ↑' read twice (now, and remembered as '303-3291', its
    # arrow read as a digit) must not outvote the narrower '307-326 <-' read once.
    s = t_junction(None)
    narrow = ocr("307-326 <-", camera="right", confidence=0.9)
    wide = [
        ocr("303-329 ↑", camera="right", confidence=0.9),
        ocr("303-3291", camera="right", confidence=0.85),
    ]
    decision = rules.decide(
        Goal(id="trip-1", text="go to room 314", destination_text="314"),
        s.model_copy(update={"texts": [narrow, *wide]}),
    )
    assert decision.action == LEFT and "307-326" in decision.reason


@pytest.mark.parametrize(
    ("named", "spanning", "expected"),
    [
        # the simulator's tiny junction: both lines span 306, only the left one writes it out
        (ocr("304-306 <-"), ocr("305-307 ^"), LEFT),
        # ... read by the right camera passing the board, the named line remembered from afar
        (ocr("304-306 <-", confidence=0.6), ocr("305-307 ^", camera="right", confidence=0.95), LEFT),
        # a narrow spanning line does not outweigh a wide one that names the goal
        (ocr("306-329 ->"), ocr("305-307 ^"), RIGHT),
    ],
)
def test_a_line_that_writes_the_goal_out_beats_one_whose_range_only_spans_it(
    named: OcrText, spanning: OcrText, expected: Action
) -> None:
    s = t_junction(None)
    spatial = [f for f in s.spatial if not (f.camera == "front" and f.side == "front")]
    s = s.model_copy(
        update={"spatial": [*spatial, floor("front", "front", "distant", 0.5)], "texts": [spanning, named]}
    )
    decision = rules.decide(GOAL, s)
    assert decision.action == expected and named.text in decision.reason


def test_the_vlm_is_told_how_to_read_two_lines_that_span_the_goal() -> None:
    cue = "writes the goal's number out"
    assert any(cue in c for c in memory_cues([], ["304-306 <-", "305-307 ^"]))
    assert not any(cue in c for c in memory_cues([], ["304-306 <-", "306"]))  # one range: no cue


def test_the_vlm_is_told_the_door_number_cues_the_rule_reasoner_uses() -> None:
    cues = memory_cues([text_grammar.PLATES_NOTE + "101, 102"])
    numbers = [c for c in cues if c.startswith("Door numbers run in order")]
    assert len(numbers) == 1
    assert "the arm it is seen in" in numbers[0] and "the one arm not read yet" in numbers[0]
    assert not any(c.startswith("Door numbers") for c in memory_cues([]))


def test_other_wing_prefix_does_not_count() -> None:
    goal = Goal(id="g", text="go to room B306")
    assert rules.decide(goal, t_junction("A301-A310 <-")).action == RIGHT  # sign is for wing A
    assert rules.decide(goal, t_junction("B301-B310 <-")).action == LEFT


def test_sign_ahead_of_a_junction_not_yet_reached_keeps_forward() -> None:
    corridor = scene(
        [
            floor("front", "front", "distant", 0.5),
            floor("front", "down", "immediate", 0.6),
            wall("left", "front"),
            wall("right", "front"),
        ]
    )
    corridor = corridor.model_copy(update={"texts": [ocr("A301-A310 <-")]})
    decision = rules.decide(GOAL, corridor)
    assert decision.action == FORWARD
    assert "approach the junction" in decision.reason


def test_goal_door_plate_close_means_arrived_far_means_forward() -> None:
    near = ocr("306", camera="right", region="immediate", box=(0.5, 0.3, 0.7, 0.42))
    s = scene([floor("front", "front")], [near])
    assert rules.decide(GOAL, s).action == Action(kind=ActionKind.IDLE)
    far = ocr("306", camera="front", box=(0.5, 0.4, 0.53, 0.43))
    assert rules.decide(GOAL, scene([floor("front", "front")], [far])).action == FORWARD
    other = ocr("305", camera="right", box=(0.5, 0.3, 0.7, 0.42))
    assert rules.decide(GOAL, scene([floor("front", "front")], [other])).action == FORWARD


def test_with_the_door_geometry_the_goal_plate_means_arrival_only_beside_its_door() -> None:
    # The same geometry as the matcher's arrival check (iros.shared.doors): the rule reasoner
    # stopped 2.2-2.9 m short when it answered Idle wherever the plate was read large.
    door = DoorGeometry()
    corridor = [floor("front", "front", "distant", 0.5), floor("front", "down", "immediate", 0.6)]

    def decide(*texts):  # type: ignore[no-untyped-def]
        return rules.decide(GOAL, scene(corridor, list(texts)), door=door)

    early = decide(plate("right", 1.5))  # right wall: the door is 0.75 m beyond its plate
    assert rules.is_close_plate(plate("right", 1.5))
    assert early.action == FORWARD and "2.2 m ahead" in early.reason
    # System Two answers a robot held still: the door within the tolerance (0.65 m), no lead.
    assert decide(plate("left", 1.0)).action == Action(kind=ActionKind.IDLE)  # door 0.25 m ahead
    assert decide(plate("left", 0.4)).action == Action(kind=ActionKind.IDLE)  # door 0.35 m behind
    assert decide(plate("right", 0.0)).action == FORWARD  # door 0.75 m ahead: System One stops there
    front = ocr("306", camera="front", region="immediate", box=(0.5, 0.3, 0.7, 0.42))
    assert decide(front).action == FORWARD  # no bearing from the front camera: drive on
    # Without the geometry (a deployment that turns arrival_at_door off) the plate alone decides.
    assert rules.decide(GOAL, scene(corridor, [plate("right", 1.5)])).action == Action(kind=ActionKind.IDLE)
    closed = rules.decide(GOAL, scene([wall("front", "front")], [plate("right", 1.5)]), door=door)
    assert closed.action == Action(kind=ActionKind.IDLE)  # the door ahead, but no way on: stop here
    wide = DoorGeometry(plate_door_offset_m=1.5)  # a door 1.5 m left of its plate, passed
    passed = rules.decide(GOAL, scene(corridor, [plate("left", 0.0)]), door=wide)
    assert passed.action == Action(kind=ActionKind.TURN_BACK) and "passed" in passed.reason


def test_the_matchers_walls_note_places_the_goals_door_as_system_one_does() -> None:
    """The plate's box read 40 % too tall puts its door (0.85 m ahead on the left wall: plate
    1.6 m) at 0.39 m, within the tolerance: Idle short of it. With the walls note (the
    executor's left range) the bearing places it: drive on, as the matcher's arrival check would."""
    from iros.shared import text as grammar

    corridor = [floor("front", "front", "distant", 0.5), floor("front", "down", "immediate", 0.6)]
    read = plate("left", 1.6)
    x0, y0, x1, y1 = read.box
    tall = read.model_copy(update={"box": (x0, y0, x1, y0 + 1.4 * (y1 - y0))})
    assert rules.is_close_plate(tall)
    door = DoorGeometry()
    by_size = rules.decide(GOAL, scene(corridor, [tall]), door=door)
    assert by_size.action == Action(kind=ActionKind.IDLE), by_size
    noted = scene(corridor, [tall]).model_copy(
        update={"notes": [grammar.walls_note({"left": 1.0, "right": 1.0})]}
    )
    placed = rules.decide(GOAL, noted, door=door)
    ahead = re.search(r"door of room 306 (\d+\.\d) m ahead", placed.reason)
    assert placed.action == FORWARD and ahead and abs(float(ahead[1]) - 0.85) <= 0.051, placed
    assert grammar.walls_from_notes(noted.notes) == {"left": 1.0, "right": 1.0}
    assert grammar.walls_from_notes([grammar.walls_note({"right": 1.25})]) == {"right": 1.25}
    assert grammar.walls_from_notes(["Trip memory: x"]) == {}


def forward_and_right_open() -> SceneDescription:
    """Floor ahead and to the right, a wall on the left."""
    return scene(
        [
            floor("front", "front", "distant", 0.5),
            floor("front", "down", "immediate", 0.6),
            floor("right", "front", "distant", 0.35),
            wall("left", "front"),
        ]
    )


def test_a_line_cut_at_the_image_edge_says_nothing_against_its_way() -> None:
    # textureless_a 209: '05-20(-' is '205-220 <-' cut at the right camera's edge; read as rooms
    # 5-20 it told "209 is not left" and outvoted the whole line
    s = t_junction(None)
    texts = [
        ocr("205-220<-", camera="right", confidence=1.0),
        ocr("203-228 ↑", camera="right", confidence=0.91),
        ocr("05-20(-", camera="right", confidence=0.86),
    ]
    goal = Goal(id="trip-1", text="go to room 209", destination_text="209")
    decision = rules.decide(goal, s.model_copy(update={"texts": texts}))
    assert decision.action == LEFT and "205-220" in decision.reason, decision
    # a whole line of the floor's numbering that leaves 209 out still counts against its way
    other = ocr("211-220 <-", camera="right", confidence=0.86)
    texts = [*texts[:2], other]
    assert rules.decide(goal, s.model_copy(update={"texts": texts})).action == FORWARD


def test_a_recalled_sign_never_joins_a_board_in_view() -> None:
    # textureless_a 209: at the junction the right camera reads the board for another way's
    # traffic ('201-202 ->', rooms passed); the traveller's '205-220 <-', read 15 m back with a
    # box where that board is now, is recalled: it is no line of that board.
    s = t_junction(None)
    board = ocr("201-202 ->", camera="right", confidence=0.9).model_copy(
        update={"box": (0.12, 0.11, 0.28, 0.25)}
    )
    recalled = ocr("205-220 <-", camera="right", confidence=0.9).model_copy(
        update={"box": (0.12, 0.01, 0.3, 0.19)}
    )
    notes = [
        text_grammar.PLATES_NOTE + "202, 201",
        text_grammar.recalled_note(["'205-220 <-' (right camera)"]),
    ]
    goal = Goal(id="trip-1", text="go to room 209", destination_text="209")
    decision = rules.decide(goal, s.model_copy(update={"texts": [board, recalled], "notes": notes}))
    assert decision.action == LEFT and "205-220" in decision.reason, decision
    # in view, the same two lines are one board for another way's traffic
    together = s.model_copy(update={"texts": [board, recalled], "notes": notes[:1]})
    assert "no sign for the goal" in rules.decide(goal, together).reason


def test_the_goals_plate_seen_ahead_by_a_side_camera_is_driven_up_to_not_turned_to() -> None:
    # residential 507: just turned east at a corner, the corridor left behind opens on the
    # right; the right camera's inner edge reads 507 2.5 m along the right wall (-22°): ahead.
    door = DoorGeometry()
    ahead = plate("right", 2.5, text="306")
    decision = rules.decide(GOAL, forward_and_right_open().model_copy(update={"texts": [ahead]}), door=door)
    assert decision.action == FORWARD and "seen forward" in decision.reason, decision
    # in the corridor opening on the right (3 m in, 0.4 m ahead: -82°) it is that way
    branch = plate("right", 0.4, wall_m=3.0, text="306")
    decision = rules.decide(GOAL, forward_and_right_open().model_copy(update={"texts": [branch]}), door=door)
    assert decision.action == RIGHT, decision
    # without the camera geometry the camera that read it decides, as before
    assert rules.decide(GOAL, forward_and_right_open().model_copy(update={"texts": [ahead]})).action == RIGHT


def test_a_way_already_taken_from_the_junction_is_not_taken_again() -> None:
    # Back at a junction from a dead end (the matcher's junction note): forward leads back to
    # the start, back to the dead end; the open right is the way not yet tried.
    s = forward_and_right_open()
    assert rules.decide(GOAL, s).action == FORWARD  # a first visit: the corridor goes on
    note = text_grammar.JUNCTION_NOTE + "forward, back"
    again = rules.decide(GOAL, s.model_copy(update={"notes": [note]}))
    assert again.action == RIGHT
    # every open way taken: they all count again (the normal choice)
    everything = text_grammar.JUNCTION_NOTE + "forward, right, back"
    assert rules.decide(GOAL, s.model_copy(update={"notes": [everything]})).action == FORWARD


def test_blocked_ahead_by_the_executors_protective_stop_never_answers_forward() -> None:
    # Seen under load: after a recovery the robot faced a wall at 0.34 m, the camera still saw
    # floor ahead, System Two said "the corridor goes on ahead" and the robot held for good.
    s = forward_and_right_open()
    assert rules.decide(GOAL, s).action == FORWARD
    blocked = s.model_copy(update={"notes": [text_grammar.BLOCKED_NOTE]})
    assert rules.decide(GOAL, blocked).action == RIGHT  # the open side
    closed = scene([floor("front", "front", "distant", 0.5), wall("left", "front"), wall("right", "front")])
    closed = closed.model_copy(update={"notes": [text_grammar.BLOCKED_NOTE]})
    decision = rules.decide(GOAL, closed)
    assert decision.action == Action(kind=ActionKind.TURN_BACK) and "blocked ahead" in decision.reason
    # a sign pointing straight on does not override the block either
    signed = scene(
        [floor("front", "front", "distant", 0.5), floor("right", "front", "distant", 0.35)],
        [ocr("304-306 ↑")],
    ).model_copy(update={"notes": [text_grammar.BLOCKED_NOTE]})
    assert rules.decide(GOAL, signed).action != FORWARD


def test_without_signs_the_most_open_direction_wins() -> None:
    s = scene([floor("front", "front", coverage=0.1), floor("right", "front", coverage=0.6)])
    assert rules.decide(GOAL, s).action == RIGHT


def test_dead_end_turns_back() -> None:
    s = scene([wall("front", "front"), wall("left", "front"), wall("right", "front")])
    assert rules.decide(GOAL, s).action == Action(kind=ActionKind.TURN_BACK)


def test_no_floor_seen_with_the_range_clear_ahead_is_no_dead_end_yet() -> None:
    """A frame whose floor segmentation missed the corridor (residential 510 seed 1: 'no open
    floor' 11 m before the corridor's end, the robot turned back and ran out of time): the
    executor's range straight ahead (the matcher's note) says the way is clear."""
    from iros.shared import text as grammar

    walls = scene([wall("front", "front"), wall("left", "front"), wall("right", "front")])
    clear = walls.model_copy(update={"notes": [grammar.range_note(4.2)]})
    on = rules.decide(GOAL, clear)
    assert on.action == FORWARD and "clear for 4.2 m" in on.reason
    close = walls.model_copy(update={"notes": [grammar.range_note(0.7)]})
    assert rules.decide(GOAL, close).action == Action(kind=ActionKind.TURN_BACK)
    assert grammar.range_from_notes([grammar.range_note(4.2)]) == 4.2
    assert grammar.range_from_notes(["Memory: x"]) is None


def test_goal_room_from_text_or_destination() -> None:
    assert str(rules.goal_room(Goal(id="g", text="please go to room 306"))) == "306"
    assert str(rules.goal_room(Goal(id="g", text="find the lab", destination_text="A-412"))) == "A412"
    assert rules.goal_room(Goal(id="g", text="find the kitchen")) is None


def test_rule_table_for_go_to_room_306() -> None:
    backend = RuleBackend(ReasonerSettings())
    from iros.shared.messages import TableRequest

    table = backend.make_table(TableRequest(request_id="r", goal=Goal(id="trip", text="go to room 306")))
    assert table.destination_text == "306" and table.goal_id == "trip"
    assert 6 <= len(table.entries) <= 9
    actions = {e.action for e in table.entries}
    assert {FORWARD, LEFT, RIGHT, Action(kind=ActionKind.IDLE)} <= actions
    assert table.backend == "rules"


def test_rule_backend_decision_names_its_request_and_cue() -> None:
    request = ThinkRequest(request_id="q9", goal=GOAL, scene=t_junction("A301-A310 <-"))
    decision = RuleBackend(ReasonerSettings()).think(request)
    assert decision.request_id == "q9" and decision.source == "system2"
    assert decision.action == LEFT and "A301-A310" in decision.reason
    assert decision.seq == request.scene.seq


def test_a_signs_turn_is_remembered_until_that_side_opens_through_the_backend() -> None:
    backend = RuleBackend(ReasonerSettings())
    corridor = scene(
        [
            floor("front", "front", "distant", 0.5),
            floor("front", "down", "immediate", 0.6),
            wall("left", "front"),
            wall("right", "front"),
        ],
        [ocr("A301-A310 <-", camera="right")],
    )
    branch_open = scene(
        [
            floor("front", "front", "distant", 0.5),
            floor("left", "front", "distant", 0.5),
            wall("right", "front"),
        ],
        seq=9,
    )  # the sign is out of view now

    def think(s, rid: str):
        return backend.think(ThinkRequest(request_id=rid, goal=GOAL, scene=s)).action

    first = backend.think(ThinkRequest(request_id="k1", goal=GOAL, scene=corridor))
    # the plan goes out with the answer, so the matcher can carry it out without asking again
    assert first.action == FORWARD and first.then == Action.parse("CCW(90)")
    assert think(branch_open, "k2") == Action.parse("CCW(90)")
    fresh = RuleBackend(ReasonerSettings())  # without the memory the branch alone says nothing
    plain = fresh.think(ThinkRequest(request_id="k3", goal=GOAL, scene=branch_open))
    assert plain.action == FORWARD and plain.then is None
    # the matcher carried the turn out (or the robot passed it by): the plan is dropped
    from iros.shared import text as grammar

    backend.think(ThinkRequest(request_id="k4", goal=GOAL, scene=corridor))
    ended = branch_open.model_copy(update={"notes": [grammar.PLAN_ENDED_NOTE]})
    assert think(ended, "k5") == FORWARD


def test_a_sign_on_the_left_wall_faces_the_other_way_and_is_not_followed() -> None:
    left_wall_sign = t_junction(None).model_copy(update={"texts": [ocr("A301-A310 ->", camera="left")]})
    assert rules.decide(GOAL, left_wall_sign).reason.startswith("no sign for the goal")
    right_wall_sign = t_junction(None).model_copy(update={"texts": [ocr("A301-A310 ->", camera="right")]})
    assert rules.decide(GOAL, right_wall_sign).action == Action.parse("CW(90)")
    # the front camera sees the far left wall of a junction: that sign faces the other way too
    far_left = ocr("A301-A310 ->").model_copy(update={"side": "left"})
    ahead = ocr("A301-A310 ->").model_copy(update={"side": "front"})
    assert rules.decide(GOAL, t_junction(None).model_copy(update={"texts": [far_left]})).reason.startswith(
        "no sign for the goal"
    )
    assert rules.decide(GOAL, t_junction(None).model_copy(update={"texts": [ahead]})).action == Action.parse(
        "CW(90)"
    )


def test_a_range_written_high_to_low_is_a_misread_not_a_sign() -> None:
    # '301-303 ->' read as '381-303 ->' must not send a robot bound for 306 to the right
    assert rules.parse_sign(ocr("381-303 ->")) is None
    assert rules.parse_sign(ocr("301-303 ->")) is not None
    goal = Goal(id="g", text="go to room 306")
    misread = t_junction(None).model_copy(update={"texts": [ocr("381-303 ->", camera="right")]})
    assert rules.decide(goal, misread).reason.startswith("no sign for the goal")


def test_a_signed_turn_to_an_opening_just_ahead_is_the_turn() -> None:
    # the left branch is open to the side camera, but the front camera still sees its floor
    # ahead on the left: the turn itself (the executor's entry drives up to the branch's centre
    # line on its side sensor: executor.turn_entry_m); a Forward left the turn to the next key
    # frame, which on a loaded CPU came with the mouth behind (demo --load 0.66, run 2)
    sign = ocr("A301-A310 <-", camera="right")
    side_branch = [  # the corridor goes on; the left camera looks down a branch
        floor("front", "front", "distant", 0.3),
        floor("front", "front", "immediate", 1.0),
        floor("left", "front", "distant", 0.35),
    ]
    beside = scene(side_branch, [sign])
    ahead = beside.model_copy(update={"spatial": [*beside.spatial, floor("front", "left", "immediate", 0.1)]})
    approaching = rules.decide(GOAL, ahead)
    assert approaching.action == Action.parse("CCW(90)") and approaching.pending is None
    assert "the turn drives up to it" in approaching.reason
    assert rules.decide(GOAL, beside).action == Action.parse("CCW(90)")
    remembered = rules.decide(GOAL, ahead.model_copy(update={"texts": []}), pending="left")
    assert remembered.action == Action.parse("CCW(90)") and remembered.pending is None
    assert rules.decide(GOAL, beside.model_copy(update={"texts": []}), pending="left").action == Action.parse(
        "CCW(90)"
    )
