"""Property-based fuzzing of the decoder: whatever arrives, the answer is a message or a DecodeError."""

from __future__ import annotations

import math

import msgpack
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iros.shared.codec import DecodeError, decode, encode
from iros.shared.messages import MESSAGE_TYPES, SCHEMA_VERSION, Message

from .samples import all_messages

pytestmark = pytest.mark.unit

SAMPLES = {type(m): m for m in all_messages()}
KINDS = st.sampled_from(sorted(MESSAGE_TYPES, key=lambda t: t.KIND))
FUZZ = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])

json_like = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**63), 2**63 - 1)
    | st.floats(allow_nan=True)
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda children: (
        st.lists(children, max_size=5) | st.dictionaries(st.text(max_size=8), children, max_size=5)
    ),
    max_leaves=30,
)


def _decodes_or_rejects(payload: bytes, kind: type[Message]) -> None:
    try:
        message = decode(payload, kind, max_bytes=1 << 20)
    except DecodeError as exc:
        assert exc.reason in {
            "oversized",
            "not_msgpack",
            "bad_envelope",
            "wrong_version",
            "wrong_kind",
            "invalid",
        }
    else:
        assert isinstance(message, kind)
        assert decode(encode(message), kind) == message  # what validates also round-trips


@FUZZ
@given(kind=KINDS, payload=st.binary(max_size=512))
def test_random_bytes(kind: type[Message], payload: bytes) -> None:
    _decodes_or_rejects(payload, kind)


@FUZZ
@given(kind=KINDS, data=st.data())
def test_truncated_and_bit_flipped_valid_messages(kind: type[Message], data: st.DataObject) -> None:
    payload = bytearray(encode(SAMPLES[kind]))
    cut = data.draw(st.integers(0, len(payload)))
    flips = data.draw(st.lists(st.integers(0, max(0, cut - 1)), max_size=4))
    for i in flips:
        if cut:
            payload[i] ^= 0xFF
    _decodes_or_rejects(bytes(payload[:cut]), kind)


@FUZZ
@given(kind=KINDS, version=st.integers(-(2**63), 2**63 - 1) | st.text(max_size=5) | st.none())
def test_wrong_schema_versions(kind: type[Message], version: object) -> None:
    body = SAMPLES[kind].model_dump(mode="python")
    payload = msgpack.packb({"v": version, "k": kind.KIND, "d": body}, use_bin_type=True)
    if version == SCHEMA_VERSION:
        assert decode(payload, kind) == SAMPLES[kind]
    else:
        with pytest.raises(DecodeError) as info:
            decode(payload, kind)
        assert info.value.reason == "wrong_version"


@FUZZ
@given(kind=KINDS, data=st.data())
def test_fields_replaced_by_arbitrary_values_nan_inf_and_deep_nesting(
    kind: type[Message], data: st.DataObject
) -> None:
    body = SAMPLES[kind].model_dump(mode="python")
    if body:
        field = data.draw(st.sampled_from(sorted(body)))
        body[field] = data.draw(json_like | st.sampled_from([math.nan, math.inf, -math.inf, 2**63 - 1]))
    payload = msgpack.packb({"v": SCHEMA_VERSION, "k": kind.KIND, "d": body}, use_bin_type=True)
    _decodes_or_rejects(payload, kind)


@FUZZ
@given(kind=KINDS, size=st.integers(1 << 20, 3 << 20))
def test_huge_arrays_are_rejected_by_size(kind: type[Message], size: int) -> None:
    payload = msgpack.packb({"v": SCHEMA_VERSION, "k": kind.KIND, "d": {"data": b"\x00" * size}})
    with pytest.raises(DecodeError) as info:
        decode(payload, kind, max_bytes=1 << 20)
    assert info.value.reason == "oversized"
