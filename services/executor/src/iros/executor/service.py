"""The executor service: Zenoh in, the control loop at ``control_hz``, base commands out.

In: ``decision`` (Decision), ``camera/frames`` (front camera only, analysed at
``vp.analysis_hz``), ``base/range`` (RangeReading), ``perception/gate`` (the perception
heartbeat), ``executor/reset`` (OperatorReset), liveliness tokens ``health/*``.
Out: ``base/cmd`` (VelocityCommand with ``cmd_ttl_s``, every control period) through the
configured driver, ``executor/state`` (ExecutorState, on change and at ``state_hz``).
Rejected inputs are counted in ``node.counters`` as ``reject.<kind>``, readable on
``diag/executor``.
"""

from __future__ import annotations

import threading
import time

import zenoh

from iros.executor.core import ExecutorCore
from iros.executor.drivers import BaseDriver
from iros.executor.drivers.ros2_twist import Ros2TwistDriver
from iros.executor.drivers.serial_motor import SerialMotorDriver
from iros.executor.drivers.sim_bus import BusBaseDriver
from iros.shared.cli import service_cli
from iros.shared.config import Config
from iros.shared.messages import (
    Decision,
    ExecutorState,
    FrameSet,
    GateScore,
    OperatorReset,
    RangeReading,
    VelocityCommand,
)
from iros.shared.runtime import Node, Publisher, Received, run_service

SERVICE = "executor"


class LivenessTracker:
    """Which services hold a liveliness token; fed by a Zenoh callback that only records."""

    def __init__(self, node: Node) -> None:
        self._keys = node.keys
        self._lock = threading.Lock()
        self._alive: set[str] = set()
        self.changed = True
        self._sub = node.session.liveliness().declare_subscriber(
            node.keys.health_all, self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            name = self._keys.service_of_health_key(str(sample.key_expr))
        except ValueError:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._alive.add(name)
            else:
                self._alive.discard(name)
            self.changed = True

    def snapshot(self) -> frozenset[str]:
        with self._lock:
            self.changed = False
            return frozenset(self._alive)

    def close(self) -> None:
        self._sub.undeclare()


def make_driver(node: Node, commands_pub: Publisher[VelocityCommand]) -> tuple[BaseDriver, bool]:
    """The configured driver, and whether base/cmd must be mirrored on the bus as well."""
    s = node.config.executor
    if s.driver == "serial":
        return SerialMotorDriver(s.serial_url, baudrate=s.serial_baud, max_unacked=s.serial_max_unacked), True
    if s.driver == "ros2":
        return Ros2TwistDriver(
            node.session, s.ros2_key, attachment=s.ros2_attachment, robot_id=node.config.robot_id
        ), True
    return BusBaseDriver(commands_pub), False


def run(node: Node) -> None:
    s = node.config.executor
    core = ExecutorCore(s)
    keys = node.keys
    decisions = node.subscribe(keys.decision, Decision)
    frames = node.subscribe(keys.frames, FrameSet)
    ranges = node.subscribe(keys.base_range, RangeReading)
    # Perception's heartbeat is its gate score, published for every frame set it processes;
    # scenes come on key frames only, which a robot standing still may not see for a while.
    gates = node.subscribe(keys.gate, GateScore)
    resets = node.subscribe(keys.executor_reset, OperatorReset)
    estops = node.subscribe(keys.executor_estop, OperatorReset)  # `iros estop`: who pressed it
    commands = node.publisher(keys.base_cmd, VelocityCommand)
    states = node.publisher(keys.executor_state, ExecutorState)
    liveness = LivenessTracker(node)
    driver, mirror = make_driver(node, commands)
    mirror = mirror and s.mirror_to_bus
    node.log.info(
        "executor: driver %s, %g Hz, actions %s, states %s",
        driver.name,
        s.control_hz,
        sorted(core.controller.registry.behaviours),
        core.controller.registry.states(),
    )
    period = 1.0 / s.control_hz
    state_period = 1.0 / s.state_hz
    next_tick = time.monotonic()
    last_state_pub = -1e9
    last_published: tuple[object, ...] | None = None
    driver_was_healthy = True
    last_mode: tuple[str, bool, str] | None = None
    try:
        while node.running:
            event = node.next_event(timeout=max(0.0, next_tick - time.monotonic()))
            if isinstance(event, Received):
                now = time.monotonic()  # freshness is in-process: a wall-clock step must not age inputs
                if event.inbox is decisions:
                    core.offer_decision(event.message)
                elif event.inbox is frames:
                    # the frames' age from their wall stamp (the wire's clock), turned into the
                    # monotonic clock at once; the controller caps it (executor.frame_age_max_s)
                    age = max(0.0, time.time() - event.message.stamp)
                    core.offer_frames(event.message, now, age_s=age)
                elif event.inbox is ranges:
                    core.offer_range(event.message)
                elif event.inbox is gates:
                    core.offer_scene()
                elif event.inbox is resets:
                    node.log.warning("operator reset from %s", event.message.operator)
                    core.request_reset()
                elif event.inbox is estops:
                    node.log.warning("operator e-stop from %s", event.message.operator)
                    node.counters["operator_estop"] += 1
                    core.request_estop()
            if time.monotonic() < next_tick:
                continue
            next_tick += period
            if next_tick < time.monotonic():  # fell behind (a long step): do not burst to catch up
                next_tick = time.monotonic() + period
            if liveness.changed:
                core.set_alive(liveness.snapshot())
            now = time.monotonic()
            result = core.step(now)
            for kind in [*core.rejected, *result.rejected]:
                node.counters[f"reject.{kind}"] += 1
            for kind in result.events:
                node.counters[kind] += 1  # protective_stop, recovery, blocked_hold
                node.log.warning("%s: %s", kind, result.status.reason)
            core.rejected.clear()
            node.counters["steps"] += 1
            node.counters["decisions_accepted"] += len(result.accepted)
            wall = time.time()  # wall time only on the wire (the base measures the TTL at arrival)
            command = result.command.model_copy(update={"stamp": wall})
            try:
                driver.send(command)
            except (OSError, ValueError) as exc:
                node.counters["driver_errors"] += 1
                node.log.error("driver %s failed: %s", driver.name, exc)
            if mirror:
                commands.put(command)
            if driver.healthy != driver_was_healthy:
                driver_was_healthy = driver.healthy
                node.health = "ok" if driver_was_healthy else f"driver {driver.name} unhealthy"
                node.log.warning("driver %s healthy=%s", driver.name, driver_was_healthy)
            status = result.status.model_copy(update={"stamp": wall})
            mode = (status.state, status.estop, result.safety)
            if mode != last_mode:
                node.log.info("state %s, safety %s: %s", status.state, result.safety, status.reason)
                last_mode = mode
            # Forward's reason changes every step (distance): publish on real changes and at state_hz.
            signature = (status.state, status.action, status.decision_seq, status.estop, result.safety)
            if signature != last_published or now - last_state_pub >= state_period:  # monotonic
                states.put(status)
                last_published, last_state_pub = signature, now
    finally:
        # Leave the base stopped whatever ended the loop.
        try:
            stop = VelocityCommand(seq=core.state.cmd_seq, stamp=time.time(), ttl_s=s.cmd_ttl_s)
            driver.send(stop)
            if mirror:
                commands.put(stop)
        except Exception as exc:  # the session may already be going away
            node.log.warning("final stop not sent: %s", exc)
        driver.close()
        liveness.close()


def main(config: Config) -> int:
    return run_service(SERVICE, config, run)


cli = service_cli(SERVICE)
