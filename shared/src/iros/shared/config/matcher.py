"""Settings of the matcher service (condition matching, arrival, turnover; paper §4.1.3)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from iros.shared.config.base import Fraction, ModelRef, Seconds, Settings

CameraName = Literal["left", "front", "right"]
Region = Literal["immediate", "distant"]


class MatcherSettings(Settings):
    matcher: Literal["structured", "literal"] = Field(
        default="structured",
        description="structured: conditions parsed into class/side/region slots that must agree "
        "with the scene's facts, embeddings only for landmark words and OCR text (default); "
        "literal: the paper's whole-sentence cosine, which confuses left and right (DESIGN.md §4)",
    )
    threshold: Fraction = Field(
        default=0.6,
        description="Vision-Condition Matching: a condition whose similarity reaches this "
        "contributes its action to UniqueActions (structured: the open-vocabulary parts; "
        "literal: whole sentences). Chosen by `iros calibrate` on the synthetic labelled set: "
        "0.60 keeps structured precision at its maximum with the widest coverage",
    )
    min_coverage: Fraction = Field(
        default=0.05,
        description="a segmentation fact counts as seen only when it covers this share of its "
        "zone; below it, slivers of floor bleeding into a side zone make phantom junctions "
        "(the paper's false-positive turnovers)",
    )
    arrival_threshold: Fraction = Field(
        default=0.8,
        description="Destination Arrival: vision-text similarity of view and goal "
        "description needed to arrive (paper: 80 %)",
    )
    arrival_cameras: list[CameraName] = Field(
        default_factory=lambda: ["left", "front", "right"],
        description="with the offline encoder (no similarity), the destination text must be "
        "read on one of these cameras; all three by default, because a door plate is on a side "
        "wall and, in the simulator's export, the side camera reads it at the door while the "
        "front camera does not (front only: the robot drives past its goal)",
    )
    arrival_region: Region | None = Field(
        default="immediate",
        description="with the offline encoder, the destination text must be read in this "
        "region (immediate: the plate is close); null accepts any",
    )
    arrival_at_door: bool = Field(
        default=True,
        description="with the offline encoder, arrive only with the goal's door beside the robot: "
        "the plate read on a side camera, and the door it hangs beside (matcher.plate_side, "
        "plate_door_offset_m) within arrival_door_tolerance_m of the robot along the corridor, "
        "from the plate's place and size in the image; false: wherever the plate is read close",
    )
    arrival_door_tolerance_m: float = Field(
        default=0.65, gt=0.0, le=3.0, description="how far along the corridor the door's centre may be"
    )
    remembered_door_reads: int = Field(
        default=2,
        ge=1,
        le=10,
        description="the goal's door placed by its plate is arrived at by odometry (after the plate "
        "left the side camera's view) only once this many key frames placed it within "
        "remembered_door_agreement_m of each other: one read can be a sign line's fragment ('105' of "
        "'105-120 ->' on a wall farther on, placed as if a plate: textureless_b 105 s5 stopped 3.3 m "
        "short), a plate is read on every key frame that passes it",
    )
    remembered_door_agreement_m: float = Field(
        default=1.0,
        gt=0.0,
        le=5.0,
        description="placements of the goal's door this close are one door (key frames place it "
        "0.3 m apart: the pose is the latest executor/state's, ahead of the capture)",
    )
    arrival_max_plate_lateral_m: float = Field(
        default=1.8,
        gt=0.0,
        le=10.0,
        description="a plate whose door is beside the robot hangs on this corridor's wall: one placed "
        "farther to the side than this (by its bearing and size, where no side wall agrees) is on a "
        "side arm's wall seen through its mouth, and no arrival. The size places a plate at 70-100 % "
        "of its distance (the OCR box is taller than the plate's text): 1.8 m passes a plate on the "
        "wall of a corridor up to ~3.5 m wide and refuses one 3 m aside (textureless_b 106 s4: read "
        "at 2.2 m)",
    )
    arrival_lead_m: float = Field(
        default=0.6,
        ge=0.0,
        le=2.0,
        description="a door this much further ahead (or behind: just passed between two key frames) "
        "than the tolerance counts too: the robot drives "
        "on at cruise speed for System One's latency (0.4 m/s x ~0.8 s) before it stops, and on the "
        "right wall (plate behind its door) the side camera sees the plate only once the door is "
        "~0.5 m ahead, so a narrower window is missed between two key frames",
    )
    arrival_lead_speed_mps: float | None = Field(
        default=0.4,
        ge=0.0,
        le=3.0,
        description="the robot speed (odometry, executor/state) at which the whole arrival_lead_m "
        "applies ahead of the robot; slower, the lead ahead shrinks in proportion (the robot "
        "drives less far in System One's latency: just after a turn it would stop short of the "
        "door); null or 0: always the whole lead",
    )
    plate_height_m: float = Field(default=0.2, gt=0.02, le=1.0, description="a door plate's height")
    plate_door_offset_m: float = Field(
        default=0.75, ge=0.0, le=3.0, description="from a plate's centre to its door's centre, along the wall"
    )
    plate_side: Literal["right", "left", "none"] = Field(
        default="right",
        description="which side of its door a plate hangs, as one faces the door (the simulator "
        "and most buildings: right); none: arrive at the plate itself",
    )
    side_camera_hfov_deg: float = Field(
        default=90.0, gt=10.0, lt=170.0, description="the side cameras' field of view (camera.hfov_deg)"
    )
    side_camera_yaw_deg: float = Field(
        default=60.0, ge=0.0, le=120.0, description="the side cameras' mount yaw (camera.side_yaw_deg)"
    )
    side_camera_aspect: float = Field(
        default=4.0 / 3.0, gt=0.2, le=5.0, description="the side cameras' image width / height"
    )
    text_model: ModelRef = ModelRef(repo_id="sentence-transformers/all-MiniLM-L6-v2")
    torch_threads: int = Field(
        default=1,
        ge=0,
        le=64,
        description="CPU threads for the text model (0: torch's default); one short batch per "
        "scene gains nothing from more, and the matcher shares the CPU with perception",
    )
    embedding_cache: int = Field(
        default=4096, ge=16, le=1_000_000, description="scene sentences kept embedded (LRU)"
    )
    think_deadline_s: Seconds = Field(
        default=25.0, description="how long a turnover waits for System Two before 'hold'"
    )
    hold_on_turnover: bool = Field(
        default=True,
        description="publish a Hold decision the moment a turnover starts, so the robot waits "
        "stopped for System Two (the paper's behaviour) instead of carrying on",
    )
    drop_held_turnovers: bool = Field(
        default=True,
        description="with hold_on_turnover, a turnover seen while the robot held for the think in "
        "flight (the same place) is answered by that think's reply, not sent again; turn off when "
        "the executor creeps during turnovers (executor.turnover_behaviour: creep)",
    )
    turnover_on_numbers: bool = Field(
        default=True,
        description="while System One walks on, the door plates passed on this corridor (trip "
        "memory) running away from the goal's number ask System Two (once a corridor): a dead "
        "end ahead with the goal behind is turned back from early, not at its end wall",
    )
    settle_signless_junctions: bool = Field(
        default=True,
        description="a junction where no sign was read on this corridor, answered 'Forward' by System "
        "Two, stays answered while the robot crosses it (the same junction by junction_radius_m, no "
        "turn since, no new door plate, Forward still matched): its next turnovers take that answer "
        "again instead of stopping for another System Two latency each",
    )
    settle_unchanged_signs: bool = Field(
        default=True,
        description="the same for a junction whose signs System Two read, when it answered "
        "'Forward' with no turn to follow: its next turnovers take that answer again while they "
        "show no sign line it was not shown (the same range or room with the same arrow, in view "
        "or recalled by the trip memory); a line read anew, or another arrow, asks again",
    )
    plates_reopen_signed_answers: bool = Field(
        default=False,
        description="a door plate read anew (not the goal's) asks System Two again at a junction "
        "settled on a sign (settle_unchanged_signs). Off: it does not; a sign listing the goal "
        "decides before door numbers in the rule reasoner, and plates seen through a side mouth "
        "while crossing asked for the same answer a metre apart (office A307 s19: four 20 s asks "
        "on 'A301-307 ↑' in 2 m). A signless junction's settled answer is asked again on a new "
        "plate either way (its numbers are the only cue there)",
    )
    system_one_turns_follow_memory: bool = Field(
        default=True,
        description="System One's turn on one matched row (no turnover) is not taken where the trip "
        "knows better: at the junction where System Two answered Forward with the other turn to "
        "follow (a sign's) the robot goes on Forward, System Two's answer again; into a way already "
        "taken from that junction (junction memory: the way it came by, a branch that led back) it "
        "asks System Two instead (a turnover that hears the ways taken)",
    )
    follow_planned_turns: bool = Field(
        default=True,
        description="System Two's Forward with a turn to follow (Decision.then: a sign asked for a "
        "side that is not open yet) is carried out at the turnovers after it (within plan_reach_m): "
        "Forward while the mouth is still ahead or System One matches only straight on, the turn "
        "once that side is open beside the robot, without stopping for another System Two latency "
        "each time; a sign line it was not shown, the goal's plate, or neither way matched asks "
        "again. Measured on the never-traced seeds 21-23: 15 of 18 arrive with it, 14 without "
        "(117 vs 128 System Two calls)",
    )
    plan_reach_m: float = Field(
        default=8.0,
        gt=0.0,
        le=30.0,
        description="a turn System Two planned (follow_planned_turns; also what System One's lone "
        "turns are checked against) holds for this many metres of odometry on the leg it was "
        "planned on: its sign is read 3-6 m before the side opens, and a plan kept only within "
        "junction_radius_m of that turnover ended before the mouth (office A308 s21: 4.3 m)",
    )
    plan_side_missing_m: float | None = Field(
        default=1.5,
        gt=0.0,
        le=10.0,
        description="a turn planned on a sign (Decision.then) whose side did not open while the robot "
        "crossed a junction that opened on the other side only, this many metres of odometry past "
        "where that side opened beside it: the sign hangs across from that side corridor's mouth, "
        "the board of the traffic coming out of it (office A307 s19, textureless_b 106 s25 followed "
        "'A301-A307 ->' through a left-only junction into the next one's right). Its lines are left "
        "out on this leg and the next turnover tells System Two why; None: plans end by "
        "plan_reach_m alone",
    )
    dead_end_approach_m: float | None = Field(
        default=1.0,
        gt=0.0,
        le=10.0,
        description="System One's dead-end row (TurnBack) is taken with the wall ahead this close "
        "(executor/state range_ahead_m), or within dead_end_confirm_m with no side opening ahead; "
        "farther, the robot drives on up to it: a corner's or a T-junction's opening shows on the "
        "side cameras only from its mouth, and turning back 2-3 m short of it walked the corridor "
        "three to five times (measured). None: turn back wherever the row matches",
    )
    dead_end_confirm_m: float | None = Field(
        default=2.5,
        gt=0.0,
        le=10.0,
        description="the wall ahead this close and neither diagonal sensor seeing a side opening "
        "(executor/state openings_ahead) is a dead end: turn back here rather than at "
        "dead_end_approach_m. The diagonals see a side opening whose mouth is within ~1.7 m ahead "
        "in a 2 m corridor, so an L corner's shows with its end wall ~3.5 m away. None: walk every "
        "dead end to dead_end_approach_m",
    )
    pause_while_turning: bool = Field(
        default=True,
        description="scenes that arrive while the executor runs an atomic turn (CW, CCW, TurnBack; "
        "from executor/state) are not decided: the executor would drop the action, and a turnover "
        "would stop the turn half-way for a System Two latency on a view in motion",
    )
    table_timeout_s: Seconds = Field(default=60.0, description="per try of reasoner/table")
    table_retries: int = Field(default=3, ge=0, le=20)
    table_retry_backoff_s: Seconds = Field(
        default=2.0, description="wait between table tries (an absent reasoner fails at once)"
    )
    table_retry_interval_s: Seconds = Field(
        default=30.0,
        description="after the retries are spent, ask again this often, so a reasoner that "
        "comes back mid-trip is used without an operator",
    )
    state_dir: Path | None = Field(
        default=None,
        description="folder where the current trip (goal + condition-action table) is saved, so "
        "a restarted matcher resumes it instead of asking System Two for a new table; "
        "None: the trip lives in memory only",
    )
    memory_s: Seconds = Field(
        default=40.0,
        description="trip memory: signs and plates read on the current leg (since the last "
        "completed turn) within this many seconds go with each turnover to System Two (a sign "
        "read before a corner decides the turn there; plates passed give the numbers' direction)",
    )
    memory_m: float = Field(
        default=8.0,
        ge=0.0,
        description="trip memory: signs and plates of the current leg read fewer than this many "
        "metres of odometry back (executor/state) go with each turnover too, "
        "however long ago (a robot holding at a junction for three System Two answers spent a "
        "minute there, and the sign it read 2 m before had been forgotten); 0 = by time alone",
    )
    junction_radius_m: float = Field(
        default=3.0,
        gt=0.5,
        le=20.0,
        description="junction memory: a turnover within this many metres (executor odometry) of "
        "an earlier one is the same junction, and System Two hears the ways already taken from it; "
        "a way counts as taken once the robot is this far from the junction along it",
    )
    frame_history: int = Field(
        default=16, ge=1, le=256, description="frame sets kept to send the images a scene came from"
    )
    escalation_gate: bool = Field(
        default=True,
        description="while the executor stands still (protective stop, e-stop, hold), a scene like one "
        "already sent to System Two since the robot last moved is not decided again (no escalation "
        "storm; counters escalation.* on diag/matcher)",
    )
    escalation_same_scene: float = Field(
        default=0.7,
        ge=0.0,
        le=1.0,
        description="Jaccard similarity of two scenes' facts and texts at or above which they are the "
        "same place for the escalation gate",
    )
