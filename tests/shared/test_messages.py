"""The codec and the message contracts: round trips and every kind of reject."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from pydantic import ValidationError

from iros.shared.codec import DecodeError, decode, encode
from iros.shared.images import decode_camera
from iros.shared.messages import (
    MESSAGE_TYPES,
    SCHEMA_VERSION,
    Action,
    ActionKind,
    Array,
    Decision,
    FrameSet,
    Goal,
    RangeReading,
    VelocityCommand,
)

from .samples import all_messages, frame_set

pytestmark = pytest.mark.unit


def test_every_message_type_has_a_sample() -> None:
    assert {type(m) for m in all_messages()} == set(MESSAGE_TYPES)


@pytest.mark.parametrize("message", all_messages(), ids=lambda m: m.KIND)
def test_round_trip_is_lossless(message) -> None:
    assert decode(encode(message), type(message)) == message


def test_frame_set_carries_real_jpeg_and_typed_labels() -> None:
    fs = decode(encode(frame_set()), FrameSet)
    front = fs.camera("front")
    assert front is not None
    rgb = decode_camera(front)
    assert rgb.shape == (48, 64, 3) and rgb.dtype == np.uint8
    assert front.labels is not None
    assert front.labels.to_numpy().shape == (48, 64)


def test_wire_format_is_a_plain_msgpack_envelope() -> None:
    raw = msgpack.unpackb(encode(Goal(id="g", text="go to room 306")), raw=False)
    assert raw["v"] == SCHEMA_VERSION and raw["k"] == "goal"
    assert raw["d"]["text"] == "go to room 306"


def _envelope(kind: str, body: object, version: int = SCHEMA_VERSION) -> bytes:
    return msgpack.packb({"v": version, "k": kind, "d": body}, use_bin_type=True)


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"\xc1not msgpack", "not_msgpack"),
        (encode(Goal(id="g", text="x"))[:-3], "not_msgpack"),
        (msgpack.packb([1, 2, 3]), "bad_envelope"),
        (_envelope("goal", {"id": "g", "text": "x"}, version=SCHEMA_VERSION + 1), "wrong_version"),
        (_envelope("decision", {"id": "g", "text": "x"}), "wrong_kind"),
        (_envelope("goal", {"id": "g"}), "invalid"),
        (_envelope("goal", {"id": "g", "text": "x", "extra": 1}), "invalid"),
        (_envelope("goal", {"id": "g", "text": "   "}), "invalid"),
    ],
)
def test_bad_payloads_are_rejected_with_a_reason(payload: bytes, reason: str) -> None:
    with pytest.raises(DecodeError) as info:
        decode(payload, Goal)
    assert info.value.reason == reason


def test_oversized_payload_is_rejected_before_parsing() -> None:
    with pytest.raises(DecodeError) as info:
        decode(b"\x00" * 2048, Goal, max_bytes=1024)
    assert info.value.reason == "oversized"


def test_nan_and_inf_are_invalid() -> None:
    body = {"seq": 1, "stamp": 1.0, "vx": math.nan, "ttl_s": 0.2}
    with pytest.raises(DecodeError, match="vx"):
        decode(_envelope("velocity_command", body), VelocityCommand)
    body = {"stamp": 1.0, "ranges_m": {"front": math.inf}}
    with pytest.raises(DecodeError):
        decode(_envelope("range_reading", body), RangeReading)


def test_deep_nesting_is_rejected_not_a_crash() -> None:
    # Built by hand: msgpack's own packer refuses to nest this deep.
    deep = b"\x91" * 100_000 + b"\xa1x"  # 100k one-element arrays around "x"
    head = msgpack.packb({"v": SCHEMA_VERSION, "k": "goal"})
    payload = bytes([head[0] + 1]) + head[1:] + msgpack.packb("d") + b"\x81" + msgpack.packb("text") + deep
    with pytest.raises(DecodeError):
        decode(payload, Goal)


def test_array_checks_its_byte_count() -> None:
    arr = Array.from_numpy(np.arange(6, dtype=np.float32).reshape(2, 3))
    assert np.array_equal(arr.to_numpy(), np.arange(6, dtype=np.float32).reshape(2, 3))
    with pytest.raises(ValidationError, match="needs 24"):
        Array(dtype="float32", shape=(2, 3), data=b"\x00" * 10)


def test_not_jpeg_image_data_is_rejected() -> None:
    fs = frame_set()
    body = fs.model_dump(mode="python")
    body["cameras"][0]["data"] = b"\x89PNG\r\n\x1a\n"
    with pytest.raises(DecodeError, match="JPEG"):
        decode(_envelope("frame_set", body), FrameSet)


def test_velocity_command_ttl_is_bounded_and_expires() -> None:
    cmd = VelocityCommand(seq=1, stamp=10.0, vx=0.2, ttl_s=0.3)
    assert not cmd.expired(10.2) and cmd.expired(10.31)
    with pytest.raises(ValidationError, match="ttl_s"):
        VelocityCommand(seq=1, stamp=10.0, ttl_s=0.0)


@pytest.mark.parametrize(
    ("text", "kind", "degrees"),
    [
        ("Forward", ActionKind.FORWARD, None),
        ("CW(90)", ActionKind.CW, 90.0),
        ("ccw(45°)", ActionKind.CCW, 45.0),
        ("CCW (30 degrees)", ActionKind.CCW, 30.0),
        ("Turn Back", ActionKind.TURN_BACK, None),
        ("TurnBack", ActionKind.TURN_BACK, None),
        ("Idle", ActionKind.IDLE, None),
        ("arrived", ActionKind.IDLE, None),
        ("CW", ActionKind.CW, 90.0),
    ],
)
def test_action_parse_reads_the_papers_notation(text: str, kind: ActionKind, degrees: float | None) -> None:
    action = Action.parse(text)
    assert (action.kind, action.degrees) == (kind, degrees)
    assert Action.parse(str(action)) == action


@pytest.mark.parametrize("text", ["jump", "CW(0)", "CW(270)", "Forward(10)", ""])
def test_action_parse_rejects_what_the_robot_cannot_do(text: str) -> None:
    with pytest.raises(ValueError):
        Action.parse(text)


def test_decision_with_an_unknown_source_is_invalid() -> None:
    with pytest.raises(ValidationError, match="source"):
        Decision(seq=1, stamp=1.0, action=Action.parse("Forward"), source="oracle")  # type: ignore[arg-type]
