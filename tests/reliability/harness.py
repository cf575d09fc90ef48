"""A whole stack for fault injection: a router we can restart, each service its own process.

Every service runs as ``iros service NAME`` (the code a container runs) against a config
written here from ``configs/offline.yaml`` plus the test's overrides. An observer session
records what a user would notice: decisions, base commands, executor states, and the
simulated base's own log (``camera.base_log``: moving/stopped/collision with wall times).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
import zenoh

from iros.shared.codec import DecodeError, decode, encode
from iros.shared.config import ZenohSettings
from iros.shared.keys import Keys
from iros.shared.messages import (
    Decision,
    Diagnostics,
    DiagnosticsRequest,
    ExecutorState,
    Goal,
    Message,
    TripRequest,
    TripState,
    VelocityCommand,
)
from iros.shared.runtime import open_router, open_session
from iros.shared.testing import free_port, spawn_service, stop_process

REPO = Path(__file__).resolve().parents[2]
SERVICES = ("camera", "perception", "reasoner", "matcher", "executor")
ROBOT = "relbot"


def deep_merge(base: dict[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def rss_mb(pid: int) -> float:
    """Resident set size of a live process, from /proc (MiB)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def wait_for(predicate: Callable[[], Any], timeout: float, what: str, step: float = 0.05) -> float:
    """Seconds until ``predicate()`` is truthy; AssertionError naming ``what`` otherwise."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if predicate():
            return time.monotonic() - start
        time.sleep(step)
    raise AssertionError(f"{what}: not within {timeout:g} s")


@dataclass
class Observed:
    """Messages seen by the observer, each with the wall time it arrived."""

    decisions: list[tuple[float, Decision]] = field(default_factory=list)
    commands: list[tuple[float, VelocityCommand]] = field(default_factory=list)
    states: list[tuple[float, ExecutorState]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def count(self, what: str, since: float = 0.0) -> int:
        with self.lock:
            return sum(1 for t, _ in getattr(self, what) if t >= since)

    def since(self, what: str, since: float) -> list[Any]:
        with self.lock:
            return [m for t, m in getattr(self, what) if t >= since]


class FaultStack:
    """Router + services + observer; kill, restart and read everything a test needs."""

    def __init__(
        self,
        tmp: Path,
        overrides: Mapping[str, Any] | None = None,
        *,
        services: Sequence[str] = SERVICES,
        service_endpoints: Mapping[str, str] | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        self.tmp = tmp
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.keys = Keys(ROBOT)
        self.base_log = tmp / "base.jsonl"
        doc = yaml.safe_load((REPO / "configs" / "offline.yaml").read_text())
        doc.pop("up", None)
        doc = deep_merge(
            doc,
            {
                "robot_id": ROBOT,
                "zenoh": {"connect": [self.endpoint], "mode": "client", "open_timeout_s": 30.0},
                "camera": {"base_log": str(self.base_log), "goal_room": "306"},
                "matcher": {"state_dir": str(tmp / "matcher-state")},
            },
        )
        self.doc = deep_merge(doc, overrides or {})
        self.config_path = tmp / "stack.yaml"
        self.config_path.write_text(yaml.safe_dump(self.doc))
        self.services = list(services)
        self.service_endpoints = dict(service_endpoints or {})
        self.env = {"HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", **(env or {})}
        self.router: zenoh.Session | None = None
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.starts: dict[str, int] = {}
        self.observed = Observed()
        self.session: zenoh.Session | None = None
        self._subs: list[Any] = []

    # -- router

    def start_router(self) -> None:
        self.router = open_router([self.endpoint])

    def stop_router(self) -> None:
        if self.router is not None:
            self.router.close()
            self.router = None

    # -- services

    def start(self, name: str) -> subprocess.Popen[bytes]:
        self.starts[name] = self.starts.get(name, 0) + 1
        env = dict(self.env)
        if name in self.service_endpoints:
            env["IROS__ZENOH__CONNECT"] = f"[{self.service_endpoints[name]}]"
        log = self.tmp / f"{name}.{self.starts[name]}.log"
        proc = spawn_service(name, self.config_path, log_path=log, env=env)
        self.procs[name] = proc
        return proc

    def kill(self, name: str) -> float:
        """SIGKILL ``name``; the wall time of the kill."""
        proc = self.procs[name]
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
        return time.time()

    def exited(self) -> dict[str, int]:
        return {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}

    def log_tail(self, chars: int = 1500) -> str:
        parts = []
        for path in sorted(self.tmp.glob("*.log")):
            parts.append(f"--- {path.name}\n{path.read_text(errors='replace')[-chars:]}")
        return "\n".join(parts)

    def pid(self, name: str) -> int:
        return self.procs[name].pid

    # -- observer

    def open_observer(self) -> None:
        settings = ZenohSettings(mode="client", connect=[self.endpoint], open_timeout_s=10.0)
        self.session = open_session(settings)
        watch: list[tuple[str, type[Message], str]] = [
            (self.keys.decision, Decision, "decisions"),
            (self.keys.base_cmd, VelocityCommand, "commands"),
            (self.keys.executor_state, ExecutorState, "states"),
        ]
        for key, kind, attr in watch:
            self._subs.append(self.session.declare_subscriber(key, self._recorder(kind, attr)))

    def _recorder(self, kind: type[Message], attr: str) -> Callable[[zenoh.Sample], None]:
        def record(sample: zenoh.Sample) -> None:
            try:
                message = decode(sample.payload.to_bytes(), kind)
            except DecodeError:
                return
            with self.observed.lock:
                getattr(self.observed, attr).append((time.time(), message))

        return record

    def alive(self) -> set[str]:
        assert self.session is not None
        replies = self.session.liveliness().get(self.keys.health_all, timeout=0.5)
        return {self.keys.service_of_health_key(str(r.ok.key_expr)) for r in replies if r.ok is not None}

    def wait_alive(self, names: Sequence[str], timeout: float = 90.0) -> float:
        def check() -> bool:
            dead = self.exited()
            if dead:
                raise AssertionError(f"services exited {dead}:\n{self.log_tail()}")
            return set(names) <= self.alive()

        return wait_for(check, timeout, f"services {list(names)} alive", step=0.2)

    def send_goal(self, room: str = "306") -> Goal:
        assert self.session is not None
        goal = Goal(
            id=f"rel-{int(time.time() * 1000)}",
            text=f"go to room {room}",
            destination_text=room,
            stamp=time.time(),
        )
        self.session.put(self.keys.goal, encode(goal))
        return goal

    def diagnostics(self, name: str, timeout: float = 3.0) -> Diagnostics:
        assert self.session is not None
        replies = self.session.get(
            self.keys.diag(name), payload=encode(DiagnosticsRequest()), timeout=timeout
        )
        for reply in replies:
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), Diagnostics)
        raise AssertionError(f"no diagnostics from {name}")

    # -- the base's own log

    def base_events(self) -> list[dict[str, Any]]:
        if not self.base_log.exists():
            return []
        lines = self.base_log.read_text().split("\n")[:-1]  # the last line may be partial
        return [json.loads(line) for line in lines if line.strip()]

    def motion(self, since: float = 0.0) -> list[dict[str, Any]]:
        return [
            e
            for e in self.base_events()
            if e["event"] in ("moving", "stopped", "collision") and e["t"] >= since
        ]

    def is_moving(self) -> bool:
        events = [e for e in self.base_events() if e["event"] in ("moving", "stopped", "start")]
        return bool(events) and events[-1]["event"] == "moving"

    def wait_moving(self, timeout: float) -> float:
        return wait_for(self.is_moving, timeout, "the base moving (base log)", step=0.05)

    def stopped_at(self, since: float) -> float | None:
        """Wall time the base stopped after ``since`` (None while it still moves)."""
        events = self.motion(since=since - 5.0)
        if events and events[-1]["event"] == "moving":
            return None
        after = [e for e in events if e["event"] in ("stopped", "collision") and e["t"] >= since - 5.0]
        return after[-1]["t"] if after else since  # stopped before ``since``: latency 0

    # -- lifecycle

    def close(self) -> dict[str, int]:
        for sub in self._subs:
            sub.undeclare()
        if self.session is not None:
            self.session.close()
        codes = {name: stop_process(proc) for name, proc in self.procs.items()}
        self.stop_router()
        return codes


@contextmanager
def fault_stack(tmp: Path, overrides: Mapping[str, Any] | None = None, **kwargs: Any) -> Iterator[FaultStack]:
    stack = FaultStack(tmp, overrides, **kwargs)
    try:
        stack.start_router()
        stack.open_observer()
        for name in stack.services:
            stack.start(name)
        yield stack
    finally:
        stack.close()


def trip_state(stack: FaultStack) -> TripState | None:
    """The matcher's answer on ``matcher/trip`` (None while nothing answers)."""
    assert stack.session is not None
    for reply in stack.session.get(stack.keys.trip, payload=encode(TripRequest()), timeout=2.0):
        if reply.ok is not None:
            return decode(reply.ok.payload.to_bytes(), TripState)
    return None


def send_goal_until_taken(stack: FaultStack, timeout: float = 30.0, room: str = "306") -> Goal:
    """Send the goal until the matcher reports it: a health token shows before a service's
    subscriptions have reached the router, and a goal put in that gap is lost."""
    goal = stack.send_goal(room)

    def taken() -> bool:
        state = trip_state(stack)
        if state is not None and state.goal == goal:
            return True
        stack.session.put(stack.keys.goal, encode(goal))  # type: ignore[union-attr]
        return False

    wait_for(taken, timeout, "the matcher taking the goal", step=0.5)
    return goal


def trip_underway(stack: FaultStack, timeout: float = 120.0) -> None:
    """Every service up, the goal sent, decisions flowing and the base moving (each bounded by
    ``timeout``: a loaded machine loads models slower)."""
    stack.wait_alive(stack.services, timeout=max(90.0, timeout))
    send_goal_until_taken(stack)
    wait_for(lambda: stack.observed.count("decisions") > 0, timeout, f"a first decision\n{stack.log_tail()}")
    stack.wait_moving(timeout)


# tiny's rooms at opposite ends: every leg crosses the junction (a turnover) and takes ~1 min.
GOAL_ROTATION = ("306", "301", "307", "304")


def keep_trip_going(stack: FaultStack, timeout: float = 120.0) -> None:
    """A trip under way, as an operator keeps one: once the last goal is reached (the matcher
    says ``arrived`` and the decisions stop), the next room of ``GOAL_ROTATION`` is sent.
    Tests that outlast one trip (five kills and restarts) need this; the tiny trip is ~1 min."""
    state = trip_state(stack)
    if state is not None and state.phase == "arrived":
        here = state.goal.destination_text if state.goal is not None else GOAL_ROTATION[-1]
        at = GOAL_ROTATION.index(here) if here in GOAL_ROTATION else -1
        room = GOAL_ROTATION[(at + 1) % len(GOAL_ROTATION)]
        since = time.time()
        send_goal_until_taken(stack, room=room)
        wait_for(lambda: stack.observed.count("decisions", since) > 0, timeout, f"a decision for room {room}")
    stack.wait_moving(timeout)


def env_without_zenoh() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if not k.startswith("IROS__")}
