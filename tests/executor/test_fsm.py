"""Every FSM transition, the success checks and the plugin mechanism."""

from __future__ import annotations

import math
import sys
import textwrap
from pathlib import Path

import pytest

from iros.executor.actions import default_registry
from iros.executor.controller import Controller, Inputs
from iros.executor.fsm import (
    ESTOP_STATE,
    TRANSITIONS,
    ActionRegistry,
    ActionRequest,
    FsmState,
    Outcome,
    Status,
    StepContext,
    enter,
    load_plugins,
    on_clear,
    on_decision,
    on_estop,
    step_behaviour,
    transition_target,
)
from iros.executor.limits import STOP, Twist
from iros.executor.vp_tracker import TrackerState
from iros.shared.messages import Action

from .helpers import decision, settings

pytestmark = pytest.mark.unit

S = settings()
REG = default_registry(S)
NO_VP = TrackerState()
STATE_OF = {
    "idle": "Idle",
    "hold": "Hold",
    "forward": "Forward",
    "cw": "CW",
    "ccw": "CCW",
    "turn_back": "TurnBack",
}
ACTIONS = {
    "idle": "Idle",
    "hold": "Hold",
    "forward": "Forward",
    "cw": "CW(90)",
    "ccw": "CCW(45)",
    "turn_back": "TurnBack",
}


def request(name: str, seq: int = 1) -> ActionRequest:
    return ActionRequest(name, Action.parse(ACTIONS[name]), seq)


def in_state(name: str) -> FsmState:
    return enter(FsmState(), request(name), REG, 0.0, NO_VP, S, why="test")


def test_the_table_has_every_event() -> None:
    assert {e for _, e in TRANSITIONS} == {"decision", "succeeded", "failed", "estop", "clear"}
    assert transition_target("Forward", "decision") == "<action>"
    assert transition_target(ESTOP_STATE, "decision") == ESTOP_STATE
    with pytest.raises(ValueError, match="no transition"):
        transition_target("Forward", "teleport")


@pytest.mark.parametrize("source", list(STATE_OF))
@pytest.mark.parametrize("target", list(STATE_OF))
def test_a_decision_moves_any_state_to_the_actions_state(source: str, target: str) -> None:
    fsm, ok = on_decision(in_state(source), request(target, seq=2), REG, 1.0, NO_VP, S)
    assert ok and fsm.state == STATE_OF[target]
    assert fsm.request.seq == 2


def test_the_same_action_again_does_not_restart_it() -> None:
    fsm = in_state("cw")
    fsm = fsm.__class__(**{**fsm.__dict__, "yaw": -1.0})  # half-way through the turn
    again, ok = on_decision(fsm, request("cw", seq=7), REG, 2.0, NO_VP, S)
    assert ok and again.yaw == -1.0 and again.request.seq == 7 and again.started_at == fsm.started_at


@pytest.mark.parametrize("source", list(STATE_OF))
def test_estop_from_any_state_and_no_decision_leaves_it(source: str) -> None:
    fsm = on_estop(in_state(source), "range")
    assert fsm.state == ESTOP_STATE and fsm.interrupted is not None and fsm.interrupted.name == source
    for target in STATE_OF:
        refused, ok = on_decision(fsm, request(target, seq=9), REG, 1.0, NO_VP, S)
        assert not ok and refused.state == ESTOP_STATE
    stepped, outcome = step_behaviour(fsm, REG, 1.0, 0.05, NO_VP, S)
    assert stepped.state == ESTOP_STATE and outcome.twist == STOP


@pytest.mark.parametrize("source", list(STATE_OF))
def test_clear_resumes_the_interrupted_action_or_holds(source: str) -> None:
    stopped = on_estop(in_state(source), "range")
    resumed = on_clear(stopped, REG, 2.0, NO_VP, S, resume=True)
    assert resumed.state == STATE_OF[source]
    held = on_clear(stopped, REG, 2.0, NO_VP, S, resume=False)
    assert held.state == "Hold"


def run_until_done(fsm: FsmState, seconds: float, dt: float = 0.05) -> tuple[FsmState, list[str]]:
    """Step the FSM with no VPs, integrating its own commands, as the controller does."""
    from iros.executor.fsm import integrate

    seen = [fsm.state]
    for k in range(int(seconds / dt)):
        fsm, outcome = step_behaviour(fsm, REG, k * dt, dt, NO_VP, S)
        fsm = integrate(fsm, outcome.twist, dt)
        if fsm.state != seen[-1]:
            seen.append(fsm.state)
    return fsm, seen


@pytest.mark.parametrize(("name", "degrees"), [("cw", 90.0), ("ccw", 45.0), ("turn_back", 180.0)])
def test_a_turn_without_vps_succeeds_by_yaw_integration_then_holds(name: str, degrees: float) -> None:
    fsm, seen = run_until_done(in_state(name), seconds=10.0)
    assert seen == [STATE_OF[name], "Hold"]
    assert "succeeded" in fsm.last_result and "yaw integration" in fsm.last_result


def test_a_turn_that_needs_a_vp_and_finds_none_fails_into_hold() -> None:
    strict = settings(vp_required=True)
    registry = default_registry(strict)
    fsm = enter(FsmState(), request("cw"), registry, 0.0, NO_VP, strict, why="test")
    from iros.executor.fsm import integrate

    for k in range(400):
        fsm, outcome = step_behaviour(fsm, registry, k * 0.05, 0.05, NO_VP, strict)
        fsm = integrate(fsm, outcome.twist, 0.05)
    assert fsm.state == "Hold" and "failed" in fsm.last_result and "no VP" in fsm.last_result


def test_after_turn_can_continue_forward() -> None:
    s = settings(after_turn="forward")
    registry = default_registry(s)
    fsm = enter(FsmState(), request("ccw"), registry, 0.0, NO_VP, s, why="test")
    from iros.executor.fsm import integrate

    for k in range(200):
        fsm, outcome = step_behaviour(fsm, registry, k * 0.05, 0.05, NO_VP, s)
        fsm = integrate(fsm, outcome.twist, 0.05)
    assert fsm.state == "Forward"


@pytest.mark.parametrize("name", ["idle", "hold", "forward"])
def test_idle_hold_and_forward_never_end_by_themselves(name: str) -> None:
    _, seen = run_until_done(in_state(name), seconds=5.0)
    assert seen == [STATE_OF[name]]


# --------------------------------------------------------------------------- extension


class Spin:
    """A custom action: spin on the spot until a full circle is integrated."""

    state = "Spinning"

    def start(self, request: ActionRequest, ctx: StepContext) -> None:
        return None

    def step(self, memory: None, request: ActionRequest, ctx: StepContext) -> Outcome:
        done = ctx.yaw >= 2 * math.pi
        return Outcome(
            None, STOP if done else Twist(0.0, 0.0, 0.5), Status.SUCCEEDED if done else Status.RUNNING
        )


def test_a_registered_custom_action_runs_through_the_controller() -> None:
    registry = default_registry(S)
    registry.register("spin", Spin(), then="idle")
    controller = Controller(S, registry)
    state = controller.initial()
    d = decision(1, "Hold", custom_action="spin")
    result = controller.step(state, Inputs(decisions=(d,), scene=True), 0.0)
    assert result.status.state == "Spinning"
    states = set()
    for k in range(1, 400):
        result = controller.step(result.state, Inputs(scene=True), k * 0.05)
        states.add(result.status.state)
    assert "Idle" in states and result.status.state == "Idle"


def test_a_success_check_holds_success_back_until_it_passes() -> None:
    registry = default_registry(S)
    allowed = {"ok": False}
    registry.add_success_check("ccw", lambda req, ctx, out: allowed["ok"])
    fsm = enter(FsmState(), request("ccw"), registry, 0.0, NO_VP, S, why="test")
    from iros.executor.fsm import integrate

    for k in range(200):
        fsm, outcome = step_behaviour(fsm, registry, k * 0.05, 0.05, NO_VP, S)
        fsm = integrate(fsm, outcome.twist, 0.05)
    assert fsm.state == "CCW" and "success checks" in fsm.note
    allowed["ok"] = True
    fsm, _ = step_behaviour(fsm, registry, 10.0, 0.05, NO_VP, S)
    assert fsm.state == "Hold"


def test_plugins_load_from_a_config_named_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "my_robot_plugin.py").write_text(
        textwrap.dedent(
            """
            from iros.executor.actions import StandStill

            def register(registry):
                registry.register("dock", StandStill("Docking"), then="idle")
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    controller = Controller(settings(plugins=["my_robot_plugin:register"]))
    assert controller.registry.knows("dock") and "Docking" in controller.registry.states()
    sys.modules.pop("my_robot_plugin", None)


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("no_colon", "package.module:function"),
        ("missing_mod_xyz:f", "cannot import"),
        ("math:nope", "no function"),
    ],
)
def test_bad_plugin_paths_are_explained(path: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        load_plugins(ActionRegistry(), [path], entry_points=False)


def test_registry_refuses_bad_registrations() -> None:
    registry = ActionRegistry()
    with pytest.raises(ValueError, match="lower-case"):
        registry.register("Bad Name", Spin())
    with pytest.raises(ValueError, match="safety"):
        registry.register("stopper", type("X", (), {"state": ESTOP_STATE})())
    registry.register("spin", Spin(), then="nowhere")
    with pytest.raises(ValueError, match="unregistered"):
        registry.validate()
    with pytest.raises(KeyError, match="no action"):
        registry.add_success_check("fly", lambda *a: True)


def test_hold_cannot_be_disabled() -> None:
    with pytest.raises(ValueError, match="hold"):
        Controller(settings(disabled_actions=["hold"]))
