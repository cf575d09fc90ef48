"""The codec's per-thread Packer: the same bytes as packb, on every thread, after errors too."""

from __future__ import annotations

import threading

import msgpack
import pytest

from iros.shared.codec import _default, decode, encode
from iros.shared.messages import SCHEMA_VERSION, Message
from tests.shared.samples import all_messages

pytestmark = pytest.mark.unit


def _packb(message: Message) -> bytes:
    envelope = {"v": SCHEMA_VERSION, "k": message.KIND, "d": message.__dict__}
    return msgpack.packb(envelope, use_bin_type=True, default=_default)


def test_encode_matches_packb_for_every_message() -> None:
    for message in all_messages():
        assert encode(message) == _packb(message)
        assert encode(message) == _packb(message)  # the reused buffer starts empty each time


def test_a_failed_encode_leaves_the_packer_clean() -> None:
    message = all_messages()[0]
    bad = message.model_construct(**{**message.__dict__, next(iter(message.__dict__)): object()})
    with pytest.raises(TypeError):
        encode(bad)
    assert encode(message) == _packb(message)


def test_concurrent_encodes_do_not_mix() -> None:
    messages = all_messages()
    expected = [_packb(m) for m in messages]
    failures: list[str] = []

    def work() -> None:
        for _ in range(200):
            for message, want in zip(messages, expected, strict=True):
                got = encode(message)
                if got != want:
                    failures.append(type(message).__name__)
                decode(got, type(message))

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures
