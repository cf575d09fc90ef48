"""The perception service: frames in, gate scores and scene descriptions out (DESIGN.md §3).

    keys.frames (FrameSet, latest wins) ──▶ Perception ──▶ keys.gate  (GateScore, every frame set)
    keys.goal   (Goal)                                 └─▶ keys.scene (SceneDescription, key frames)
    keys.trip   (query the matcher: TripState)  the table's Goal Description, for arrival

Arrival (paper §4.2.1) compares the image with the table's Goal Description ("a door with
the sign 306"), not with the instruction ("go to room 306"): after each goal the service
asks the matcher's trip queryable, once a second, until the trip's table is there.

A thin shell over :class:`iros.perception.pipeline.Perception`: models load before the node
opens (a missing one exits 2 with the fix in one line), then one loop handles events.
Degraded input is counted in ``node.counters`` (``problem:<code>``, ``skipped:<reason>``)
and served with the diagnostics; it never stops the loop.
"""

from __future__ import annotations

import collections
import logging
import sys
import threading
import time
from typing import Any

import numpy as np

from iros.perception.loading import ModelNotFound, build_perception
from iros.perception.pipeline import Perception
from iros.shared.cli import service_cli
from iros.shared.config import Config
from iros.shared.config.perception import PerceptionSettings
from iros.shared.labelmap import encode_label_map
from iros.shared.messages import (
    CameraName,
    ExecutorState,
    FrameSet,
    GateScore,
    Goal,
    Pose2D,
    SceneDescription,
    SegmentationMask,
    SimLabels,
    TripRequest,
    TripState,
)
from iros.shared.runtime import Node, Received, ReplyReceived, run_service

SERVICE = "perception"
TRIP_POLL_S = 1.0  # how often to ask the matcher for the trip's table until it has one


def goal_description(goal_id: str | None, trip: TripState | None) -> str | None:
    """The Goal Description arrival compares with: the current trip's table's, or None."""
    if goal_id is None or trip is None or trip.goal is None or trip.table is None:
        return None
    if trip.goal.id != goal_id or trip.table.goal_id != goal_id:
        return None  # the matcher is on another trip (or has not seen this goal yet)
    return trip.table.goal_description


class LabelStore:
    """The latest simulator label images by seq (``sim/labels``), for the frame set of that seq.

    Kept by seq rather than in an inbox: frames are latest-wins, so the labels of the frame set
    being processed must still be there however many newer ones arrived meanwhile.
    """

    def __init__(self, node: Node, keep: int = 16) -> None:
        self._node, self._keep = node, keep
        self._lock = threading.Condition()
        self._by_seq: collections.OrderedDict[int, SimLabels] = collections.OrderedDict()
        self._sub = node.session.declare_subscriber(node.keys.sim_labels, self._on_sample)

    def _on_sample(self, sample: Any) -> None:  # Zenoh's thread: decode and store only
        key = str(sample.key_expr)
        message = self._node._decode(key, sample.payload.to_bytes(), SimLabels)
        if message is None:
            return
        with self._lock:
            self._by_seq[message.seq] = message
            while len(self._by_seq) > self._keep:
                self._by_seq.popitem(last=False)
            self._lock.notify_all()

    def attach(self, frames: FrameSet, wait_s: float = 0.5) -> FrameSet:
        """The frame set with its labels; the camera puts them first, but the two keys reach
        two subscribers, so they may come just after the frames: wait up to ``wait_s``."""
        with self._lock:
            self._lock.wait_for(lambda: frames.seq in self._by_seq, timeout=wait_s)
            found = self._by_seq.pop(frames.seq, None)
        return frames if found is None else found.attach(frames)

    def close(self) -> None:
        self._sub.undeclare()


def publishes_mask(settings: PerceptionSettings) -> bool:
    """perception.publish_mask, except with sim_labels: those masks are simulator ground truth."""
    return settings.publish_mask and settings.segmentation != "sim_labels"


def mask_message(
    scene: SceneDescription, masks: dict[CameraName, np.ndarray], settings: PerceptionSettings
) -> SegmentationMask:
    """A key frame's per-pixel masks as PNG label maps at 1/perception.mask_scale."""
    return SegmentationMask(
        seq=scene.seq,
        stamp=scene.stamp,
        backend=settings.segmentation,
        masks={cam: encode_label_map(mask, settings.mask_scale) for cam, mask in masks.items()},
    )


def serve(node: Node, perception: Perception) -> None:
    frames = node.subscribe(node.keys.frames, FrameSet)  # latest wins: a slow step sees the newest
    goals = node.subscribe(node.keys.goal, Goal)
    # The executor's odometry, for the key-frame refresh by distance (kfc_max_distance_m).
    states = node.subscribe(node.keys.executor_state, ExecutorState, latest_wins=True)
    pose: Pose2D | None = None
    gate_pub = node.publisher(node.keys.gate, GateScore)
    scene_pub = node.publisher(node.keys.scene, SceneDescription)
    settings = node.config.perception
    mask_pub = node.publisher(node.keys.mask, SegmentationMask) if publishes_mask(settings) else None
    # Simulator label images travel on their own key; only the sim_labels backend reads them,
    # attached here to the frame set of the same seq (never published on).
    labels = LabelStore(node) if perception.settings.segmentation == "sim_labels" else None
    goal_id: str | None = None
    goal_text: str | None = None  # the table's Goal Description, once the matcher has the table
    asking, next_ask = False, 0.0
    while node.running:
        now = time.monotonic()
        if goal_id is not None and goal_text is None and not asking and now >= next_ask:
            node.request_async(node.keys.trip, TripRequest(), TripState, timeout=TRIP_POLL_S, tag="trip")
            asking, next_ask = True, now + TRIP_POLL_S
        event = node.next_event(timeout=0.2)
        if isinstance(event, ReplyReceived) and event.tag == "trip":
            asking = False
            goal_text = goal_description(goal_id, event.reply)
            if goal_text is not None:
                node.log.info("goal %s: arrival compares with the Goal Description %r", goal_id, goal_text)
            continue
        if not isinstance(event, Received):
            continue
        if event.inbox is goals:
            goal: Goal = event.message
            goal_id, goal_text, next_ask = goal.id, None, 0.0
            perception.reset()  # a new trip: its first frame set is key, so the matcher can decide
            node.counters["goals"] += 1
            node.log.info("goal %s: %r", goal.id, goal.text)
            continue
        if event.inbox is states:
            pose = event.message.pose
            continue
        if event.inbox is not frames:
            continue
        node.counters["frames"] += 1
        frame_set: FrameSet = event.message
        if labels is not None:
            frame_set = labels.attach(frame_set)
        try:
            result = perception.process(frame_set, goal_text, on_gate=gate_pub.put, pose=pose)
        except Exception:  # a bug on one frame set must not take the robot's eyes away
            node.counters["problem:internal_error"] += 1
            if node.counters["problem:internal_error"] == 1:
                node.log.exception("frame set %d failed; keeping the last key frame", event.message.seq)
            continue
        for problem in result.problems:
            node.counters[f"problem:{problem}"] += 1
        if result.gate is None:
            node.counters[f"skipped:{result.skipped}"] += 1
            node.log.warning("frame set %d skipped: %s", event.message.seq, "; ".join(result.notes))
            continue
        if result.scene is not None:
            if node.config.perception.debug_delay_s > 0.0:  # injected latency (tests under load)
                time.sleep(node.config.perception.debug_delay_s)
            scene_pub.put(result.scene)
            node.counters["key_frames"] += 1
            if mask_pub is not None and result.masks:
                mask_pub.put(mask_message(result.scene, result.masks, settings))


def main(config: Config) -> int:
    log = logging.getLogger("iros.perception")
    try:
        perception = build_perception(config.perception, time.perf_counter)
    except (ModelNotFound, ValueError) as exc:
        log.error("cannot start: %s", exc)
        print(f"iros-perception: {exc}", file=sys.stderr, flush=True)
        return 2
    try:
        return run_service(SERVICE, config, lambda node: serve(node, perception))
    finally:
        perception.close()


cli = service_cli(SERVICE)
