"""The camera-source service: publishes FrameSets on ``camera/frames``.

- ``sim``: the simulator in closed loop: velocity commands on ``base/cmd`` drive the
  kinematic base, frames and ultrasonic ranges (``base/range``) come from its pose; the
  base's own motion events go to a JSON-lines log (``camera.base_log``). The simulator is
  the iros-sim distribution, imported for this source only (the robot's image has none).
- ``replay``: an exported dataset folder, an MCAP log or one video per camera, at the
  recorded rate or ``camera.replay_rate_hz``; the service exits 0 at the end.
- ``live``: OpenCV cameras; a camera with no new frame for ``camera.stall_timeout_s``
  is left out of the FrameSets and the service's health says which one stalled.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
from pathlib import Path
from typing import IO, TYPE_CHECKING

from iros.camera.frames import frame_set_from_captures
from iros.camera.sources import (
    DatasetSource,
    LiveSource,
    McapFrameSource,
    Source,
    SourceError,
    VideoSource,
)
from iros.camera.world_setup import SetupError, SimulatorMissing, require_simulator, world_from
from iros.shared.cli import service_cli
from iros.shared.config import CameraSettings, Config
from iros.shared.messages import FrameSet, RangeReading, SimLabels, VelocityCommand, without_labels
from iros.shared.runtime import Node, Publisher, Received, run_service

if TYPE_CHECKING:  # the simulator (iros-sim) is imported only for camera.source: sim
    from iros.camera.sim.world import BaseEvent, SimWorld

log = logging.getLogger("iros.camera")

EXIT_BAD_INPUT = 2


def open_source(settings: CameraSettings) -> Source:
    """The replay or live source the settings name (raises SourceError)."""
    if settings.source == "live":
        return LiveSource(dict(settings.devices), settings.width, settings.height)
    if settings.dataset is not None:
        path = Path(settings.dataset)
        if path.suffix.lower() == ".mcap":
            return McapFrameSource(path, settings.replay_loop)
        return DatasetSource(path, settings.replay_loop)
    return VideoSource(dict(settings.videos), settings.replay_loop)


def main(config: Config) -> int:
    settings = config.camera
    if settings.source == "sim":
        return main_sim(config)
    try:
        source = open_source(settings)
    except SourceError as exc:
        print(f"iros camera: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    failures: list[str] = []

    def body(node: Node) -> None:
        try:
            run_source(node, settings, source)
        except SourceError as exc:  # e.g. a dataset image missing half way: say which, exit 2
            node.log.error("%s", exc)
            failures.append(str(exc))

    try:
        code = run_service("camera", config, body)
    finally:
        source.close()
    return EXIT_BAD_INPUT if failures else code


cli = service_cli("camera")


# --------------------------------------------------------------------------- sim


def main_sim(config: Config) -> int:
    settings = config.camera
    try:
        require_simulator()  # the robot's image has no simulator: one line naming camera.source
    except SimulatorMissing as exc:
        print(f"iros camera: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from iros.camera.sim.building import BuildingError, UnknownRoomError
    from iros.camera.sim.graph import UnreachableGoalError
    from iros.camera.sim.truth import PoseOutsideError

    try:
        world = world_from(settings)
    except (BuildingError, SetupError, UnreachableGoalError, PoseOutsideError) as exc:
        print(f"iros camera: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except UnknownRoomError as exc:
        print(f"iros camera: camera.goal_room: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return run_service("camera", config, lambda node: run_sim(node, settings, world))


class BaseLog:
    """JSON lines: one record per base event (and per frame, with ground truth when a goal is set)."""

    def __init__(self, path: Path | None) -> None:
        self._file: IO[str] | None = None
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("a", buffering=1)

    def write(self, record: dict[str, object]) -> None:
        if self._file is not None:
            self._file.write(json.dumps(record, sort_keys=True) + "\n")

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def event_record(event: BaseEvent) -> dict[str, object]:
    return {
        "t": round(event.time, 4),
        "event": event.kind,
        "reason": event.reason,
        "x": round(event.pose.x, 4),
        "y": round(event.pose.y, 4),
        "yaw_deg": round(math.degrees(event.pose.yaw), 2),
    }


def run_sim(node: Node, settings: CameraSettings, world: SimWorld) -> None:
    keys = node.keys
    commands = node.subscribe(keys.base_cmd, VelocityCommand)
    frames = FramePublisher(node)
    ranges = node.publisher(keys.base_range, RangeReading)
    base_log = BaseLog(settings.base_log)
    frame_period, range_period = 1.0 / settings.rate_hz, 1.0 / settings.range_hz
    world.time = time.time()
    assert world.pose is not None
    base_log.write(
        {
            "t": round(world.time, 4),
            "event": "start",
            "building": world.building.name,
            "goal_room": settings.goal_room,
            "x": world.pose.x,
            "y": world.pose.y,
            "yaw_deg": math.degrees(world.pose.yaw),
        }
    )
    node.log.info("simulating %s from %s", world.building.name, world.pose)
    next_frame = next_range = time.monotonic()
    seq = 0

    def advance(now: float) -> None:
        for event in world.advance(max(0.0, now - world.time), now):
            node.counters[f"base_{event.kind}"] += 1
            base_log.write(event_record(event))
            if event.kind == "collision":
                node.log.warning("base hit a wall at (%.2f, %.2f)", event.pose.x, event.pose.y)

    try:
        while node.running:
            timeout = max(0.0, min(next_frame, next_range) - time.monotonic())
            event = node.next_event(timeout)
            now = time.time()
            if isinstance(event, Received) and event.inbox is commands:
                # A real base's controller takes a command when it arrives, not when this loop
                # (busy rendering) gets to it: replay the motion up to the command's arrival.
                arrived = max(world.time, now - max(0.0, time.monotonic() - event.received_at))
                advance(arrived)  # integrate the old command up to the new one's arrival
                cmd: VelocityCommand = event.message
                if cmd.expired(arrived) and not cmd.is_stop():
                    node.counters["commands_stale"] += 1
                else:
                    # TTL runs from arrival: staleness is measured at the consumer
                    world.apply(cmd.model_copy(update={"stamp": arrived}))
                    node.counters["commands"] += 1
            mono = time.monotonic()
            if mono >= next_range:
                advance(now)
                ranges.put(world.ranges(now))
                next_range = max(next_range + range_period, mono - range_period)
            if mono >= next_frame:
                advance(now)
                frames.put(world.frame_set(seq, now, settings.jpeg_quality))
                node.counters["frame_sets"] += 1
                if settings.goal_room is not None:
                    base_log.write(_frame_record(world, settings.goal_room, seq, now))
                seq += 1
                next_frame = max(next_frame + frame_period, mono - frame_period)
    finally:
        base_log.close()


def _frame_record(world: SimWorld, goal_room: str, seq: int, now: float) -> dict[str, object]:
    from iros.camera.sim.graph import UnreachableGoalError
    from iros.camera.sim.truth import PoseOutsideError, label

    assert world.pose is not None
    record: dict[str, object] = {
        "t": round(now, 4),
        "event": "frame",
        "seq": seq,
        "x": round(world.pose.x, 4),
        "y": round(world.pose.y, 4),
        "yaw_deg": round(math.degrees(world.pose.yaw), 2),
        "travelled_m": round(world.travelled_m, 3),
    }
    try:
        truth = label(world.building, world.pose, goal_room)
    except (PoseOutsideError, UnreachableGoalError) as exc:
        record["truth_error"] = str(exc)
        return record
    record.update(
        action=str(truth.action), turnover=truth.turnover, distance_to_goal=round(truth.distance_to_goal, 3)
    )
    return record


# --------------------------------------------------------------------------- replay / live


def run_source(node: Node, settings: CameraSettings, source: Source) -> None:
    frames = FramePublisher(node)
    rate = settings.rate_hz
    if settings.source == "replay":
        rate = settings.replay_rate_hz or source.recorded_rate_hz or settings.rate_hz
    period = 1.0 / rate
    name = "live" if settings.source == "live" else f"replay:{_source_name(settings)}"[:64]
    node.log.info("publishing %s at %.3g Hz", name, rate)
    next_frame = time.monotonic()
    seq = 0
    while node.running:
        # wake at least every 0.1 s so a stalled camera is noticed well within the timeout
        node.next_event(max(0.0, min(0.1, next_frame - time.monotonic())))
        mono = time.monotonic()
        stalled = source.stalled(mono, settings.stall_timeout_s)
        health = (
            f"unhealthy: camera {', '.join(stalled)} stalled (no frame for {settings.stall_timeout_s:g} s)"
            if stalled
            else "ok"
        )
        if health != node.health:
            (node.log.warning if stalled else node.log.info)("health: %s", health)
            node.health = health
        if mono < next_frame:
            continue
        next_frame = max(next_frame + period, mono - period)
        captures = source.read()
        if captures is None:
            node.log.info("replay finished after %d frame sets", seq)
            return
        for cam in stalled:
            captures.captures.pop(cam, None)
        frame_set = frame_set_from_captures(captures, seq, time.time(), settings, name)
        if frame_set is None:
            continue
        frames.put(frame_set)
        node.counters["frame_sets"] += 1
        seq += 1


class FramePublisher:
    """Frames on ``camera/frames`` without ground truth; label images on the sim-only key."""

    def __init__(self, node: Node) -> None:
        self.frames: Publisher[FrameSet] = node.publisher(node.keys.frames, FrameSet)
        self.labels: Publisher[SimLabels] = node.publisher(node.keys.sim_labels, SimLabels)

    def put(self, frame_set: FrameSet) -> None:
        labels = SimLabels.of(frame_set)
        if labels is not None:
            self.labels.put(labels)  # first, so perception holds them when the frames arrive
        self.frames.put(without_labels(frame_set))


def _source_name(settings: CameraSettings) -> str:
    if settings.dataset is not None:
        return Path(settings.dataset).name
    return ",".join(sorted(settings.videos))
