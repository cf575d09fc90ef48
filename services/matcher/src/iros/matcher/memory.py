"""Trip memory: the signs and door plates read on the way, kept for the decisions ahead.

A sign stands before its junction, so by the time the branch opens beside the robot (the
turnover System Two is asked about) the sign is out of view; a door plate read 5 m back
says which way the numbers run. The matcher sees every key frame, System Two only the
turnovers, so the matcher keeps what was read and hands it over with each turnover.

What is remembered is keyed by the *leg* of the trip (the stretch since the last completed
turn, from executor/state), by time and by the way driven: a sign read on this corridor
within ``keep_s``, or fewer than ``keep_m`` metres of odometry back, is still about the
junction ahead (a robot holding at the junction for System Two answers drives nowhere, so the
sign it read 2 m before stays); one read before the last turn is about another corridor.
Only OCR text and the executor's own state go in, never the simulator's pose.

    memory.on_odometry(metres)          # executor/state: the way driven so far (odometer)
    scene = memory.consistent(scene)   # every key frame: lines contradicting earlier ones out
    memory.on_scene(scene, walls)      # every key frame (walls: the side sensors, placing plates)
    memory.on_turn_done(way, goal)     # the executor finished a CW/CCW/TurnBack
    memory.recall(scene)               # a turnover: what to add to the scene for System Two
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping
from dataclasses import dataclass, field

from iros.shared import signs
from iros.shared import text as grammar
from iros.shared.doors import DoorGeometry, door_placement
from iros.shared.messages import OcrText, Pose2D, SceneDescription

MEMORY_NOTE = grammar.MEMORY_NOTE


@dataclass(frozen=True)
class Sighting:
    text: OcrText
    stamp: float
    leg: int
    kind: str  # 'sign' or 'plate' (iros.shared.text.Reading.kind)
    rooms: tuple[str, ...] = ()  # a plate's room ids, parsed once
    driven_m: float = 0.0  # the odometer when it was read
    # a plate's door along this leg (metres of odometry from the leg's start), placed by its
    # bearing and the side wall (iros.shared.doors); None when not so placed
    at_m: float | None = None


def sign_keys(texts: list[OcrText], goal: grammar.Room | None) -> frozenset[tuple[str, ...]]:
    """What the sign lines among ``texts`` say of the goal's way, as (range or room, arrow):
    only lines with an arrow whose range holds the goal or that name it (any line with an
    arrow when the goal is not a room number). The same line read again, on another key frame
    or in OCR's other spelling of its arrow ('(-' for '<-'), is the same pair."""
    out: set[tuple[str, ...]] = set()
    for t in texts:
        r = grammar.read(t.text)
        if r.arrow is None:
            continue
        spans = [s for s in r.ranges if goal is None or s.holds(goal)]
        rooms = [m for m in r.rooms if goal is None or m.same_room(goal)]
        out.update((str(s.low), str(s.high), r.arrow) for s in spans)
        out.update((str(m), r.arrow) for m in rooms)
        if goal is None and not spans and not rooms:
            out.add((r.text, r.arrow))
    return frozenset(out)


PASSING_CAMERAS = ("left", "right")  # a plate read beside the robot is passed; one ahead is not yet


@dataclass
class TripMemory:
    """``confirm_reads``: a plate counts as passed once read on that many key frames (a
    misread is rarely the same twice). ``door``: the side cameras' geometry, which places a
    plate's door along the corridor from its bearing and the side wall (None: plates are not
    placed, and pass in the order first read)."""

    keep_s: float = 30.0
    keep_m: float = 0.0  # 0: by time alone
    max_items: int = 512  # sightings (a key frame may add ten): some tens of seconds of a corridor
    leg: int = 0
    confirm_reads: int = 2
    sightings: list[Sighting] = field(default_factory=list)
    odometer_m: float = 0.0  # the way driven so far (executor/state odometry)
    door: DoorGeometry | None = None
    leg_start_m: float = 0.0  # the odometer when this leg began
    entered_by: str | None = None  # the sign line (as read) this leg's turn followed (on_turn_done)
    # the entered-by line's range, sent sideways on a board read this near the turn, is another
    # traffic's board at the junction just turned at (consistent; the junction memory's radius)
    entered_within_m: float = 3.0
    # sign lines (sign_keys) found to be another traffic's on this leg (dismiss): left out
    dismissed: set[tuple[str, ...]] = field(default_factory=set)

    def on_odometry(self, driven_m: float) -> None:
        self.odometer_m = driven_m

    def on_scene(self, scene: SceneDescription, walls: Mapping[str, float] | None = None) -> None:
        # the board of another way's traffic (it sends the rooms just passed ahead) is no sign
        # for this corridor: not remembered as one (iros.shared.signs)
        passed = [r for p in self.plates_passed(scene) if (r := grammar.parse_room(p)) is not None]
        skip = signs.other_traffic(scene.texts, passed)
        for i, t in enumerate(scene.texts):
            reading = grammar.read(t.text)
            if reading.kind == "plate" or (reading.kind == "sign" and i not in skip):
                rooms = tuple(str(r) for r in reading.rooms)
                at = self._place(t, walls or {}) if reading.kind == "plate" else None
                self.sightings.append(
                    Sighting(t, scene.stamp, self.leg, reading.kind, rooms, self.odometer_m, at)
                )
        del self.sightings[: max(0, len(self.sightings) - self.max_items)]

    def _place(self, text: OcrText, walls: Mapping[str, float]) -> float | None:
        """Where the door of plate ``text`` stands along this leg: only a plate placed by the
        side wall counts (one whose size disagrees with the wall hangs elsewhere: a side
        arm's far wall seen through its mouth)."""
        wall = walls.get(text.camera)
        if self.door is None or wall is None:
            return None
        placed = door_placement(text, self.door, wall)
        if placed is None or not placed.by_wall:
            return None
        return self.odometer_m - self.leg_start_m + placed.offset_m

    def on_turn_done(self, way: str | None = None, goal: grammar.Room | None = None) -> None:
        """A new leg. ``way``: the turn just done relative to the heading before it ('left',
        'right', 'back'); with the ``goal``, the sign line read on the leg just ended that
        sends the goal that way is kept as what this corridor was entered by (recall's note)."""
        self.entered_by = self._sign_for(way, goal) if way in ("left", "right") and goal else None
        self.leg += 1
        self.dismissed = set()
        self.leg_start_m = self.odometer_m

    def _sign_for(self, way: str, goal: grammar.Room) -> str | None:
        """The newest sign line remembered on this leg listing ``goal`` with its arrow pointing
        ``way`` (another traffic's boards are not remembered as signs: on_scene)."""
        now = max((s.stamp for s in self.sightings), default=0.0)
        for s in reversed(self._this_leg(now)):
            reading = grammar.read(s.text.text)
            if s.kind == "sign" and reading.arrow == way and reading.lists(goal):
                return s.text.text
        return None

    def dismiss(self, keys: set[tuple[str, ...]] | frozenset[tuple[str, ...]]) -> None:
        """Sign lines (sign_keys) found on this leg to be a board for another way's traffic
        (matcher.plan_side_missing_m): left out of the scenes and of what is recalled, until the
        next turn."""
        self.dismissed |= set(keys)

    def _dismissed(self, text: OcrText) -> bool:
        return bool(self.dismissed) and bool(sign_keys([text], None) & self.dismissed)

    def _this_leg(self, now: float) -> list[Sighting]:
        return [
            s
            for s in self.sightings
            if s.leg == self.leg
            and s.stamp <= now
            and not (s.kind == "sign" and self._dismissed(s.text))
            and (now - self.keep_s <= s.stamp or self.odometer_m - s.driven_m < self.keep_m)
        ]

    def first_arrows(self, scene: SceneDescription) -> dict[tuple[str, str], tuple[str, str]]:
        """Each room range's arrow as first read on this leg, ``scene`` included, with that
        reading's text: earlier key frames first, then within one key frame the larger text (the
        nearer board). Only arrows OCR read as marks (glyph or ASCII) count, not a word."""
        seen = [(s.stamp, s.text) for s in self._this_leg(scene.stamp) if s.kind == "sign"]
        seen += [(scene.stamp, t) for t in scene.texts if not self._dismissed(t)]
        seen.sort(key=lambda item: (item[0], item[1].box[1] - item[1].box[3]))
        out: dict[tuple[str, str], tuple[str, str]] = {}
        for _, t in seen:
            if grammar.split_arrow(grammar.normalise(t.text))[1] is None:
                continue
            reading = grammar.read(t.text)
            for span in reading.ranges if reading.kind == "sign" and reading.arrow else ():
                out.setdefault((str(span.low), str(span.high)), (t.text, reading.arrow))
        return out

    def consistent(self, scene: SceneDescription) -> SceneDescription:
        """``scene`` without the sign lines whose rooms were read with another arrow before
        (first_arrows): approaching a junction one reads the board that faces one first, and
        nearer; the same range with another arrow, read later or smaller, is on a board for
        another way's traffic (the far wall of a T, the wall opposite a side corridor); without
        the lines sending the rooms this leg was entered by sideways near the turn
        (_entered_ranges), and the lines dismissed on this leg (:meth:`dismiss`). Call it before
        :meth:`on_scene`, so the line left out is not remembered either."""
        first = self.first_arrows(scene)
        entered = self._entered_ranges()
        kept: list[OcrText] = []
        notes: list[str] = []
        for t in scene.texts:
            if self._dismissed(t):
                continue  # told once, when it was dismissed (the matcher's note)
            reading = grammar.read(t.text)
            if (
                reading.kind == "sign"
                and reading.arrow in ("left", "right")
                and any((str(span.low), str(span.high)) in entered for span in reading.ranges)
            ):
                notes.append(
                    f"{MEMORY_NOTE}: '{t.text}' ({t.camera} camera) sends the rooms of '{self.entered_by}', "
                    f"which this corridor was just entered by, {reading.arrow}: a board at that junction "
                    "for another way's traffic, left out"
                )
                continue
            other = next(
                (
                    first[key][0]
                    for span in reading.ranges
                    if (key := (str(span.low), str(span.high))) in first
                    and reading.arrow is not None
                    and first[key][1] != reading.arrow
                ),
                None,
            )
            if other is not None and reading.kind == "sign":
                notes.append(
                    f"{MEMORY_NOTE}: '{t.text}' ({t.camera} camera) points another way than "
                    f"'{other}' read before it on this corridor: a board for another way's "
                    "traffic, left out"
                )
                continue
            kept.append(t)
        if not notes and len(kept) == len(scene.texts):
            return scene
        merged = [n[:512] for n in [*scene.notes, *notes]][-32:]
        return scene.model_copy(update={"texts": kept, "notes": merged})

    def _entered_ranges(self) -> set[tuple[str, str]]:
        """The room ranges of the sign line this leg's turn followed, while the robot is within
        entered_within_m of that turn: at the junction it turned at, a board sending the same
        rooms sideways is for those arriving by another branch (residential 510 s26 turned left
        on '502-518 <-', read '502-518 ->' on the westbound board beside the mouth, and turned
        right again, back into the corridor it had chosen against)."""
        if self.entered_by is None or self.odometer_m - self.leg_start_m >= self.entered_within_m:
            return set()
        return {(str(span.low), str(span.high)) for span in grammar.read(self.entered_by).ranges}

    def recalled_signs(self, scene: SceneDescription) -> list[OcrText]:
        """Signs read earlier on this leg that the scene does not show (newest reading of each)."""
        shown = {grammar.normalise(t.text) for t in scene.texts}
        out: dict[str, OcrText] = {}
        for s in self._this_leg(scene.stamp):
            key = grammar.normalise(s.text.text)
            if s.kind == "sign" and key not in shown:
                out[key] = s.text
        return list(out.values())

    def plates_passed(self, scene: SceneDescription) -> list[str]:
        """Room ids of the door plates read beside the robot on this leg (a side camera, on
        ``confirm_reads`` key frames), in passing order (:meth:`placed_plates`), each once."""
        return [room for room, _ in self.placed_plates(scene.stamp)]

    def placed_plates_now(self) -> list[tuple[str, float | None]]:
        """:meth:`placed_plates` as of the newest key frame remembered."""
        return self.placed_plates(max(s.stamp for s in self.sightings)) if self.sightings else []

    def placed_plates(self, now: float) -> list[tuple[str, float | None]]:
        """The plates passed as of ``now``, each with its door's place along the leg (the median
        of its placed reads; None when none was placed): ordered by place when every one is
        placed (two across the corridor are read in either order), else as first read."""
        reads: dict[str, set[float]] = {}
        places: dict[str, list[float]] = {}
        for s in self._this_leg(now):
            if s.kind == "plate" and s.text.camera in PASSING_CAMERAS and signs.at_eye_height(s.text):
                for room in s.rooms:
                    reads.setdefault(room, set()).add(s.stamp)
                    if s.at_m is not None:
                        places.setdefault(room, []).append(s.at_m)
        out = [
            (room, statistics.median(places[room]) if room in places else None)
            for room, stamps in reads.items()
            if len(stamps) >= self.confirm_reads
        ]
        if all(at is not None for _, at in out):
            out.sort(key=lambda item: item[1] or 0.0)
        return out

    def recall(self, scene: SceneDescription) -> SceneDescription:
        """``scene`` with the remembered signs added to its texts and the plates passed on this
        leg as a note (both System Two backends read them); the scene itself when nothing is
        remembered."""
        recalled = self.recalled_signs(scene)
        plates = self.placed_plates(scene.stamp)
        if not recalled and not plates and self.entered_by is None:
            return scene
        notes = list(scene.notes)
        if self.entered_by is not None:
            notes.append(grammar.entered_note(self.entered_by))
        recalled = recalled[: max(0, 256 - len(scene.texts))]  # SceneDescription holds 256
        if recalled:
            listed = [f"'{t.text}' ({t.camera} camera)" for t in recalled]
            notes.append(grammar.recalled_note(listed))
        if plates:
            notes.append(grammar.plates_note(plates))
        texts = list(scene.texts) + recalled
        return scene.model_copy(update={"texts": texts, "notes": [n[:512] for n in notes][-32:]})


@dataclass
class Junction:
    """A place System Two was asked about, and the headings (odometry radians) the robot
    arrived from and left by."""

    x: float
    y: float
    taken: list[float] = field(default_factory=list)


def relative_way(heading: float, yaw: float) -> str:
    """A heading as seen from the robot's yaw now: forward, left, right or back."""
    d = math.atan2(math.sin(heading - yaw), math.cos(heading - yaw))
    if abs(d) <= math.pi / 4:
        return "forward"
    if abs(d) >= 3 * math.pi / 4:
        return "back"
    return "left" if d > 0 else "right"


@dataclass
class JunctionMemory:
    """Which ways the robot already took from each junction, by odometry pose.

    A junction is where a turnover was decided; the way back (where the robot came from) and
    the way it left by (the direction from the junction to the robot once it is ``radius_m``
    away) are remembered. Coming back to a junction, System Two hears the ways already taken,
    so a branch that led nowhere is not chosen again while another is still untried. Where the
    trip began the robot came from nowhere: the way behind is not taken there until it has
    been driven ``radius_m`` from its first pose (a robot put down facing a dead end must be
    free to turn round). Odometry is the executor's dead reckoning (executor/state), never the
    simulator's pose."""

    radius_m: float = 3.0
    max_junctions: int = 64
    junctions: list[Junction] = field(default_factory=list)
    current: Junction | None = None  # the junction the robot is leaving
    origin: Pose2D | None = None  # the first pose heard (where the trip began)
    left_origin: bool = False  # driven radius_m from it since

    def near(self, pose: Pose2D) -> Junction | None:
        """The junction remembered within ``radius_m`` of ``pose`` (the nearest), if any."""
        near = [j for j in self.junctions if math.hypot(j.x - pose.x, j.y - pose.y) <= self.radius_m]
        return min(near, key=lambda j: math.hypot(j.x - pose.x, j.y - pose.y)) if near else None

    def on_pose(self, pose: Pose2D) -> None:
        """Every executor state: once away from the junction being left, note the way taken."""
        if self.origin is None:
            self.origin = pose
        elif not self.left_origin:
            self.left_origin = math.hypot(pose.x - self.origin.x, pose.y - self.origin.y) > self.radius_m
        j = self.current
        if j is not None and math.hypot(pose.x - j.x, pose.y - j.y) > self.radius_m:
            j.taken.append(math.atan2(pose.y - j.y, pose.x - j.x))
            self.current = None

    def at_turnover(self, pose: Pose2D) -> list[str]:
        """A turnover at ``pose``: the ways already taken from here (relative to the heading
        now; [] on a first visit), remembering the way the robot came by."""
        j = self.near(pose)
        if j is None:
            j = Junction(pose.x, pose.y)
            self.junctions.append(j)
            del self.junctions[: max(0, len(self.junctions) - self.max_junctions)]
        ways = sorted({relative_way(h, pose.yaw) for h in j.taken}, key=grammar.WAYS.index)
        came = pose.yaw + math.pi
        came_from_behind = self.left_origin or self.origin is None
        if came_from_behind and not any(relative_way(h, pose.yaw) == "back" for h in j.taken):
            j.taken.append(came)
        self.current = j
        return ways

    def recall(self, scene: SceneDescription, pose: Pose2D | None) -> SceneDescription:
        """``scene`` with the junction note when the robot was here before (the scene itself
        otherwise, and without a pose)."""
        if pose is None:
            return scene
        ways = self.at_turnover(pose)
        if not ways:
            return scene
        notes = [*scene.notes, grammar.JUNCTION_NOTE + ", ".join(ways)]
        return scene.model_copy(update={"notes": [n[:512] for n in notes][-32:]})
