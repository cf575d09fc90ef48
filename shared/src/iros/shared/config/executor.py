"""Settings of the executor service (action FSM, VP tracker, safety; paper §4.3)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from iros.shared.config.base import Seconds, Settings


class VpTrackerSettings(Settings):
    """Vanishing-point candidates from line segments, tracked over front frames."""

    analysis_hz: float = Field(
        default=5.0, gt=0.0, le=60.0, description="front frames analysed per second (the rest are skipped)"
    )
    analysis_width: int = Field(
        default=320, ge=64, le=4096, description="front image is downscaled to this width before analysis"
    )
    detector: Literal["auto", "lsd", "hough"] = Field(
        default="auto", description="line detector: cv2 LSD if this OpenCV build has it, else HoughLinesP"
    )
    min_segment_frac: float = Field(
        default=0.04, gt=0.0, lt=1.0, description="shortest segment kept, as a fraction of the image width"
    )
    max_segments: int = Field(default=80, ge=4, le=1000, description="longest N segments vote")
    min_oblique_deg: float = Field(
        default=8.0,
        ge=0.0,
        lt=45.0,
        description="segments within this of horizontal or vertical do not vote (they meet at infinity)",
    )
    inlier_deg: float = Field(
        default=2.0, gt=0.0, le=15.0, description="a segment votes for a point its line passes within this"
    )
    min_inliers: int = Field(default=3, ge=2, le=100, description="segments needed for a candidate")
    min_score_frac: float = Field(
        default=0.25, gt=0.0, le=10.0, description="candidate's summed inlier length / image width"
    )
    max_candidates: int = Field(default=4, ge=1, le=16, description="VP candidates kept per frame")
    max_elevation_deg: float = Field(
        default=25.0, gt=0.0, le=90.0, description="candidates further above/below the horizon are dropped"
    )
    match_deg: float = Field(
        default=6.0, gt=0.0, le=45.0, description="a candidate continues a track within this bearing"
    )
    stable_hits: int = Field(default=3, ge=1, le=100, description="hits before a track is stable")
    max_misses: int = Field(default=3, ge=0, le=100, description="frames a track survives unseen")


class PidSettings(Settings):
    """PID steering of the optical centre onto the chosen vanishing point (error in radians)."""

    kp: float = Field(default=1.6, ge=0.0, le=50.0, description="rad/s of yaw rate per rad of VP bearing")
    ki: float = Field(
        default=0.02, ge=0.0, le=50.0, description="small: the plant (turning in place) already integrates"
    )
    kd: float = Field(default=0.08, ge=0.0, le=50.0, description="damping of the bearing's rate of change")
    integral_limit: float = Field(default=0.2, gt=0.0, le=10.0, description="anti-windup bound (rad s)")
    align_tolerance_deg: float = Field(
        default=3.0, gt=0.0, le=30.0, description="|bearing of the VP| under this counts as aligned"
    )
    settle_s: Seconds = Field(default=0.6, description="aligned this long -> the turn succeeded")
    align_timeout_s: Seconds = Field(
        default=10.0, description="a turn that never settles on its VP ends (by yaw, or failed) after this"
    )


class ExecutorSettings(Settings):
    control_hz: float = Field(default=20.0, gt=0.0, le=200.0, description="control loop rate")
    cmd_ttl_s: float = Field(default=0.3, gt=0.0, le=2.0, description="time-to-live of each velocity command")
    max_speed_mps: float = Field(default=0.5, gt=0.0, le=3.0, description="hard cap on |(vx, vy)|")
    max_accel_mps2: float = Field(
        default=0.5, gt=0.0, le=10.0, description="speeding up only; stops are immediate"
    )
    max_turn_rate_rps: float = Field(default=0.8, gt=0.0, le=6.0, description="hard cap on |wz|")
    max_turn_accel_rps2: float = Field(
        default=3.0, gt=0.0, le=50.0, description="angular acceleration limit (speeding up only)"
    )
    stop_distance_m: float = Field(
        default=0.35,
        gt=0.0,
        le=5.0,
        description="ultrasonic range under which the base makes a protective stop (no motion toward "
        "the obstacle; rotating in place and backing off stay allowed)",
    )
    estop_clear_margin_m: float = Field(
        default=0.05,
        ge=0.0,
        le=2.0,
        description="hysteresis: the range must exceed stop_distance_m by this before motion toward it "
        "resumes (by itself, no operator)",
    )
    slowdown_distance_m: float = Field(
        default=1.0, ge=0.0, le=10.0, description="speed scales down linearly from here to stop_distance_m"
    )
    frame_age_max_s: Seconds = Field(
        default=2.0,
        description="a front frame's VPs are corrected by the yaw turned since its capture (its stamp, "
        "wall time measured at arrival); an older frame (or a clock skew) counts as this old",
    )
    pace_m: float = Field(
        default=1.0,
        ge=0.0,
        le=10.0,
        description="the most the robot drives between two perception heartbeats: forward speed is "
        "capped at this over the heartbeat period (its running mean, or the time since the last one "
        "when longer), so a slow perception (a loaded CPU, a busy Jetson) slows the robot instead of "
        "letting it pass a junction between two looks; 0: off",
    )
    slowdown_min_frac: float = Field(
        default=0.2,
        ge=0.0,
        le=1.0,
        description="the slow-down never goes below this share of the speed, so the robot reaches "
        "the stop distance and e-stops instead of crawling toward it forever",
    )
    estop_sensors: list[str] | None = Field(
        default_factory=lambda: ["front", "front_left", "front_right"],
        description="ultrasonic sensors that e-stop and slow down (None: all; a reading with none "
        "of these names falls back to all its sensors)",
    )
    centring_sensors: list[str] = Field(
        default_factory=lambda: ["left", "right"],
        description="left and right side sensors that keep Forward centred ([]: VP heading only)",
    )
    ahead_sensor: str | None = Field(
        default="front",
        description="the ultrasonic sensor straight ahead, reported on executor/state as range_ahead_m "
        "(the matcher drives up to a dead end's wall before turning back); None: not reported",
    )
    diagonal_sensors: list[str] = Field(
        default_factory=lambda: ["front_left", "front_right"],
        description="the left and right sensors looking diagonally ahead; with the side sensors "
        "(centring_sensors) they tell a side opening ahead from a side wall, reported on "
        "executor/state as openings_ahead ([]: not reported)",
    )
    diagonal_bearing_deg: float = Field(
        default=30.0, gt=5.0, lt=85.0, description="how far off straight ahead the diagonal sensors look"
    )
    diagonal_margin_m: float = Field(
        default=0.5,
        gt=0.0,
        le=10.0,
        description="a diagonal range this much beyond side range / sin(diagonal_bearing_deg), where "
        "the side wall would cross its ray, is an opening ahead on that side. Small on purpose: an "
        "opening taken for a wall turns the robot back short of a corner (the corridor walked again), "
        "a wall taken for an opening only walks a dead end to matcher.dead_end_approach_m",
    )
    range_sensor_offset_m: float = Field(
        default=0.25,
        ge=0.0,
        le=2.0,
        description="how far the side sensors sit from the cameras' axis (the robot's centre): a side "
        "wall is its range plus this from the cameras, reported on executor/state as wall_left_m / "
        "wall_right_m (the matcher places a door plate by its bearing from there)",
    )
    centring_lookahead_m: float = Field(
        default=3.0, gt=0.0, le=50.0, description="Forward aims at the corridor centre this far ahead"
    )
    centring_max_range_m: float = Field(
        default=2.0, gt=0.0, le=20.0, description="a side range beyond this is an opening: no centring"
    )
    range_timeout_s: float | None = Field(
        default=None, gt=0.0, description="no range reading for this long -> stop (None: not required)"
    )
    estop_requires_reset: bool = Field(
        default=False,
        description="treat a range under stop_distance_m as a latched e-stop that needs an operator "
        "reset once it clears (the old behaviour; off: a protective stop that resumes by itself). "
        "An operator or EStop-decision e-stop always latches",
    )
    back_sensors: list[str] = Field(
        default_factory=lambda: ["back"],
        description="ultrasonic sensors behind the robot: backing off stops when one reads under "
        "stop_distance_m ([]: backing off is never allowed)",
    )
    range_fresh_s: Seconds = Field(
        default=0.5,
        description="side ranges older than this are not used (centring, turn entry): a turn waiting "
        "for its opening holds instead of turning blind",
    )
    reverse_speed_mps: float = Field(
        default=0.15, gt=0.0, le=1.0, description="speed backing off (recovery, back to a passed junction)"
    )
    recovery_after_s: Seconds = Field(
        default=4.0,
        description="blocked by a protective stop this long while the action wants to go forward -> "
        "a recovery: back off, rotate toward the more open side, wait for a new decision",
    )
    recovery_backoff_m: float = Field(default=0.4, ge=0.0, le=3.0, description="how far a recovery backs off")
    recovery_rotate_deg: float = Field(
        default=45.0, ge=0.0, le=180.0, description="how far a recovery rotates toward the more open side"
    )
    recovery_aside_m: float = Field(
        default=0.5,
        ge=0.0,
        le=3.0,
        description="after rotating, a recovery drives this far (only while the front is clear) and "
        "rotates back: a side step past a corner or a small obstacle (0: end facing the open side)",
    )
    recovery_max_attempts: int = Field(
        default=2,
        ge=0,
        le=20,
        description="recoveries per blocked place; then the robot holds and reports (the count resets "
        "once the robot is recovery_reset_m from where it was blocked: it got past)",
    )
    recovery_reset_m: float = Field(
        default=1.0,
        gt=0.0,
        le=20.0,
        description="odometry distance from the blocked place at which the recovery count resets",
    )
    reconcile_max_backup_m: float = Field(
        default=3.0,
        ge=0.0,
        le=20.0,
        description="a turn decided for a junction the robot has already passed backs up at most this "
        "far to it; not found by then: Hold and wait for a new decision (never a turn into a wall)",
    )
    reconcile_tolerance_m: float = Field(
        default=0.5,
        ge=0.0,
        le=10.0,
        description="a turn decision made this close behind the robot (odometry) is taken as made here",
    )
    after_estop: Literal["resume", "hold"] = Field(
        default="resume", description="when an e-stop clears: continue the interrupted action, or Hold"
    )
    deadman_s: Seconds = Field(
        default=1.5, description="no decision or perception heartbeat for this long -> stop"
    )
    deadman_inputs: list[Literal["decision", "scene"]] = Field(
        default_factory=lambda: ["decision", "scene"],
        min_length=1,
        description="the inputs the deadman watches",
    )
    deadman_mode: Literal["any", "all"] = Field(
        default="any",
        description="any: moving needs at least one watched input fresh (stop when all fell silent); "
        "all: every watched input must be fresh",
    )
    required_services: list[str] = Field(
        default_factory=lambda: ["perception", "matcher"],
        description="services whose liveliness token must be present for the robot to move",
    )
    turnover_behaviour: Literal["stop", "creep"] = Field(
        default="stop", description="what the base does while System Two thinks"
    )
    creep_speed_mps: float = Field(
        default=0.1, ge=0.0, le=0.5, description="speed while creeping in a turnover"
    )
    creep_max_bearing_deg: float = Field(
        default=10.0, gt=0.0, le=45.0, description="creep only while a stable VP is this close to centre"
    )
    forward_speed_mps: float = Field(default=0.4, gt=0.0, le=3.0, description="cruise speed of Forward")
    forward_blind_speed_mps: float = Field(
        default=0.15, ge=0.0, le=3.0, description="Forward speed while no stable VP is tracked"
    )
    forward_slowdown_deg: float = Field(
        default=20.0, gt=0.0, le=90.0, description="Forward speed falls to zero at this VP bearing"
    )
    turn_rate_rps: float = Field(default=0.6, gt=0.0, le=6.0, description="open-loop rotation rate")
    capture_rate_frac: float = Field(
        default=0.5, gt=0.0, le=1.0, description="rotation slows to this share near the target angle"
    )
    capture_window_deg: float = Field(
        default=30.0, gt=0.0, le=90.0, description="start looking for the new VP this far before the target"
    )
    turn_overshoot_deg: float = Field(
        default=30.0, ge=0.0, le=90.0, description="rotate at most this far past the target looking for a VP"
    )
    turn_back_deg: float = Field(
        default=180.0, gt=90.0, le=270.0, description="TurnBack's nominal rotation (paper: 180°)"
    )
    turn_back_tolerance_deg: float = Field(default=20.0, gt=0.0, le=60.0, description="TurnBack: 180 ± this")
    vp_required: bool = Field(
        default=False,
        description="a turn only succeeds by VP alignment; otherwise the integrated yaw reaching the "
        "target angle succeeds when no VP is seen",
    )
    turn_entry_m: float = Field(
        default=1.0,
        ge=0.0,
        le=5.0,
        description="a CW/CCW of 60° or more first drives on until the side sensor of that side has "
        "read an opening for this far (half a corridor width: the turn is then on the branch's "
        "centre line, not at the mouth's edge); 0 turns on the spot",
    )
    turn_centre_tolerance_m: float = Field(
        default=0.25,
        ge=0.0,
        le=5.0,
        description="a CW/CCW that starts more than this past the branch's centre line (its side "
        "read open for over turn_entry_m: the decision came late) backs up to the line first, never "
        "behind where the turn was decided",
    )
    turn_approach_max_m: float = Field(
        default=3.0,
        ge=0.0,
        le=20.0,
        description="the entry drive gives up after this far (the side never opened: turn where it is)",
    )
    after_turn: Literal["hold", "forward"] = Field(
        default="forward",
        description="state after a successful CW/CCW/TurnBack. forward: a turn at a junction is a "
        "turn into a corridor, and the robot walks on into it on the VP (the next key frame decides "
        "again); hold: stand until the next decision, which on an unchanged view is the KFC refresh "
        "(perception.kfc_max_interval_s) and, if that is a turnover, a System Two latency",
    )
    interrupt_turns: bool = Field(
        default=False,
        description="let a different action cut a running turn short (off: a turn finishes first; "
        "Hold, Idle, EStop and turnovers always get through)",
    )
    decision_rate_hz: float = Field(
        default=10.0, gt=0.0, le=1000.0, description="sustained decisions/s accepted (token bucket)"
    )
    decision_burst: int = Field(default=5, ge=1, le=1000, description="token bucket size")
    disabled_actions: list[str] = Field(
        default_factory=list, description="action names this platform refuses, e.g. ['turn_back']"
    )
    plugins: list[str] = Field(
        default_factory=list,
        description="'module:function' paths called with the action registry to add states/actions/checks "
        "(entry points in group iros.executor.plugins are loaded too)",
    )
    driver: Literal["sim", "serial", "ros2"] = Field(
        default="sim", description="sim: base/cmd on the bus; serial: motor controller; ros2: Twist CDR"
    )
    mirror_to_bus: bool = Field(
        default=True, description="with serial/ros2 drivers, also publish base/cmd as the command record"
    )
    serial_url: str = Field(default="/dev/ttyUSB0", description="pyserial port or URL (loop://, rfc2217://)")
    serial_baud: int = Field(default=115200, gt=0, description="serial line speed")
    serial_max_unacked: int = Field(
        default=10, ge=1, le=1000, description="commands without OK before the driver reports unhealthy"
    )
    ros2_key: str = Field(
        default="cmd_vel",
        description="Zenoh key of the Twist: 'cmd_vel' for zenoh-bridge-ros2dds, the full "
        "'0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_…' key for rmw_zenoh",
    )
    ros2_attachment: bool = Field(
        default=True, description="add rmw_zenoh's per-sample attachment (seq, timestamp, gid) to each Twist"
    )
    state_hz: float = Field(default=5.0, gt=0.0, le=100.0, description="executor/state publish rate")
    vp: VpTrackerSettings = VpTrackerSettings()
    pid: PidSettings = PidSettings()

    @model_validator(mode="after")
    def _consistent(self) -> ExecutorSettings:
        if self.centring_sensors and len(self.centring_sensors) != 2:
            raise ValueError(
                f"centring_sensors must name two sensors [left, right] or none, got {self.centring_sensors}"
            )
        if self.diagonal_sensors and len(self.diagonal_sensors) != 2:
            raise ValueError(
                f"diagonal_sensors must name two sensors [left, right] or none, got {self.diagonal_sensors}"
            )
        if self.forward_speed_mps > self.max_speed_mps:
            raise ValueError(
                f"forward_speed_mps {self.forward_speed_mps} exceeds max_speed_mps {self.max_speed_mps}"
            )
        if self.turn_rate_rps > self.max_turn_rate_rps:
            raise ValueError(
                f"turn_rate_rps {self.turn_rate_rps} exceeds max_turn_rate_rps {self.max_turn_rate_rps}"
            )
        if self.cmd_ttl_s * self.control_hz < 1.0:
            raise ValueError(
                f"cmd_ttl_s {self.cmd_ttl_s} is shorter than one control period (1/control_hz): "
                "the base would stop between commands"
            )
        return self
