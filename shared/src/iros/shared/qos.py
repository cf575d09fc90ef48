"""Quality of service per key (DESIGN.md §3's QoS column), in one place."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Qos:
    reliable: bool = True
    drop_when_congested: bool = False  # frames: never block the publisher
    express: bool = False  # base commands: no batching delay
    latest_wins: bool = False  # subscribers keep only the newest sample
    capacity: int = 256  # subscriber queue bound when not latest-wins


QOS_BY_SUFFIX: dict[str, Qos] = {
    "camera/frames": Qos(reliable=False, drop_when_congested=True, latest_wins=True),
    "sim/labels": Qos(reliable=False, drop_when_congested=True, capacity=8),
    "perception/gate": Qos(reliable=False, drop_when_congested=True, latest_wins=True),
    "perception/scene": Qos(capacity=64),
    "perception/mask": Qos(reliable=False, drop_when_congested=True, latest_wins=True),
    "mission/goal": Qos(capacity=16),
    "decision": Qos(capacity=64),
    "executor/state": Qos(capacity=64),
    # every command counts (each drives the base until the next): 3 s of them at 20 Hz, for a base
    # loop that is busy (the simulator renders frames in the same loop)
    "base/cmd": Qos(express=True, capacity=64),
    "base/range": Qos(reliable=False, drop_when_congested=True, latest_wins=True),
}

DEFAULT_QOS = Qos()


def qos_for(key: str) -> Qos:
    """The QoS of a full key ``iros/{robot}/…``, by its suffix."""
    parts = key.split("/", 2)
    suffix = parts[2] if len(parts) == 3 else key
    return QOS_BY_SUFFIX.get(suffix, DEFAULT_QOS)
