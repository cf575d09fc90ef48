"""The service runtime on a live in-process router: typed I/O, rejects, QoS, requests."""

from __future__ import annotations

import time

import msgpack
import pytest

from iros.shared.codec import encode
from iros.shared.messages import (
    SCHEMA_VERSION,
    ConditionActionTable,
    Decision,
    Diagnostics,
    DiagnosticsRequest,
    FrameSet,
    Goal,
    TableRequest,
    ThinkRequest,
)
from iros.shared.runtime import Node, Received, ReplyReceived, Request, RequestError
from iros.shared.testing import Router

from .samples import frame_set, goal, scene, table

pytestmark = pytest.mark.integration


def _node(router: Router, name: str, **overrides: object) -> Node:
    return Node.open(name, router.config(**overrides), install_signals=False, setup_logs=False)


def _drain(node: Node, seconds: float) -> list[object]:
    events, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        event = node.next_event(0.05)
        if event is not None:
            events.append(event)
    return events


def _diag(node: Node, service: str) -> Diagnostics:
    return node.request(node.keys.diag(service), DiagnosticsRequest(), Diagnostics, timeout=2.0)


def test_bad_messages_are_dropped_counted_per_kind_and_the_service_keeps_serving(router: Router) -> None:
    sender = _node(router, "sender", **{"bus.max_payload_bytes": 4096})
    receiver = _node(router, "receiver", **{"bus.max_payload_bytes": 4096})
    with sender, receiver:
        goals = receiver.subscribe(receiver.keys.goal, Goal)
        time.sleep(0.3)
        key = sender.keys.goal
        bad = {
            "not_msgpack": b"\xc1\xc1garbage",
            "wrong_version": msgpack.packb(
                {"v": SCHEMA_VERSION + 1, "k": "goal", "d": {"id": "g", "text": "x"}}
            ),
            "invalid": msgpack.packb({"v": SCHEMA_VERSION, "k": "goal", "d": {"id": "g"}}),
            "wrong_kind": encode(table()),
            "oversized": encode(Goal(id="g", text="x" * 500)).ljust(5000, b"\x00"),
        }
        for payload in bad.values():
            sender.session.put(key, payload)
            sender.session.put(key, payload)
        sender.publisher(key, Goal).put(goal())
        events = _drain(receiver, 1.0)
        received = [e.message for e in events if isinstance(e, Received) and e.inbox is goals]
        assert received == [goal()]
        rejects = _diag(sender, "receiver").rejects
        for reason in bad:
            assert rejects.get(f"{key}|{reason}") == 2, (reason, rejects)


def test_publisher_refuses_a_message_over_the_cap(router: Router) -> None:
    with _node(router, "sender", **{"bus.max_payload_bytes": 4096}) as node:
        pub = node.publisher(node.keys.frames, FrameSet)
        with pytest.raises(ValueError, match=r"bus\.max_payload_bytes"):
            pub.put(frame_set(width=320, height=240))


def test_latest_wins_for_frames_and_bounded_fifo_for_reliable_keys(router: Router) -> None:
    sender, receiver = _node(router, "sender"), _node(router, "receiver")
    with sender, receiver:
        frames = receiver.subscribe(receiver.keys.frames, FrameSet)
        goals = receiver.subscribe(receiver.keys.goal, Goal)
        time.sleep(0.3)
        fpub, gpub = sender.publisher(sender.keys.frames, FrameSet), sender.publisher(sender.keys.goal, Goal)
        for seq in range(20):
            fpub.put(frame_set(seq))
            gpub.put(Goal(id=f"g{seq}", text="go"))
        time.sleep(0.5)  # the consumer is "slow": it reads only now
        events = _drain(receiver, 0.5)
        got_frames = [e.message.seq for e in events if isinstance(e, Received) and e.inbox is frames]
        got_goals = [e.message.id for e in events if isinstance(e, Received) and e.inbox is goals]
        assert got_frames == [19]  # a slow consumer sees the newest frame only
        # mission/goal keeps a FIFO of 16: the oldest 4 are dropped and counted, never blocking
        assert got_goals == [f"g{i}" for i in range(4, 20)]
        assert _diag(sender, "receiver").rejects == {f"{receiver.keys.goal}|overflow": 4}


def test_request_reply_error_unavailable_and_timeout(router: Router) -> None:
    client, server = _node(router, "client"), _node(router, "server")
    with client, server:
        tables = server.queryable(server.keys.table, TableRequest)
        time.sleep(0.3)
        with pytest.raises(RequestError) as info:
            client.request(
                client.keys.think, ThinkRequest(request_id="k", goal=goal(), scene=scene()), Decision, 1.0
            )
        assert info.value.code == "unavailable"

        client.request_async(
            client.keys.table,
            TableRequest(request_id="t-1", goal=goal()),
            ConditionActionTable,
            3.0,
            tag="t-1",
        )
        request = server.next_event(2.0)
        assert isinstance(request, Request) and request.inbox is tables
        request.reply(table())
        reply = client.next_event(2.0)
        assert isinstance(reply, ReplyReceived) and reply.tag == "t-1" and reply.reply == table()

        client.request_async(
            client.keys.table,
            TableRequest(request_id="t-2", goal=goal()),
            ConditionActionTable,
            3.0,
            tag="t-2",
        )
        request = server.next_event(2.0)
        assert isinstance(request, Request)
        request.reply_error("bad_request", "goal has no destination", "t-2")
        reply = client.next_event(2.0)
        assert isinstance(reply, ReplyReceived) and reply.error is not None
        assert reply.error.code == "bad_request" and "destination" in reply.error.message

        started = time.monotonic()
        client.request_async(
            client.keys.table,
            TableRequest(request_id="t-3", goal=goal()),
            ConditionActionTable,
            0.5,
            tag="t-3",
        )
        pending = server.next_event(2.0)  # taken and held, never answered
        assert isinstance(pending, Request)
        reply = client.next_event(3.0)
        assert isinstance(reply, ReplyReceived) and reply.error is not None and reply.error.code == "timeout"
        assert time.monotonic() - started < 2.0


def test_malformed_query_gets_an_error_reply_and_is_counted(router: Router) -> None:
    client, server = _node(router, "client"), _node(router, "server")
    with client, server:
        server.queryable(server.keys.table, TableRequest)
        time.sleep(0.3)
        replies = list(client.session.get(client.keys.table, payload=b"\x00\x01", timeout=2.0))
        assert len(replies) == 1 and replies[0].err is not None
        assert _diag(client, "server").rejects == {f"{client.keys.table}|not_msgpack": 1}


def test_liveliness_token_and_diagnostics(router: Router) -> None:
    with _node(router, "matcher") as node:
        assert "matcher" not in router.alive()  # not serving yet: nothing declared
        node.ready()
        router.wait_alive("matcher", timeout=3.0)
        node.counters["decisions"] += 3
        diag = _diag(node, "matcher")
        assert diag.service == "matcher" and diag.counters == {"decisions": 3} and diag.health == "ok"
    assert router.wait_gone("matcher", timeout=2.0) < 2.0
