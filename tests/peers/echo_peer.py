"""A second process for transport tests: echoes every message type back, answers queries.

Run as ``python -m tests.peers.echo_peer`` with IROS_CONFIG pointing at a router. It is a
real service built on the runtime: every key of DESIGN.md §3 is subscribed with its type,
and each decoded message is re-encoded onto ``iros/{robot}/echo/{kind}``.
"""

from __future__ import annotations

import sys
from typing import Any

from iros.shared.config import load_config
from iros.shared.messages import (
    ConditionActionTable,
    Decision,
    ExecutorState,
    FrameSet,
    GateScore,
    Goal,
    Message,
    RangeReading,
    SceneDescription,
    TableRequest,
    ThinkRequest,
    VelocityCommand,
)
from iros.shared.runtime import Node, Received, Request, run_service


def body(node: Node) -> None:
    k = node.keys
    topics: list[tuple[str, type[Message]]] = [
        (k.frames, FrameSet),
        (k.gate, GateScore),
        (k.scene, SceneDescription),
        (k.goal, Goal),
        (k.decision, Decision),
        (k.executor_state, ExecutorState),
        (k.base_cmd, VelocityCommand),
        (k.base_range, RangeReading),
    ]
    echoes: dict[str, Any] = {}
    for key, kind in topics:
        # Reliable and deep queues here: the test counts every message it sent.
        node.subscribe(key, kind, latest_wins=False, capacity=2048)
        echoes[kind.KIND] = node.publisher(f"{k.root}/echo/{kind.KIND}", kind)
    table_q = node.queryable(k.table, TableRequest)
    think_q = node.queryable(k.think, ThinkRequest)
    while node.running:
        event = node.next_event(0.1)
        if isinstance(event, Received):
            echoes[event.message.KIND].put(event.message)
        elif isinstance(event, Request) and event.inbox is table_q:
            req = event.message
            if req.goal.destination_text is None:
                event.reply_error(
                    "bad_request", "goal.destination_text is required by this peer", req.request_id
                )
                continue
            event.reply(
                ConditionActionTable(
                    request_id=req.request_id,
                    goal_id=req.goal.id,
                    destination_text=req.goal.destination_text,
                    goal_description=req.goal.text,
                    entries=[{"condition": "A straight hallway", "action": {"kind": "forward"}}],  # type: ignore[list-item]
                )
            )
        elif isinstance(event, Request) and event.inbox is think_q:
            req = event.message
            event.reply(
                Decision(
                    seq=req.scene.seq,
                    stamp=req.scene.stamp,
                    action={"kind": "hold"},
                    source="system2",
                    request_id=req.request_id,
                )  # type: ignore[arg-type]
            )


if __name__ == "__main__":
    sys.exit(run_service("echo", load_config(), body))
