"""The pure controller: bad input, safety rules, TurnBack, limits — no bus, no simulator."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
from hypothesis import given
from hypothesis import settings as hsettings
from hypothesis import strategies as st

from iros.executor.controller import Controller, ControllerState, FrontObservation, Inputs, StepResult
from iros.executor.limits import within_limits
from iros.executor.vp_tracker import VpCandidate
from iros.shared.messages import RangeReading

from .helpers import candidate, clear_ranges, decision, settings

pytestmark = pytest.mark.unit

DT = 0.05


class Loop:
    """Steps a controller at 20 Hz; ``extra(k)`` adds per-step inputs."""

    def __init__(self, controller: Controller) -> None:
        self.c = controller
        self.state: ControllerState = controller.initial()
        self.k = 0
        self.last: StepResult | None = None
        self.rejected: list[str] = []

    @property
    def now(self) -> float:
        return self.k * DT

    def step(self, **inputs: object) -> StepResult:
        inputs.setdefault("scene", True)
        result = self.c.step(self.state, Inputs(**inputs), self.now)  # type: ignore[arg-type]
        self.state, self.last = result.state, result
        self.rejected.extend(result.rejected)
        self.k += 1
        return result

    def run(self, seconds: float, make: Callable[[int], dict[str, object]] | None = None) -> StepResult:
        result = self.last
        for _ in range(round(seconds / DT)):
            result = self.step(**(make(self.k) if make else {}))
        assert result is not None
        return result


def forward_loop(**overrides: object) -> Loop:
    loop = Loop(Controller(settings(**overrides)))
    loop.step(decisions=(decision(1, "Forward"),), ranges=clear_ranges())
    loop.run(1.0)
    assert loop.last is not None and loop.last.command.vx > 0.0
    return loop


# --------------------------------------------------------------------------- bad input


def test_unknown_and_disabled_actions_are_rejected_and_counted() -> None:
    loop = Loop(Controller(settings(disabled_actions=["turn_back"])))
    result = loop.step(decisions=(decision(1, "Hold", custom_action="moonwalk"), decision(2, "TurnBack")))
    assert result.rejected.count("unknown_action") == 2
    assert result.status.state == "Idle"


def test_stale_and_duplicate_decisions_are_rejected() -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(10, "Forward"),))
    result = loop.step(decisions=(decision(9, "TurnBack"), decision(10, "CW(90)")))
    assert sorted(result.rejected) == ["duplicate", "stale"]
    assert result.status.state == "Forward" and result.status.decision_seq == 10


def test_a_burst_of_decisions_is_cut_to_the_rate_budget() -> None:
    loop = Loop(Controller(settings(decision_burst=5, decision_rate_hz=2.0)))
    burst = tuple(decision(seq, "Forward") for seq in range(1, 21))
    result = loop.step(decisions=burst)
    assert len(result.accepted) == 5 and result.rejected.count("burst") == 15
    loop.run(1.0)  # two tokens back after a second at 2 Hz
    result = loop.step(decisions=tuple(decision(seq, "Forward") for seq in range(30, 34)))
    assert len(result.accepted) == 2


def test_a_running_turn_refuses_other_moves_but_not_stops() -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(1, "CW(90)"),))
    loop.run(0.5)
    result = loop.step(decisions=(decision(2, "Forward"),))
    assert result.rejected == ("busy",) and result.status.state == "CW"
    result = loop.step(decisions=(decision(3, "Hold"),))
    assert result.status.state == "Hold" and result.command.is_stop()


def test_decisions_on_frames_from_before_a_turn_ended_are_stale() -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(5, "CCW(45)"),), frame_seq=5)
    for k in range(200):
        result = loop.step(frame_seq=6 + k)
        if result.status.state == "Hold":
            break
    assert loop.last is not None and loop.last.status.state == "Hold"
    ended_at = loop.state.latest_frame_seq
    result = loop.step(decisions=(decision(ended_at - 3, "CCW(45)"),))
    assert result.rejected == ("stale",) and result.status.state == "Hold"
    result = loop.step(decisions=(decision(ended_at + 1, "Forward"),))
    assert result.status.state == "Forward"


def test_a_camera_restart_resets_the_sequence_baseline() -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(500, "Forward"),), frame_seq=500)
    result = loop.step(frame_seq=0)
    assert "seq_restart" in result.rejected
    result = loop.step(decisions=(decision(2, "Hold"),), frame_seq=2)
    assert result.status.state == "Hold"


@pytest.mark.parametrize(
    "bad",
    [
        VpCandidate(math.nan, 240.0, math.nan, 0.0, 1.0, 5),
        VpCandidate(320.0, 240.0, math.radians(120.0), 0.0, 1.0, 5),  # behind the camera
        VpCandidate(320.0, math.inf, 0.0, math.inf, 1.0, 5),
    ],
)
def test_non_finite_or_out_of_range_vps_are_rejected_and_never_steer(bad: VpCandidate) -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(1, "Forward"),))
    for _ in range(10):
        result = loop.step(front=FrontObservation(loop.k, (bad,)))
        assert "bad_vp" in result.rejected
        assert result.command.wz == 0.0 and math.isfinite(result.command.vx)
    assert loop.state.tracker.tracks == ()


# --------------------------------------------------------------------------- safety


def test_an_obstacle_is_a_protective_stop_that_resumes_by_itself_past_the_hysteresis() -> None:
    loop = forward_loop()
    result = loop.step(ranges=clear_ranges(front=0.2))
    assert result.command.is_stop() and not result.status.estop and result.status.state == "Forward"
    assert result.safety == "protect" and result.status.safety == "protect"
    assert "protective stop: obstacle at 0.20 m" in result.status.reason
    result = loop.step(decisions=(decision(2, "Forward"),), ranges=clear_ranges(front=0.2))
    assert result.accepted == (2,) and result.command.is_stop()  # decisions still count, motion does not
    result = loop.step(ranges=clear_ranges(front=0.38))  # above the stop distance but inside the margin
    assert result.command.is_stop()
    result = loop.step(ranges=clear_ranges(front=0.6))
    assert not result.status.estop and result.status.state == "Forward" and result.safety == "go"
    assert loop.run(0.5).command.vx > 0.0  # no operator reset needed


def test_estop_can_require_an_operator_reset() -> None:
    loop = forward_loop(estop_requires_reset=True)
    loop.step(ranges=clear_ranges(front=0.1))
    result = loop.step(ranges=clear_ranges(front=0.1), reset=True)
    assert result.rejected == ("reset_ignored",) and result.status.estop  # obstacle still there
    result = loop.run(1.0, lambda k: {"ranges": clear_ranges(front=2.0)})
    assert result.status.estop and result.command.is_stop()
    result = loop.step(reset=True)
    assert not result.status.estop


def test_an_estop_decision_latches_until_reset() -> None:
    loop = forward_loop()
    result = loop.step(decisions=(decision(2, "EStop"),))
    assert result.status.estop and result.command.is_stop()
    result = loop.run(1.0, lambda k: {"decisions": (decision(3 + k, "Forward"),)})
    assert result.status.estop and result.command.is_stop()
    assert not loop.step(reset=True).status.estop


def test_the_robot_slows_down_as_an_obstacle_approaches() -> None:
    loop = forward_loop()
    far = loop.run(1.0, lambda k: {"ranges": clear_ranges(front=3.0)}).command.vx
    near = loop.run(1.0, lambda k: {"ranges": clear_ranges(front=0.5)}).command.vx
    assert 0.0 < near < 0.5 * far


@pytest.mark.parametrize(
    ("mode", "silent", "stops"), [("any", "decision", False), ("any", "both", True), ("all", "scene", True)]
)
def test_deadman(mode: str, silent: str, stops: bool) -> None:
    loop = forward_loop(deadman_mode=mode, deadman_s=1.0)

    def inputs(k: int) -> dict[str, object]:
        out: dict[str, object] = {"scene": silent not in ("scene", "both")}
        if silent not in ("decision", "both"):
            out["decisions"] = (decision(100 + k, "Forward"),)
        return out

    assert loop.run(0.9, inputs).command.vx > 0.0
    result = loop.run(0.3, inputs)
    assert result.command.is_stop() == stops
    if stops:
        assert "deadman" in result.status.reason
        # inputs back: the interrupted Forward continues, no new decision needed
        assert (
            loop.run(1.0, lambda k: {"scene": True, "decisions": (decision(500 + k, "Forward"),)}).command.vx
            > 0.0
        )


def test_a_required_service_without_its_token_stops_the_robot() -> None:
    loop = Loop(Controller(settings(required_services=["matcher", "perception"])))
    loop.step(decisions=(decision(1, "Forward"),), alive=frozenset({"perception"}))
    result = loop.run(0.5, lambda k: {"decisions": (decision(2 + k, "Forward"),)})
    assert result.command.is_stop() and "matcher" in result.status.reason
    loop.step(alive=frozenset({"perception", "matcher"}))
    assert loop.run(0.5, lambda k: {"decisions": (decision(20 + k, "Forward"),)}).command.vx > 0.0
    result = loop.step(alive=frozenset({"perception"}))
    assert result.command.is_stop()


def test_range_timeout_stops_when_configured() -> None:
    loop = Loop(Controller(settings(range_timeout_s=0.5)))
    loop.step(decisions=(decision(1, "Forward"),))
    assert loop.run(1.0, lambda k: {"ranges": clear_ranges()}).command.vx > 0.0
    result = loop.run(0.7)  # the ultrasonic board went quiet
    assert result.command.is_stop() and "ultrasonic" in result.status.reason


def central_vp(k: int) -> dict[str, object]:
    return {"front": FrontObservation(k, (candidate(1.0),))}


@pytest.mark.parametrize(("behaviour", "moves"), [("stop", False), ("creep", True)])
def test_a_turnover_stops_or_creeps(behaviour: str, moves: bool) -> None:
    loop = Loop(Controller(settings(turnover_behaviour=behaviour, creep_speed_mps=0.1)))
    loop.step(decisions=(decision(1, "Forward"),))
    loop.run(1.0, central_vp)
    loop.step(decisions=(decision(2, "Hold", turnover=True),), **central_vp(loop.k))
    result = loop.run(1.0, central_vp)
    assert (result.command.vx > 0.0) == moves
    if moves:
        assert result.command.vx <= 0.1 + 1e-9
    loop.step(decisions=(decision(3, "Forward"),))  # System Two answered
    assert loop.run(1.0, central_vp).command.vx > 0.1


def test_system_twos_answer_for_the_turnovers_own_frame_is_executed_not_a_duplicate() -> None:
    # The matcher publishes Hold(turnover) for frame 2, then System Two's answer for frame 2.
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(2, "Hold", turnover=True),), **central_vp(loop.k))
    assert loop.run(0.5, central_vp).command.is_stop()
    result = loop.step(decisions=(decision(2, "Forward"),), **central_vp(loop.k))
    assert "duplicate" not in result.rejected
    assert loop.run(1.0, central_vp).command.vx > 0.1
    again = loop.step(decisions=(decision(2, "Forward"),), **central_vp(loop.k))
    assert "duplicate" in again.rejected  # the same answer twice is still a duplicate


def test_a_turnover_during_a_turn_pauses_it_and_system_twos_answer_resumes_it() -> None:
    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(1, "CCW(90)"),))
    assert loop.run(0.5).command.wz > 0.0
    loop.step(decisions=(decision(2, "Hold", turnover=True),))
    assert loop.run(0.5).command.is_stop()
    result = loop.step(decisions=(decision(2, "Forward"),))  # rejected as busy: the turn is not done
    assert "busy" in result.rejected
    assert loop.run(0.5).command.wz > 0.0  # ...but the turn resumes instead of waiting forever


def test_creep_needs_a_straight_corridor() -> None:
    loop = Loop(Controller(settings(turnover_behaviour="creep")))
    loop.step(decisions=(decision(1, "Hold", turnover=True),))
    result = loop.run(1.0, lambda k: {"front": FrontObservation(k, (candidate(30.0),))})
    assert result.command.is_stop()


# --------------------------------------------------------------------------- turns on a synthetic world


def rotate_in_world(
    action: str, vp_dirs_deg: list[float], slip: float = 1.0, seconds: float = 15.0
) -> tuple[float, StepResult]:
    """The robot turns in place; VPs lie at fixed world directions, seen within ±45°.

    ``slip`` < 1: the base turns less than commanded, so the commanded-yaw integration is
    wrong and only the VP tells the truth.
    """
    loop = Loop(Controller(settings()))
    yaw = 0.0
    loop.step(decisions=(decision(1, action),))
    result = loop.last
    assert result is not None
    for k in range(int(seconds / DT)):
        front = None
        if k % 4 == 0:  # frames at 5 Hz
            cands = []
            for d in vp_dirs_deg:
                bearing = math.degrees(
                    math.atan2(math.sin(math.radians(d) - yaw), math.cos(math.radians(d) - yaw))
                )
                if abs(bearing) < 45.0:
                    cands.append(candidate(bearing))
            front = FrontObservation(k, tuple(cands))
        result = loop.step(front=front)
        yaw += result.command.wz * DT * slip
        if result.status.state == "Hold":
            break
    return math.degrees(yaw), result


@pytest.mark.parametrize("slip", [1.0, 0.93])
def test_turn_back_lands_within_180_plus_minus_20_on_the_new_vp(slip: float) -> None:
    yaw, result = rotate_in_world("TurnBack", [0.0, 180.0], slip=slip)
    assert result.status.state == "Hold"
    assert abs(yaw - 180.0) <= 20.0
    assert abs(yaw - 180.0) <= 3.5  # and on the corridor's other end, not just near it
    assert "aligned on VP" in loop_result_reason(result)


def loop_result_reason(result: StepResult) -> str:
    return result.status.reason


@pytest.mark.parametrize(
    ("action", "dirs", "expect"),
    [("CW(90)", [0.0, -90.0, 90.0], -90.0), ("CCW(90)", [0.0, -90.0, 90.0], 90.0)],
)
def test_turns_align_on_the_vp_the_rule_picks(action: str, dirs: list[float], expect: float) -> None:
    yaw, result = rotate_in_world(action, dirs, slip=0.95)
    assert result.status.state == "Hold"
    assert abs(yaw - expect) <= 3.5


# --------------------------------------------------------------------------- limits, whatever comes in

ACTION_TEXT = st.sampled_from(["Forward", "CW(90)", "CCW(30)", "TurnBack", "Hold", "Idle", "CW(170)"])


@hsettings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(
            st.lists(st.tuples(st.integers(0, 60), ACTION_TEXT), max_size=4),
            st.lists(st.floats(-85.0, 85.0), max_size=3),
            st.one_of(st.none(), st.floats(0.0, 5.0)),
        ),
        min_size=1,
        max_size=60,
    )
)
def test_the_robot_never_moves_faster_than_its_limits(steps: list) -> None:
    controller = Controller(settings())
    loop = Loop(controller)
    previous = None
    for decisions, bearings, front_range in steps:
        result = loop.step(
            decisions=tuple(decision(seq, a) for seq, a in decisions),
            front=FrontObservation(loop.k, tuple(candidate(b) for b in bearings)),
            ranges=None if front_range is None else RangeReading(stamp=0.0, ranges_m={"front": front_range}),
        )
        cmd = result.command
        assert within_limits(cmd, controller.limits)  # type: ignore[arg-type]
        assert cmd.ttl_s == controller.settings.cmd_ttl_s
        if previous is not None and abs(cmd.vx) > abs(previous.vx):
            assert abs(cmd.vx) - abs(previous.vx) <= controller.settings.max_accel_mps2 * DT + 1e-9
        if front_range is not None and front_range < controller.settings.stop_distance_m:
            # a protective stop: nothing toward the obstacle (rotating in place is allowed)
            assert cmd.vx <= 0.0 and cmd.vy == 0.0
        previous = cmd


def test_side_openings_remember_where_each_side_opened() -> None:
    import math

    from iros.executor.controller import side_openings
    from iros.shared.messages import RangeReading

    s = settings()

    def reading(left: float, right: float) -> RangeReading:
        return RangeReading(stamp=0.0, ranges_m={"left": left, "right": right, "front": 3.0})

    state = dict(side_openings({}, reading(5.0, 0.9), 0.0, s))
    assert state["left"] == -math.inf and math.isnan(state["right"])  # open from the start; a wall
    state = dict(side_openings(state, reading(5.0, 4.0), 2.5, s))
    assert state == {"left": -math.inf, "right": 2.5}  # the right opened at 2.5 m of odometry
    state = dict(side_openings(state, reading(0.9, 4.0), 3.0, s))
    assert math.isnan(state["left"]) and state["right"] == 2.5
    state = dict(side_openings(state, reading(4.0, 4.0), 4.0, s))
    assert state["left"] == 4.0


@pytest.mark.unit
def test_a_control_step_late_by_more_than_the_ttl_counts_only_the_motion_the_base_made() -> None:
    # On a loaded CPU the executor's 20 Hz loop stalls; the base stops each command after its TTL,
    # so a turn must not count 1 s of rotation for a step that came 1 s late.
    c = Controller(settings(cmd_ttl_s=0.3))
    result = c.step(c.initial(), Inputs(decisions=(decision(1, "CCW(90)"),), scene=True), 0.0)
    now, made = 0.0, 0.0  # made: what a base holding each command for its TTL rotated
    for k in range(200):
        dt = 0.05 if k % 2 else 1.0  # every other step a stall of 1 s
        made += result.command.wz * min(dt, 0.3)
        now += dt
        result = c.step(result.state, Inputs(scene=True, ranges=clear_ranges()), now)
        if result.status.state == "Hold":
            break
    assert result.status.state == "Hold" and "by yaw integration" in result.status.reason
    assert abs(math.degrees(result.state.odometry.yaw - made)) < 1.0
    assert abs(math.degrees(made) - 90.0) < 10.0  # the base, not just the count, turned 90°


@pytest.mark.unit
@pytest.mark.parametrize(("every_s", "top"), [(0.5, 0.4), (4.0, 0.25), (8.0, 0.125)])
def test_forward_speed_follows_how_often_perception_looks(every_s: float, top: float) -> None:
    # A loaded CPU makes perception slow (seen: a heartbeat every ~5 s): at full speed the robot
    # drove 2 m between two looks and passed the branch it was meant to take.
    c = Controller(settings(pace_m=1.0, deadman_s=30.0, forward_blind_speed_mps=0.4))
    result = c.step(c.initial(), Inputs(decisions=(decision(1, "Forward"),), scene=True), 0.0)
    speeds = []
    for k in range(1, int(40.0 / 0.05)):
        now = k * 0.05
        beat = k % round(every_s / 0.05) == 0
        result = c.step(result.state, Inputs(scene=beat, ranges=clear_ranges()), now)
        if now > 20.0:
            speeds.append(result.command.vx)
    assert max(speeds) <= top + 1e-6
    assert max(speeds) >= top * 0.9  # and no slower than that pace needs
    off = Controller(settings(pace_m=0.0, deadman_s=30.0, forward_blind_speed_mps=0.4))
    result = off.step(off.initial(), Inputs(decisions=(decision(1, "Forward"),), scene=True), 0.0)
    for k in range(1, 200):
        result = off.step(result.state, Inputs(scene=k % 80 == 0, ranges=clear_ranges()), k * 0.05)
    assert result.command.vx == pytest.approx(0.4)


@pytest.mark.unit
def test_a_late_front_frame_is_corrected_by_the_yaw_turned_since_its_capture() -> None:
    # Under load a front frame reaches the executor a second after its capture; mid-turn the
    # robot has rotated since, and the VP it shows is no longer where the frame says.
    from iros.executor.controller import FrontObservation

    loop = Loop(Controller(settings()))
    loop.step(decisions=(decision(1, "CCW(90)"),), ranges=clear_ranges())
    loop.run(1.0, lambda k: {"ranges": clear_ranges()})
    captured = loop.now
    loop.run(1.0, lambda k: {"ranges": clear_ranges()})
    turned = loop.state.odometry.yaw - loop.state.yaw_history[round(captured / 0.05)][1]
    assert turned > math.radians(10.0)  # the robot rotated between capture and arrival
    loop.step(front=FrontObservation(loop.k, (candidate(0.0),), captured_at=captured), ranges=clear_ranges())
    (track,) = loop.state.tracker.tracks
    assert math.degrees(track.bearing) == pytest.approx(math.degrees(-turned), abs=2.0)


def test_the_state_reports_the_range_straight_ahead_while_it_is_fresh() -> None:
    """The matcher judges a dead end by how far its wall still is (matcher.dead_end_approach_m)."""
    loop = Loop(Controller(settings()))
    assert loop.step().status.range_ahead_m is None  # no reading yet
    reading = RangeReading(stamp=0.0, ranges_m={"front": 2.4, "left": 0.8, "right": 0.8})
    assert loop.step(ranges=reading).status.range_ahead_m == 2.4
    stale = loop.run(2 * loop.c.settings.range_fresh_s)
    assert stale.status.range_ahead_m is None  # an old range is no distance to decide by
    off = Loop(Controller(settings(ahead_sensor=None)))
    assert off.step(ranges=reading).status.range_ahead_m is None


def test_the_state_reports_a_side_opening_the_diagonal_sensors_see_ahead() -> None:
    """A 2 m corridor, centred: the 30° sensors cross the side walls ~1.75 m away. Reading
    farther is an opening ahead on that side (a corner's mouth), which the matcher does not
    take for a dead end; a side sensor reading open is one beside."""
    loop = Loop(Controller(settings()))
    walls = {"front": 3.0, "front_left": 1.75, "front_right": 1.8, "left": 0.75, "right": 0.75}
    assert loop.step(ranges=RangeReading(stamp=0.0, ranges_m=walls)).status.openings_ahead == []
    corner = {**walls, "front_left": 3.8}
    at_corner = loop.step(ranges=RangeReading(stamp=0.1, ranges_m=corner)).status
    assert at_corner.openings_ahead == ["left"]
    # a plate seen ahead on the left may hang on the side arm's wall: no wall to place it on
    assert at_corner.wall_left_m is None and at_corner.wall_right_m == 1.0
    beside = {**walls, "right": 4.0, "front_right": 2.2}
    assert loop.step(ranges=RangeReading(stamp=0.2, ranges_m=beside)).status.openings_ahead == ["right"]
    off_centre = {**walls, "left": 0.35, "front_left": 0.95, "right": 1.15, "front_right": 2.55}
    assert loop.step(ranges=RangeReading(stamp=0.3, ranges_m=off_centre)).status.openings_ahead == []
    no_diagonals = {"front": 3.0, "left": 0.75, "right": 0.75}
    assert loop.step(ranges=RangeReading(stamp=0.4, ranges_m=no_diagonals)).status.openings_ahead is None
    stale = loop.run(2 * loop.c.settings.range_fresh_s)
    assert stale.status.openings_ahead is None
    assert (
        beside_status := loop.step(ranges=RangeReading(stamp=0.5, ranges_m=beside)).status
    ).wall_left_m == 1.0
    assert beside_status.wall_right_m is None  # the right reads open: no wall to place a plate on
    assert stale.status.wall_left_m is None
    off = Loop(Controller(settings(diagonal_sensors=[])))
    assert off.step(ranges=RangeReading(stamp=0.0, ranges_m=corner)).status.openings_ahead is None
