"""msgpack codec for the messages: a versioned envelope, never pickle.

Wire format: a msgpack map ``{"v": SCHEMA_VERSION, "k": KIND, "d": {fields}}``. Bytes
(JPEG images, typed arrays) travel as msgpack ``bin``. Decoding checks, in order, size,
msgpack, envelope, version, kind and model validation; each failure raises
:class:`DecodeError` whose ``reason`` is the reject kind that services count.
"""

from __future__ import annotations

import threading
from typing import Literal, TypeVar

import msgpack
from pydantic import BaseModel, ValidationError

from iros.shared.messages import SCHEMA_VERSION, Message

M = TypeVar("M", bound=Message)

DEFAULT_MAX_PAYLOAD_BYTES = 16 * 1024 * 1024

RejectReason = Literal["oversized", "not_msgpack", "bad_envelope", "wrong_version", "wrong_kind", "invalid"]


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected type."""

    def __init__(self, reason: RejectReason, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason: RejectReason = reason
        self.detail = detail


def encode(message: Message) -> bytes:
    """Encode a message into its msgpack envelope.

    The packer walks the frozen models' field values directly (``__dict__``, in field order,
    nested models through :func:`_default`): the same bytes as packing ``model_dump()``, without
    building an intermediate dict tree first. The messages declare no custom serialisers, so
    the two agree (tests/benchmarks/test_codec_equivalence.py checks every message type);
    bytes fields (JPEG images) are packed straight from the model.
    """
    return _packer().pack({"v": SCHEMA_VERSION, "k": message.KIND, "d": message.__dict__})


_local = threading.local()


def _packer() -> msgpack.Packer:
    # One Packer per thread, reused: packb() builds a Packer (and its 1 MiB buffer) per call,
    # which costs more than the packing for small messages. A Packer is not thread-safe, and
    # encode runs on service threads and on Zenoh's callback threads (replies), hence per thread.
    packer = getattr(_local, "packer", None)
    if packer is None:
        packer = _local.packer = msgpack.Packer(use_bin_type=True, default=_default, autoreset=True)
    return packer


def _default(value: object) -> object:
    # Nested models pack as maps of their fields; enums are str subclasses and pack as str;
    # anything else here is a programming error.
    if isinstance(value, BaseModel):
        return value.__dict__
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    raise TypeError(f"cannot encode {type(value).__name__} on the wire")


def decode(
    payload: bytes | bytearray | memoryview,
    expected: type[M],
    *,
    max_bytes: int = DEFAULT_MAX_PAYLOAD_BYTES,
) -> M:
    """Decode and validate ``payload`` as an ``expected`` message, or raise DecodeError."""
    size = len(payload)
    if size > max_bytes:
        raise DecodeError("oversized", f"{size} bytes > cap {max_bytes} (bus.max_payload_bytes)")
    try:
        envelope = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True, max_bin_len=max_bytes)
    except Exception as exc:  # msgpack raises several unrelated types for bad input
        raise DecodeError("not_msgpack", f"{type(exc).__name__}: {exc}") from None
    if not isinstance(envelope, dict) or not {"v", "k", "d"} <= envelope.keys():
        raise DecodeError("bad_envelope", "expected a map with keys v, k, d")
    version = envelope["v"]
    if version != SCHEMA_VERSION:
        raise DecodeError("wrong_version", f"schema version {version!r}, this build speaks {SCHEMA_VERSION}")
    if envelope["k"] != expected.KIND:
        raise DecodeError("wrong_kind", f"got {envelope['k']!r}, expected {expected.KIND!r}")
    body = envelope["d"]
    if not isinstance(body, dict):
        raise DecodeError("bad_envelope", "d is not a map")
    try:
        return expected.model_validate(body)
    except ValidationError as exc:
        raise DecodeError("invalid", _first_error(exc)) from None
    except RecursionError:
        raise DecodeError("invalid", "nesting too deep") from None


def _first_error(exc: ValidationError) -> str:
    errors = exc.errors(include_url=False)
    first = errors[0]
    where = ".".join(str(p) for p in first["loc"]) or "<root>"
    more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{where}: {first['msg']}{more}"
