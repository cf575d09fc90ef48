"""The reasoner as its own process over a real in-process Zenoh router."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from iros.shared.codec import decode, encode
from iros.shared.messages import (
    ActionKind,
    ConditionActionTable,
    Decision,
    Diagnostics,
    ErrorReply,
    Goal,
    TableRequest,
    ThinkRequest,
)
from iros.shared.runtime import Node, ReplyReceived, RequestError
from iros.shared.testing import Router, spawn_service, stop_process
from tests.reasoner.scenes import GOAL, frames, t_junction

pytestmark = pytest.mark.integration


def _wait_healthy(router: Router, timeout: float = 60.0) -> Diagnostics:
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        for reply in router.session.get(router.keys.diag("reasoner"), timeout=1.0):
            if reply.ok is not None:
                last = decode(reply.ok.payload.to_bytes(), Diagnostics)
                if last.health != "loading":
                    return last
        time.sleep(0.2)
    raise TimeoutError(f"reasoner not ready: {last}")


def _start(router: Router, tmp_path: Path, reasoner: dict[str, Any]) -> Any:
    config = router.write_config(tmp_path / "config.yaml", {"reasoner": reasoner})
    proc = spawn_service("reasoner", config, log_path=tmp_path / "reasoner.log")
    router.wait_alive("reasoner", timeout=30)
    return proc


@pytest.fixture
def client(router: Router) -> Iterator[Node]:
    node = Node.open("tester", router.config(), install_signals=False, setup_logs=False)
    try:
        yield node
    finally:
        node.close()


def test_rules_service_answers_table_think_and_bad_requests(
    router: Router, tmp_path: Path, client: Node
) -> None:
    proc = _start(router, tmp_path, {"backend": "rules"})
    try:
        assert _wait_healthy(router).health == "ok"
        keys = router.keys
        table = client.request(
            keys.table, TableRequest(request_id="tb", goal=GOAL), ConditionActionTable, 10.0
        )
        assert table.request_id == "tb" and table.destination_text == "306" and len(table.entries) >= 6
        think = ThinkRequest(request_id="th", goal=GOAL, scene=t_junction("A301-A310 <-"), table=table)
        decision = client.request(keys.think, think, Decision, 10.0)
        assert decision.request_id == "th" and decision.source == "system2"
        assert decision.action.kind == ActionKind.CCW
        # An empty goal does not validate: a clear error reply, and the service keeps serving.
        blank = ThinkRequest.model_construct(
            request_id="bl",
            goal=Goal.model_construct(id="g", text="  ", destination_text=None, stamp=0.0),
            scene=t_junction(None),
            frames=None,
            table=None,
            augment=True,
            deadline_s=5.0,
        )
        replies = list(router.session.get(keys.think, payload=encode(blank), timeout=5.0))
        assert replies and replies[0].err is not None
        assert decode(replies[0].err.payload.to_bytes(), ErrorReply).code == "bad_request"
        again = client.request(keys.think, think.model_copy(update={"request_id": "th2"}), Decision, 10.0)
        assert again.request_id == "th2"
    finally:
        assert stop_process(proc) == 0


def test_a_model_that_cannot_load_is_reported_not_a_hang(
    router: Router, tmp_path: Path, client: Node
) -> None:
    missing = tmp_path / "no-such-model"
    proc = _start(router, tmp_path, {"backend": "gemma3", "model": {"path": str(missing), "repo_id": None}})
    try:
        assert _wait_healthy(router).health == "backend unavailable"
        think = ThinkRequest(request_id="th", goal=GOAL, scene=t_junction(None))
        with pytest.raises(RequestError) as info:
            client.request(router.keys.think, think, Decision, 10.0)
        assert info.value.code == "unavailable"
        assert "reasoner.model" in info.value.message and str(missing) in info.value.message
    finally:
        assert stop_process(proc) == 0


def _collect(client: Node, tags: set[str], timeout: float) -> dict[str, ReplyReceived[Any]]:
    out: dict[str, ReplyReceived[Any]] = {}
    deadline = time.monotonic() + timeout
    while set(out) != tags and time.monotonic() < deadline:
        event = client.next_event(timeout=0.1)
        if isinstance(event, ReplyReceived):
            out[event.tag] = event
    return out


def test_gemma3_service_supersedes_holds_on_deadline_and_thinks(
    router: Router, tmp_path: Path, client: Node, tiny_model_dir: Path
) -> None:
    proc = _start(
        router,
        tmp_path,
        {
            "backend": "gemma3",
            "model": {"path": str(tiny_model_dir), "dtype": "float32", "device": "cpu"},
            "token_budget": 24,
            "table_max_tokens": 100,
            "table_retries": 1,
        },
    )
    try:
        assert _wait_healthy(router).health == "ok"
        keys = router.keys
        # The table (two garbage tries from random weights) keeps the model busy for a while.
        table = TableRequest(request_id="tb", goal=GOAL, frames=frames(1))
        client.request_async(keys.table, table, ConditionActionTable, 60.0, "table")
        time.sleep(0.3)
        older = ThinkRequest(
            request_id="old",
            goal=GOAL,
            scene=t_junction(
                None,
            ),
            frames=frames(2),
        )
        client.request_async(keys.think, older, Decision, 30.0, "old")
        time.sleep(0.1)
        late = ThinkRequest(request_id="late", goal=GOAL, scene=t_junction("A301-A310 <-"), deadline_s=0.5)
        client.request_async(keys.think, late, Decision, 30.0, "late")
        got = _collect(client, {"table", "old", "late"}, 60.0)

        assert isinstance(got["old"].error, RequestError) and got["old"].error.code == "superseded"
        assert "late" in got["old"].error.message
        hold = got["late"].reply
        assert hold is not None and hold.request_id == "late"
        assert hold.action.kind == ActionKind.HOLD and hold.source == "timeout"
        assert got["late"].elapsed_s < 5.0  # answered at its deadline, not after the table
        table_error = got["table"].error
        assert table_error is not None and table_error.code == "internal"
        assert "after 2 tries" in table_error.message

        think = ThinkRequest(request_id="now", goal=GOAL, scene=t_junction("A301-A310 <-"), frames=frames(3))
        decision = client.request(keys.think, think, Decision, 30.0)
        assert decision.request_id == "now" and decision.source == "system2"
        assert decision.action.kind not in (ActionKind.HOLD, ActionKind.ESTOP)
        assert decision.stats["tokens"] <= 24 + 12 and decision.stats["ttft_s"] > 0
        # The reply goes out before the service counts it: wait for the count, not a quiet CPU.
        deadline = time.monotonic() + 20.0
        counters = _wait_healthy(router).counters
        while counters.get("think_ok") != 1 and time.monotonic() < deadline:
            time.sleep(0.1)
            counters = _wait_healthy(router).counters
        assert counters.get("think_superseded") == 1 and counters.get("think_hold") == 1
        assert counters.get("table_internal") == 1 and counters.get("think_ok") == 1
    finally:
        assert stop_process(proc) == 0
