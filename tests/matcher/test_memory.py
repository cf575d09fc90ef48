"""Trip memory: signs and plates read on the way, handed to System Two with each turnover."""

from __future__ import annotations

import math

import pytest

from iros.matcher.embedding import CachedEmbedder
from iros.matcher.memory import JunctionMemory, TripMemory, relative_way
from iros.matcher.trip import SendThink, Trip
from iros.shared.config import MatcherSettings
from iros.shared.messages import ExecutorState, Goal, OcrText, Pose2D, SceneDescription, SpatialFact
from iros.shared.text import entered_from_notes, parse_room, plates_from_notes, ways_from_notes

pytestmark = pytest.mark.unit


def text(t: str, camera: str = "front") -> OcrText:
    box = (0.4, 0.1, 0.6, 0.2) if camera == "front" else (0.4, 0.4, 0.45, 0.45)  # sides: plates
    return OcrText(text=t, camera=camera, box=box, confidence=0.9)


def scene(seq: int, texts: list[OcrText], stamp: float | None = None) -> SceneDescription:
    floor = SpatialFact(label="floor", camera="front", side="front", region="distant", coverage=0.5)
    return SceneDescription(
        seq=seq, stamp=float(seq) if stamp is None else stamp, spatial=[floor], texts=texts
    )


def test_a_sign_read_before_the_corner_is_recalled_at_the_corner() -> None:
    memory = TripMemory(keep_s=30.0)
    memory.on_scene(scene(1, [text("301-310 <-"), text("SEMINAR")]))
    memory.on_scene(scene(2, [text("303", camera="right"), text("309", camera="front")]))
    memory.on_scene(scene(3, [text("303", camera="right"), text("305", camera="left")]))
    memory.on_scene(scene(4, [text("305", camera="left"), text("3O8", camera="left")], stamp=3.5))
    corner = memory.recall(scene(5, [], stamp=4.0))
    # passed: read beside the robot (a side camera) on two key frames; 309 is only ahead so far,
    # and '3O8' (308) was read once
    assert [t.text for t in corner.texts] == ["301-310 <-"]  # posters are not remembered
    assert [str(r) for r in plates_from_notes(corner.notes)] == ["303", "305"]
    assert any("out of view now" in n for n in corner.notes)
    # a sign still in view is not added twice
    assert [t.text for t in memory.recall(scene(5, [text("301-310 <-")])).texts] == ["301-310 <-"]


def test_memory_forgets_after_a_turn_and_after_keep_s() -> None:
    memory = TripMemory(keep_s=10.0)
    memory.on_scene(scene(1, [text("301-310 <-")]))
    assert memory.recall(scene(2, [])).texts
    assert not memory.recall(scene(20, [], stamp=20.0)).texts  # 19 s later: too old
    memory.on_turn_done()
    assert memory.recall(scene(3, [])) == scene(3, [])  # another corridor now


def test_a_sign_read_a_few_metres_back_is_kept_however_long_the_robot_waited() -> None:
    # Three System Two answers at a junction (~20 s each) spend a minute without a metre driven:
    # the sign read 2 m before it is still the one for this junction; 8 m on, it is not.
    memory = TripMemory(keep_s=10.0, keep_m=8.0)
    memory.on_odometry(4.0)
    memory.on_scene(scene(1, [text("205-215 ↑")], stamp=100.0))
    memory.on_odometry(6.0)
    assert [t.text for t in memory.recall(scene(2, [], stamp=160.0)).texts] == ["205-215 ↑"]
    memory.on_odometry(12.5)
    assert not memory.recall(scene(3, [], stamp=161.0)).texts  # 8.5 m and 61 s on
    memory.on_scene(scene(4, [text("301-310 <-")], stamp=170.0))
    memory.on_odometry(30.0)  # 17.5 m in 5 s (a fast robot): time still keeps it
    assert [t.text for t in memory.recall(scene(5, [], stamp=175.0)).texts] == ["301-310 <-"]


def test_a_line_read_again_with_another_arrow_at_the_junction_is_another_ways_board() -> None:
    # glass 309: the traveller's board 2 m before the T says '305-332 ↑'; at the T the right
    # camera reads the board for the side corridor's traffic, '305-332 <-'.
    memory = TripMemory(keep_s=30.0)
    memory.on_scene(scene(1, [text("303-334 <-", camera="right"), text("305-332 ↑", camera="right")]))
    at_t = scene(
        2, [text("305-332 <-", camera="right"), text("301-302 ->", camera="right"), text("304", "left")]
    )
    kept = memory.consistent(at_t)
    assert [t.text for t in kept.texts] == ["301-302 ->", "304"]
    assert any("'305-332 <-'" in n and "'305-332 ↑'" in n and "another way" in n for n in kept.notes)
    assert memory.consistent(scene(3, [text("303-334 <-")])).texts  # the same arrow again: kept
    # a line read without its arrow ('305-3321') is no first reading to contradict
    inferred = TripMemory(keep_s=30.0)
    inferred.on_scene(scene(1, [text("305-3321", camera="right")]))
    assert [t.text for t in inferred.consistent(scene(2, [text("305-332 <-")])).texts] == ["305-332 <-"]
    memory.on_turn_done()  # another corridor: its boards are new
    assert [t.text for t in memory.consistent(at_t).texts] == ["305-332 <-", "301-302 ->", "304"]
    # both boards on one key frame: the nearer (larger) line is the one facing the robot
    near = OcrText(text="305-332 个", camera="right", box=(0.18, 0.0, 0.52, 0.23), confidence=0.9)
    far = OcrText(text="305-332(-", camera="right", box=(0.0, 0.17, 0.08, 0.27), confidence=0.9)
    assert [t.text for t in TripMemory().consistent(scene(5, [far, near])).texts] == ["305-332 个"]


def test_the_trip_leaves_another_ways_board_out_of_what_system_two_sees(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    trip.on_goal(Goal(id="g", text="go to room 309"), 0.0)  # no table yet: every scene is a turnover
    effects = trip.on_scene(scene(1, [text("305-332 ↑", camera="right")]))
    first = next(e for e in effects if isinstance(e, SendThink))
    trip.on_think_reply(first.request.request_id, None, "x", "y")
    effects = trip.on_scene(scene(2, [text("305-332 <-", camera="right")]))
    think = next(e for e in effects if isinstance(e, SendThink))
    assert [t.text for t in think.request.scene.texts] == ["305-332 ↑"]  # remembered, not the other
    assert any("another way's traffic" in n for n in think.request.scene.notes)


def test_the_trips_odometer_sums_the_executors_steps(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(memory_s=5.0, memory_m=8.0), minilm)
    for i, (x, y) in enumerate([(0.0, 0.0), (3.0, 0.0), (3.0, 4.0), (3.0, 4.0), (0.0, 4.0)]):
        trip.on_executor_state(ExecutorState(stamp=float(i), state="Forward", pose=Pose2D(x=x, y=y, yaw=0.0)))
    assert trip.odometer_m == pytest.approx(10.0)  # 3 + 4 + 0 (turning in place) + 3
    trip.on_goal(Goal(id="g", text="go to room 306"), 5.0)
    assert trip.memory.odometer_m == pytest.approx(10.0)  # a new trip's memory starts at the odometer


def test_the_trip_sends_remembered_signs_with_its_turnover(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    trip.on_goal(Goal(id="g", text="go to room 306"), 0.0)  # no table yet: every scene is a turnover
    effects = trip.on_scene(scene(1, [text("301-310 <-")]))
    assert any(isinstance(e, SendThink) for e in effects)
    trip.on_think_reply(
        next(e for e in effects if isinstance(e, SendThink)).request.request_id, None, "x", "y"
    )
    effects = trip.on_scene(scene(2, []))
    think = next(e for e in effects if isinstance(e, SendThink))
    assert [t.text for t in think.request.scene.texts] == ["301-310 <-"]
    # a completed turn starts a new leg
    trip.on_executor_state(ExecutorState(stamp=3.0, state="CCW"))
    trip.on_executor_state(ExecutorState(stamp=4.0, state="Forward"))
    trip.on_think_reply(think.request.request_id, None, "x", "y")
    effects = trip.on_scene(scene(5, []))
    think = next(e for e in effects if isinstance(e, SendThink))
    assert think.request.scene.texts == []


def test_junction_memory_tells_the_ways_taken_on_a_second_visit() -> None:
    # Residential 510 in `iros eval` (seed 0): east from the junction into a dead end, back to
    # the junction heading west; the way north (the goal) is the one not yet taken.
    memory = JunctionMemory(radius_m=3.0)
    east, west = 0.0, math.pi
    assert memory.at_turnover(Pose2D(x=0.0, y=0.0, yaw=east)) == []  # first visit
    for x in (1.0, 2.5, 3.5, 8.0):  # the robot leaves east
        memory.on_pose(Pose2D(x=x, y=0.0, yaw=east))
    memory.on_pose(Pose2D(x=2.0, y=0.0, yaw=west))  # coming back
    ways = memory.at_turnover(Pose2D(x=0.4, y=0.1, yaw=west))
    assert ways == ["forward", "back"]  # west: where it came from first; east: the dead end
    scene = SceneDescription(seq=1, stamp=1.0, texts=[], spatial=[])
    noted = memory.recall(scene, Pose2D(x=0.2, y=0.0, yaw=math.pi / 2))  # facing north now
    assert ways_from_notes(noted.notes) == ["left", "right"]
    far = memory.recall(scene, Pose2D(x=20.0, y=0.0, yaw=east))  # another junction
    assert far.notes == [] and memory.recall(scene, None) is scene


@pytest.mark.parametrize(
    ("heading", "way"),
    [(0.0, "forward"), (math.pi / 2, "left"), (-math.pi / 2, "right"), (math.pi, "back"), (3.0, "back")],
)
def test_relative_way(heading: float, way: str) -> None:
    assert relative_way(heading, 0.0) == way


def test_the_trip_hands_the_ways_taken_from_a_junction_to_system_two(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    trip.on_goal(Goal(id="g", text="go to room 306"), 0.0)  # no table yet: every scene is a turnover

    def at(x: float, yaw: float, stamp: float) -> None:
        trip.on_executor_state(ExecutorState(stamp=stamp, state="Forward", pose=Pose2D(x=x, y=0.0, yaw=yaw)))

    at(0.0, 0.0, 1.0)
    first = next(e for e in trip.on_scene(scene(1, [])) if isinstance(e, SendThink))
    assert ways_from_notes(first.request.scene.notes) == []
    trip.on_think_reply(first.request.request_id, None, "x", "y")
    for x in (2.0, 4.0, 8.0):
        at(x, 0.0, 2.0 + x)
    at(0.3, math.pi, 20.0)  # back at the junction, heading west
    again = next(e for e in trip.on_scene(scene(21, [])) if isinstance(e, SendThink))
    # east was tried; west, behind the robot where the trip began, never was
    assert ways_from_notes(again.request.scene.notes) == ["back"]


def test_where_the_trip_began_the_way_behind_is_untried() -> None:
    """A robot put down facing a dead end (dead_end_behind) must be free to turn round at once:
    the way behind its first pose was never driven. Once it has driven radius_m, it has."""
    memory = JunctionMemory(radius_m=3.0)
    east = 0.0
    memory.on_pose(Pose2D(x=0.0, y=0.0, yaw=east))
    assert memory.at_turnover(Pose2D(x=0.0, y=0.0, yaw=east)) == []
    memory.on_pose(Pose2D(x=2.0, y=0.0, yaw=east))
    assert memory.at_turnover(Pose2D(x=2.0, y=0.0, yaw=east)) == []  # still the start: back untried
    for x in (4.0, 8.0, 12.0):
        memory.on_pose(Pose2D(x=x, y=0.0, yaw=east))
    memory.at_turnover(Pose2D(x=12.0, y=0.0, yaw=east))  # a junction it drove up to
    memory.on_pose(Pose2D(x=12.5, y=0.0, yaw=east))
    assert memory.at_turnover(Pose2D(x=12.2, y=0.0, yaw=east)) == ["back"]  # came from there


def test_another_ways_sign_board_is_not_remembered() -> None:
    # glass seed 0: 301 passed, then the junction's far wall shows the board for traffic from
    # the left branch ('302-318 <' over '301 ->'); the robot's own sign ('302-318 ^') is kept
    memory = TripMemory(keep_s=30.0)
    for k in (1, 2):
        memory.on_scene(scene(k, [text("301", camera="right")]))

    def line(t: str, box: tuple[float, float, float, float]) -> OcrText:
        return OcrText(text=t, camera="front", box=box, confidence=0.9)

    board = [line("302-318 <", (0.7, 0.0, 0.85, 0.1)), line("301 ->", (0.7, 0.1, 0.85, 0.2))]
    own = [line("302-318 ^", (0.1, 0.0, 0.25, 0.1))]
    memory.on_scene(scene(3, board + own))
    assert [t.text for t in memory.recall(scene(4, [])).texts] == ["302-318 ^"]


def test_plates_passed_stand_in_the_order_of_their_doors_not_of_their_reads() -> None:
    """Two plates across the corridor are read in either order (the right camera reads 306,
    5 m on, before the left one reads 305 at 2.5 m, say); placed by bearing and the side wall
    they stand where their doors are, and two placed 2 m or more apart are a run."""
    from iros.shared.doors import DoorGeometry
    from iros.shared.text import placed_plates_from_notes
    from tests.plates import plate

    memory = TripMemory(keep_s=60.0, door=DoorGeometry())
    walls = {"left": 1.0, "right": 1.0}
    memory.on_odometry(10.0)  # the leg began at 0 m
    memory.on_scene(scene(1, [plate("right", 3.0, text="306")]), walls)  # its door at 13.75 m
    memory.on_odometry(11.0)
    memory.on_scene(scene(2, [plate("right", 2.0, text="306"), plate("left", 1.5, text="305")]), walls)
    memory.on_odometry(11.5)
    memory.on_scene(scene(3, [plate("left", 1.0, text="305")]), walls)  # its door at 11.75 m
    placed = memory.placed_plates(3.0)
    assert [room for room, _ in placed] == ["305", "306"]
    assert [at for _, at in placed] == pytest.approx([11.75, 13.75], abs=0.05)
    noted = memory.recall(scene(4, [], stamp=3.0))
    assert [(str(r), round(at or 0, 1)) for r, at in placed_plates_from_notes(noted.notes)] == [
        ("305", 11.8),
        ("306", 13.8),
    ]
    # no side wall measured (an open arm beside the robot): not placed, passed as first read
    unplaced = TripMemory(keep_s=60.0, door=DoorGeometry())
    for seq, texts in enumerate([[plate("right", 3.0, text="306")], [plate("left", 1.0, text="305")]] * 2):
        unplaced.on_scene(scene(seq + 1, texts))
    assert unplaced.placed_plates(4.0) == [("306", None), ("305", None)]


def test_the_leg_starts_the_places_again_after_a_turn() -> None:
    from iros.shared.doors import DoorGeometry
    from tests.plates import plate

    memory = TripMemory(keep_s=60.0, door=DoorGeometry())
    memory.on_odometry(20.0)
    memory.on_turn_done()
    memory.on_odometry(21.0)
    for seq in (1, 2):
        memory.on_scene(scene(seq, [plate("left", 2.0, text="410")]), {"left": 1.0})
    assert memory.placed_plates(2.0) == [("410", pytest.approx(2.25, abs=0.05))]


def test_the_corridor_entered_by_a_signs_turn_remembers_that_sign() -> None:
    """A left turn under '102-107 <-' for room 102: the new corridor's turnovers carry the note
    that it was entered as that sign sends the goal; a turn the sign did not ask for, or a
    turn back, carries none."""
    goal = parse_room("102")
    memory = TripMemory(keep_s=30.0)
    memory.on_scene(scene(1, [text("102-107 <-", camera="right"), text("105-120 ↑", camera="right")]))
    memory.on_turn_done("left", goal)
    recalled = memory.recall(scene(2, [text("103", camera="right")]))
    assert entered_from_notes(recalled.notes) == "102-107 <-"
    memory.on_turn_done("back", goal)  # turned back: no sign asked for that
    assert entered_from_notes(memory.recall(scene(3, [])).notes) is None
    memory.on_scene(scene(4, [text("102-107 <-", camera="right")]))
    memory.on_turn_done("right", goal)  # against the sign
    assert entered_from_notes(memory.recall(scene(5, [])).notes) is None
    memory.on_scene(scene(6, [text("110-120 <-", camera="right")]))
    memory.on_turn_done("left", goal)  # a sign for other rooms
    assert entered_from_notes(memory.recall(scene(7, [])).notes) is None


def test_at_the_junction_just_turned_at_the_entered_ranges_sideways_board_is_another_ways() -> None:
    """residential 510 s26: turned left on '502-518 <-'; beside the mouth the right camera read
    '502-518 ->', the board of the traffic arriving from ahead (its right is this corridor), and
    the robot turned right again. Within entered_within_m of the turn that line is left out with
    a note; the same range straight on is kept, and farther on a sideways line is kept too."""
    goal = parse_room("510")
    memory = TripMemory(keep_s=30.0, entered_within_m=3.0)
    memory.on_scene(scene(1, [text("502-518 <-", camera="right"), text("504-506 ↑", camera="right")]))
    memory.on_turn_done("left", goal)
    beside = scene(2, [text("502-518 ->", camera="right"), text("501 ↑", camera="right")])
    kept = memory.consistent(beside)
    assert [t.text for t in kept.texts] == ["501 ↑"]
    assert any("'502-518 ->'" in n and "'502-518 <-'" in n and "another way" in n for n in kept.notes)
    assert [t.text for t in memory.consistent(scene(3, [text("502-518 ↑")])).texts] == ["502-518 ↑"]
    memory.on_odometry(memory.leg_start_m + 3.5)
    assert [t.text for t in memory.consistent(scene(4, [text("502-518 ->")])).texts] == ["502-518 ->"]
