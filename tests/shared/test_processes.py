"""Two services in separate processes over a real router; kill, stop, liveliness."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from iros.shared.messages import ConditionActionTable, Decision, Message, TableRequest, ThinkRequest
from iros.shared.runtime import Node, Received, RequestError
from iros.shared.testing import Router, spawn

from .samples import all_messages, goal, scene

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]

PUBSUB_KEYS = {
    "frame_set": "frames",
    "gate_score": "gate",
    "scene_description": "scene",
    "goal": "goal",
    "decision": "decision",
    "executor_state": "executor_state",
    "velocity_command": "base_cmd",
    "range_reading": "base_range",
}


def _start_peer(router: Router, tmp_path: Path):
    config = router.write_config(tmp_path / "peer.yaml")
    proc = spawn(
        ["-m", "tests.peers.echo_peer"],
        config_path=config,
        env={"PYTHONPATH": str(REPO)},
        log_path=tmp_path / "peer.log",
    )
    router.wait_alive("echo", timeout=20.0)
    return proc


def test_every_message_type_crosses_processes_intact(router: Router, tmp_path: Path) -> None:
    peer = _start_peer(router, tmp_path)
    try:
        with Node.open("tester", router.config(), install_signals=False, setup_logs=False) as node:
            samples = {m.KIND: m for m in all_messages() if m.KIND in PUBSUB_KEYS}
            echoes = {
                kind: node.subscribe(f"{node.keys.root}/echo/{kind}", type(m), latest_wins=False)
                for kind, m in samples.items()
            }
            time.sleep(0.5)
            for kind, message in samples.items():
                node.publisher(getattr(node.keys, PUBSUB_KEYS[kind]), type(message)).put(message)
            got: dict[str, Message] = {}
            deadline = time.monotonic() + 5.0
            while len(got) < len(samples) and time.monotonic() < deadline:
                event = node.next_event(0.1)
                if isinstance(event, Received):
                    got[event.message.KIND] = event.message
            assert set(got) == set(samples)
            for kind, message in samples.items():
                assert got[kind] == message, kind
            assert all(inbox.received == 1 for inbox in echoes.values())

            table = node.request(
                node.keys.table, TableRequest(request_id="t-9", goal=goal()), ConditionActionTable, 5.0
            )
            assert table.request_id == "t-9" and table.destination_text == "306"
            with pytest.raises(RequestError) as info:
                no_dest = goal().model_copy(update={"destination_text": None})
                node.request(
                    node.keys.table, TableRequest(request_id="t-10", goal=no_dest), ConditionActionTable, 5.0
                )
            assert info.value.code == "bad_request" and "destination_text" in info.value.message
            decision = node.request(
                node.keys.think, ThinkRequest(request_id="k-1", goal=goal(), scene=scene()), Decision, 5.0
            )
            assert decision.request_id == "k-1" and decision.seq == scene().seq
    finally:
        peer.send_signal(signal.SIGTERM)
        assert peer.wait(5.0) == 0


def test_sigkill_removes_the_liveliness_token_within_2s(router: Router, tmp_path: Path) -> None:
    peer = _start_peer(router, tmp_path)
    killed = time.monotonic()
    peer.kill()
    peer.wait(5.0)
    router.wait_gone("echo", timeout=2.0)
    assert time.monotonic() - killed < 2.0


def test_sigterm_exits_0_within_2s_and_undeclares(router: Router, tmp_path: Path) -> None:
    peer = _start_peer(router, tmp_path)
    started = time.monotonic()
    peer.send_signal(signal.SIGTERM)
    assert peer.wait(2.0) == 0
    assert time.monotonic() - started < 2.0
    assert "echo" not in router.alive()
    log = (tmp_path / "peer.log").read_text()
    assert "stopped" in log
