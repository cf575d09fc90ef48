"""No escalation storms (issue 17): System Two at most once per stop episode and scene.

Pure: the gate on scenes built like perception's. Over the bus: the matcher process with the
real rule-based reasoner, fed the same ambiguous scene ten times while the executor reports a
protective stop, asks System Two once and counts the rest on ``diag/matcher``.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from iros.matcher.escalation import EscalationGate, is_stopped, signature, similarity
from iros.shared.messages import (
    Decision,
    Diagnostics,
    DiagnosticsRequest,
    ExecutorState,
    Goal,
    SceneDescription,
)
from iros.shared.runtime import Node
from iros.shared.testing import Router, spawn_service, stop_process
from tests.matcher.scenes import corridor, fact, ocr, t_junction
from tests.matcher.test_service import ambiguous, next_decision, wait_trip


def state(
    name: str = "Forward", safety: str = "go", seq: int | None = None, estop: bool = False
) -> ExecutorState:
    return ExecutorState(stamp=1.0, state=name, safety=safety, decision_seq=seq, estop=estop)  # type: ignore[arg-type]


@pytest.mark.unit
def test_stopped_means_a_safety_stop_an_estop_or_a_standing_state() -> None:
    assert not is_stopped(state("Forward", "go"))
    assert not is_stopped(state("CCW", "go"))
    assert is_stopped(state("Forward", "protect"))
    assert is_stopped(state("Forward", "stop"))
    assert is_stopped(state("EStop", "estop", estop=True))
    assert is_stopped(state("Hold", "go"))


@pytest.mark.unit
def test_signature_similarity_tells_the_same_place_from_a_changed_view() -> None:
    a = signature(t_junction(3, texts=[ocr("A301-A310 <-")]))
    same = signature(t_junction(9, texts=[ocr("a301-a310 <-  ")]))
    assert similarity(a, same) == 1.0
    changed = signature(corridor(10))
    assert similarity(a, changed) < 0.7


@pytest.mark.unit
def test_once_per_stop_episode_and_scene_change() -> None:
    gate = EscalationGate(0.7)
    gate.on_executor_state(state("Forward", "protect"))
    first = ambiguous(1)
    assert gate.admit(first)
    gate.on_asked(first)
    assert [gate.admit(ambiguous(k)) for k in range(2, 12)] == [False] * 10  # the same place, refreshed
    turned = corridor(12)
    assert gate.admit(turned)  # the view changed (the robot rotated): one more question
    gate.on_asked(turned)
    assert not gate.admit(corridor(13))
    # a moving state from before the last question (still on the wire) does not end the episode
    gate.on_executor_state(state("Forward", "go", seq=5))
    assert not gate.admit(ambiguous(14))
    gate.on_executor_state(state("Forward", "go", seq=12))  # moving on an answer: a new place
    assert gate.admit(ambiguous(15))
    gate.on_asked(ambiguous(15))
    gate.on_executor_state(state("Forward", "protect", seq=15))
    assert not gate.admit(ambiguous(16))
    assert gate.counters == {
        "escalation.stop_episodes": 2,
        "escalation.asked_while_stopped": 2,
        "escalation.asked_again_while_stopped": 1,
        "escalation.suppressed_same_scene": 13,
        "escalation.scene_changes": 1,
    }


@pytest.mark.unit
def test_a_question_that_got_no_answer_may_be_asked_again() -> None:
    # The reasoner died holding the question (CI: the kill test's robot held for ever once the
    # reasoner was back): a timeout or an error is no answer, so the same view is asked again.
    gate = EscalationGate(0.7)
    gate.on_executor_state(state("Hold", "go"))
    first = ambiguous(1)
    gate.on_asked(first)
    assert not gate.admit(ambiguous(2))
    gate.on_unanswered(1)
    assert gate.admit(ambiguous(3))
    gate.on_asked(ambiguous(3))
    gate.on_unanswered(99)  # a reply for a scene not asked about changes nothing
    assert not gate.admit(ambiguous(4))
    assert gate.counters["escalation.unanswered_asked_again"] == 1


@pytest.mark.unit
def test_moving_robots_are_never_gated() -> None:
    gate = EscalationGate(0.7)
    gate.on_executor_state(state("Forward", "go"))
    for k in range(5):
        scene = ambiguous(k)
        assert gate.admit(scene)
        gate.on_asked(scene)
    assert "escalation.suppressed_same_scene" not in gate.counters


def _diag(node: Node) -> dict[str, int]:
    return dict(
        node.request(node.keys.diag("matcher"), DiagnosticsRequest(), Diagnostics, timeout=3.0).counters
    )


@pytest.mark.integration
@pytest.mark.timeout(300)
def test_the_matcher_asks_system_two_once_for_a_robot_held_at_the_same_place(
    router: Router, tmp_path: Path
) -> None:
    config_path = router.write_config(
        tmp_path / "config.yaml", {"matcher": {"think_deadline_s": 5.0}, "reasoner": {"backend": "rules"}}
    )
    matcher = spawn_service("matcher", config_path, log_path=tmp_path / "matcher.log")
    reasoner = spawn_service("reasoner", config_path, log_path=tmp_path / "reasoner.log")
    node = Node.open("tester", router.config(), install_signals=False, setup_logs=False)
    try:
        decisions = node.subscribe(node.keys.decision, Decision)
        goals = node.publisher(node.keys.goal, Goal)
        scenes = node.publisher(node.keys.scene, SceneDescription)
        states = node.publisher(node.keys.executor_state, ExecutorState)
        router.wait_alive("matcher", timeout=120)
        router.wait_alive("reasoner", timeout=120)
        goals.put(Goal(id="g-1", text="go to room 306", destination_text="306", stamp=time.time()))
        wait_trip(node, "matching", timeout=60)
        states.put(state("Forward", "protect"))  # blocked by an obstacle: standing still
        time.sleep(0.5)
        scenes.put(ambiguous(1))
        answer = next_decision(node, decisions, 30)
        assert answer.seq == 1 and answer.source == "system2"
        for k in range(2, 12):  # perception's refresh of the unchanged view
            scenes.put(ambiguous(k))
            time.sleep(0.1)
        scenes.put(
            corridor(12).model_copy(
                update={"spatial": [*corridor(12).spatial, fact("person", "front", "front", "immediate")]}
            )
        )
        changed = next_decision(node, decisions, 30)
        assert changed.seq == 12  # a changed view is decided (by System One here)
        counters = _diag(node)
        assert counters.get("think_requests") == 1, counters
        assert counters.get("escalation.suppressed_same_scene") == 10, counters
        assert counters.get("escalation.asked_while_stopped") == 1, counters
        assert "escalation.asked_again_while_stopped" not in counters, counters
    finally:
        node.close()
        stop_process(matcher)
        stop_process(reasoner)
