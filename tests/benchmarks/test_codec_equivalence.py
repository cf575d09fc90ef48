"""The codec's direct field walk packs the same bytes as packing ``model_dump()`` did."""

from __future__ import annotations

import msgpack
import pytest

from iros.shared.codec import _default, decode, encode
from iros.shared.messages import SCHEMA_VERSION, Message

from ..shared.samples import all_messages

pytestmark = pytest.mark.unit


def _via_model_dump(message: Message) -> bytes:
    body = message.model_dump(mode="python")
    envelope = {"v": SCHEMA_VERSION, "k": message.KIND, "d": body}
    return msgpack.packb(envelope, use_bin_type=True, default=_default)


@pytest.mark.parametrize("message", all_messages(), ids=lambda m: type(m).__name__)
def test_encode_is_byte_identical_to_model_dump(message: Message) -> None:
    assert encode(message) == _via_model_dump(message)
    assert decode(encode(message), type(message)) == message


@pytest.mark.parametrize("message", all_messages(), ids=lambda m: type(m).__name__)
def test_a_decoded_message_re_encodes_to_the_same_bytes(message: Message) -> None:
    payload = encode(message)
    assert encode(decode(payload, type(message))) == payload
