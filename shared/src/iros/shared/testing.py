"""Test and harness helpers: an in-process router on a free port, configs, child processes.

Zenoh's runtime is not fork-safe: children are started with ``subprocess`` (a fresh
interpreter), never ``fork``.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
import zenoh

from iros.shared.config import Config, load_config
from iros.shared.keys import Keys
from iros.shared.runtime import open_router, open_session


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@dataclass
class Router:
    """An in-process Zenoh router on loopback, with helpers to make configs for it."""

    endpoint: str
    session: zenoh.Session
    robot_id: str = "testbot"

    def config(self, **overrides: Any) -> Config:
        base = {
            "robot_id": self.robot_id,
            "zenoh.connect": [self.endpoint],
            "zenoh.open_timeout_s": 10.0,
            "log.format": "text",
        }
        base.update(overrides)
        return load_config(env={}, overrides=base)

    def write_config(self, path: Path, data: Mapping[str, Any] | None = None) -> Path:
        """A deployment YAML pointing at this router (plus ``data`` sections)."""
        doc: dict[str, Any] = {
            "robot_id": self.robot_id,
            "zenoh": {"connect": [self.endpoint], "open_timeout_s": 10.0},
            "log": {"format": "text"},
        }
        for key, value in (data or {}).items():
            if isinstance(value, dict) and isinstance(doc.get(key), dict):
                doc[key] = {**doc[key], **value}
            else:
                doc[key] = value
        path.write_text(yaml.safe_dump(doc))
        return path

    @property
    def keys(self) -> Keys:
        return Keys(self.robot_id)

    def client(self) -> zenoh.Session:
        return open_session(self.config().zenoh)

    def alive(self, timeout: float = 0.5) -> set[str]:
        replies = self.session.liveliness().get(self.keys.health_all, timeout=timeout)
        return {self.keys.service_of_health_key(str(r.ok.key_expr)) for r in replies if r.ok is not None}

    def wait_alive(self, service: str, timeout: float = 15.0) -> float:
        """Seconds until ``service``'s token appears; raises TimeoutError."""
        return _wait(lambda: service in self.alive(), timeout, f"{service} never came alive")

    def wait_gone(self, service: str, timeout: float = 5.0) -> float:
        """Seconds until ``service``'s token disappears; raises TimeoutError."""
        return _wait(lambda: service not in self.alive(0.3), timeout, f"{service} token still present")


def _wait(predicate: Callable[[], bool], timeout: float, message: str) -> float:
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(0.05)
    raise TimeoutError(f"{message} after {timeout:g} s")


@contextmanager
def running_router(robot_id: str = "testbot", *, extra: dict[str, Any] | None = None) -> Iterator[Router]:
    """A router on a free loopback port; ``extra``: more Zenoh config (e.g. security)."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = open_router([endpoint], extra=extra)
    try:
        yield Router(endpoint, session, robot_id)
    finally:
        session.close()


def spawn(
    args: Sequence[str],
    *,
    config_path: Path | None = None,
    env: Mapping[str, str] | None = None,
    log_path: Path | None = None,
) -> subprocess.Popen[bytes]:
    """Start ``python -m …`` style children in a fresh interpreter (never fork)."""
    full_env = dict(os.environ)
    full_env.setdefault("HF_HUB_OFFLINE", "1")
    if config_path is not None:
        full_env["IROS_CONFIG"] = str(config_path)
    full_env.update(env or {})
    out = open(log_path, "wb") if log_path is not None else subprocess.DEVNULL  # noqa: SIM115
    return subprocess.Popen([sys.executable, *args], env=full_env, stdout=out, stderr=subprocess.STDOUT)


def spawn_service(
    name: str, config_path: Path, *, log_path: Path | None = None, env: Mapping[str, str] | None = None
) -> subprocess.Popen[bytes]:
    """Run ``iros service NAME`` as its own process, as a container would."""
    return spawn(
        ["-m", "iros.shared.cli", "service", name], config_path=config_path, log_path=log_path, env=env
    )


def stop_process(proc: subprocess.Popen[bytes], timeout: float = 30.0) -> int:
    """SIGTERM, wait, SIGKILL if needed; returns the exit code. The wait ends when the process
    does: 30 s is for a loaded machine, where a service that logged 'stopped' took more than
    5 s to leave the interpreter (a fresh-clone `make test` beside a 2-worker eval)."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode
