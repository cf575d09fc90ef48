"""Helpers for the camera tests: small rigs, a bus listener."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

from iros.camera.sim.world import CameraRig


@pytest.fixture
def small_rig() -> CameraRig:
    return CameraRig.default(160, 120)


class Listener:
    """Collects raw payloads on a key expression from a real Zenoh session."""

    def __init__(self, session, key: str) -> None:
        self.samples: list[tuple[str, bytes]] = []
        self._lock = threading.Lock()
        self._sub = session.declare_subscriber(key, self._on)

    def _on(self, sample) -> None:
        with self._lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def snapshot(self) -> list[tuple[str, bytes]]:
        with self._lock:
            return list(self.samples)

    def wait_for(self, predicate: Callable[[list[tuple[str, bytes]]], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self.snapshot()):
                return True
            time.sleep(0.05)
        return predicate(self.snapshot())

    def close(self) -> None:
        self._sub.undeclare()
