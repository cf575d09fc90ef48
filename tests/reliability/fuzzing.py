"""Hostile payloads for live fuzzing: every one must be rejected by the receiving service.

Each case is built so that it can never decode as the target message (so every delivery
must show up as one reject): random bytes, truncated envelopes, wrong schema versions,
huge arrays, NaN/inf in float fields, deep nesting, wrong kinds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import msgpack
from hypothesis import strategies as st

from iros.shared.codec import encode
from iros.shared.keys import Keys
from iros.shared.messages import (
    SCHEMA_VERSION,
    Decision,
    FrameSet,
    GateScore,
    Goal,
    Message,
    OperatorReset,
    RangeReading,
    SceneDescription,
    TableRequest,
    ThinkRequest,
    TripRequest,
    VelocityCommand,
)
from tests.shared import samples


@dataclass(frozen=True)
class Target:
    key: str
    kind: type[Message]
    readers: tuple[str, ...]  # services that decode it (one reject each)
    query: bool = False
    best_effort: bool = False


def targets(keys: Keys) -> list[Target]:
    """Every subscribed key and every queryable of the five services."""
    return [
        Target(keys.base_cmd, VelocityCommand, ("camera",)),
        Target(keys.frames, FrameSet, ("perception", "matcher", "executor"), best_effort=True),
        Target(keys.goal, Goal, ("perception", "matcher")),
        Target(keys.scene, SceneDescription, ("matcher",)),
        Target(keys.decision, Decision, ("executor",)),
        Target(keys.base_range, RangeReading, ("executor",), best_effort=True),
        Target(keys.gate, GateScore, ("executor",), best_effort=True),
        Target(keys.executor_reset, OperatorReset, ("executor",)),
        Target(keys.trip, TripRequest, ("matcher",), query=True),
        Target(keys.table, TableRequest, ("reasoner",), query=True),
        Target(keys.think, ThinkRequest, ("reasoner",), query=True),
    ]


def _sample(kind: type[Message]) -> Message:
    for message in samples.all_messages():
        if isinstance(message, kind):
            return message
    if kind is TripRequest:  # a request without fields
        return TripRequest()
    raise LookupError(f"no sample of {kind.__name__} in tests/shared/samples.py")


def _envelope(kind: type[Message], body: object, version: object = SCHEMA_VERSION) -> bytes:
    return msgpack.packb({"v": version, "k": kind.KIND, "d": body}, use_bin_type=True)


def _body(kind: type[Message]) -> dict[str, object]:
    return _sample(kind).model_dump(mode="python")


def _nested(depth: int) -> object:
    value: object = 0
    for _ in range(depth):
        value = [value]
    return value


def bad_payloads(kind: type[Message]) -> st.SearchStrategy[tuple[str, bytes]]:
    """(what, payload) pairs that must all be rejected as ``kind``."""
    valid = encode(_sample(kind))
    body = _body(kind)
    floats = [k for k, v in body.items() if isinstance(v, float)]
    return st.one_of(
        # random bytes that do not happen to be a map (a map needs v, k, d and a valid body)
        st.binary(max_size=512).map(lambda b: ("random_bytes", b)),
        st.integers(0, len(valid) - 1).map(lambda n: ("truncated", valid[:n])),
        st.one_of(st.integers(-(2**63), 2**64 - 1), st.text(max_size=8), st.none())
        .filter(lambda v: v != SCHEMA_VERSION)
        .map(lambda v: ("wrong_version", _envelope(kind, body, v))),
        st.integers(50_000, 200_000).map(
            lambda n: ("huge_array", _envelope(kind, {**body, "huge": [0.5] * n}))
        ),
        st.sampled_from([math.nan, math.inf, -math.inf]).map(
            lambda x: (
                "nan_inf",
                _envelope(kind, {**body, (floats[0] if floats else "not_a_field"): x}),
            )
        ),
        st.integers(100, 500).map(
            lambda d: ("deep_nesting", _envelope(kind, {**body, "nested": _nested(d)}))
        ),
        st.sampled_from(["goal", "decision", "frame_set", "nonsense"])
        .filter(lambda k: k != kind.KIND)
        .map(
            lambda k: (
                "wrong_kind",
                msgpack.packb({"v": SCHEMA_VERSION, "k": k, "d": body}, use_bin_type=True),
            )
        ),
    )
