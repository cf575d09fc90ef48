"""`iros record` on a simulator stack: the camera (simulator) and perception (the shipped
segmenter) as real processes over a real router, the recorder beside them. The MCAP holds,
decodable with the schemas it names, a service's own warning as foxglove.Log, perception's
per-pixel mask as a PNG, and the robot's pose, the floor plan and the route."""

from __future__ import annotations

import json
import signal
import threading
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader

from iros.camera.mcap_log import read_messages
from iros.camera.sim.building import make_building
from iros.shared import ade20k
from iros.shared.codec import decode
from iros.shared.messages import LogLine, SegmentationMask
from iros.shared.testing import running_router, spawn, spawn_service, stop_process
from iros.viewer.overlay import PALETTE

from .fox import decode_proto, sim_camera

pytestmark = pytest.mark.integration


def _wait(predicate: Any, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.05)


def _poses(base_log: Path) -> list[dict[str, Any]]:
    if not base_log.exists():
        return []
    lines = base_log.read_text().split("\n")[:-1]  # the last line may be partial
    return [r for r in map(json.loads, lines) if "x" in r]


def test_a_recorded_sim_trip_has_service_logs_the_mask_and_the_robots_pose(tmp_path: Path) -> None:
    base_log, trip = tmp_path / "base.jsonl", tmp_path / "trip.mcap"
    seen: dict[str, threading.Event] = {"mask": threading.Event(), "log": threading.Event()}
    with running_router() as router:
        config = router.write_config(
            tmp_path / "robot.yaml",
            {
                "camera": sim_camera(base_log),
                "perception": {"ocr": "none", "segmentation": "effnet"},  # the shipped segmenter
            },
        )
        subs = [
            router.session.declare_subscriber(router.keys.mask, lambda _s: seen["mask"].set()),
            router.session.declare_subscriber(router.keys.log("perception"), lambda _s: seen["log"].set()),
        ]
        recorder = spawn(
            ["-m", "iros.shared.cli", "record", "--out", str(trip)],
            config_path=config,
            log_path=tmp_path / "record.log",
        )
        camera = spawn_service("camera", config, log_path=tmp_path / "camera.log")
        perception = spawn_service("perception", config, log_path=tmp_path / "perception.log")
        try:
            router.wait_alive("camera", 60)
            router.wait_alive("perception", 120)
            logs = "".join(p.read_text() for p in tmp_path.glob("*.log"))
            assert seen["mask"].wait(60), logs
            # the recorder prints this once it has subscribed; on a loaded machine it can still be
            # importing when perception is up (seen: a recording without the warning below)
            _wait(
                lambda: "recording " in (tmp_path / "record.log").read_text(),
                120,
                "the recorder never subscribed",
            )
            time.sleep(1.0)  # the subscription reaching the router
            # a service's own warning: perception drops a payload that is not a frame set
            router.session.put(router.keys.frames, b"\xc1 not a frame set")
            assert seen["log"].wait(30), (tmp_path / "perception.log").read_text()
            _wait(lambda: len(_poses(base_log)) >= 10, 60, "the simulated base logged no poses")
            recorder.send_signal(signal.SIGINT)
            assert recorder.wait(30) == 0, (tmp_path / "record.log").read_text()
        finally:
            for s in subs:
                s.undeclare()
            stop_process(perception)
            stop_process(camera)
            stop_process(recorder)

    first: dict[str, tuple[Any, bytes]] = {}
    counts: dict[str, int] = {}
    logs: list[Any] = []
    with trip.open("rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            first.setdefault(channel.topic, (schema, bytes(message.data)))
            if channel.topic == "/log":
                logs.append(decode_proto(schema.name, schema.data, bytes(message.data)))

    # the service's own warning, as Foxglove's Log, named service/logger, at its level
    from foxglove.messages import LogLevel

    warnings = [m for m in logs if m.name == "perception/iros.perception" and "dropped message" in m.message]
    assert warnings and warnings[0].level == LogLevel.Warning.value, [m.name for m in logs]
    assert "camera/frames" in warnings[0].message
    # the per-pixel mask: a PNG at 1/4 of the camera image, floor and wall in their colours
    schema, data = first["/camera/front/mask"]
    image = decode_proto(schema.name, schema.data, data)
    assert schema.name == "foxglove.CompressedImage" and image.format == "png"
    rgb = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    assert rgb.shape == (30, 40, 3)
    colours = {tuple(c) for c in rgb.reshape(-1, 3)}
    assert PALETTE[ade20k.FLOOR] in colours and PALETTE[ade20k.WALL] in colours
    # the robot's pose (simulator ground truth from the base's log), every pose the base logged
    poses = _poses(base_log)
    schema, data = first["/tf"]
    tf = decode_proto(schema.name, schema.data, data)
    assert schema.name == "foxglove.FrameTransform"
    assert (tf.parent_frame_id, tf.child_frame_id) == ("map", "base_link")
    assert abs(tf.translation.x - poses[0]["x"]) < 1e-3 and abs(tf.translation.y - poses[0]["y"]) < 1e-3
    assert counts["/tf"] >= 10
    # the floor plan (the building's walls) and the route so far
    schema, data = first["/sim/floor_plan"]
    plan = decode_proto(schema.name, schema.data, data)
    assert schema.name == "foxglove.SceneUpdate"
    assert len(plan.entities[0].lines[0].points) == 2 * len(make_building("tiny").walls)
    schema, data = first["/sim/route"]
    route = decode_proto(schema.name, schema.data, data)
    assert route.entities[0].id == "route" and len(route.entities[0].lines[0].points) >= 2

    # the raw bus channels: the log line and the mask as they travelled (replay still reads them);
    # the pose never travelled, so it is in no raw channel
    raw = {m.key.split("/", 2)[2]: m for m in read_messages(trip)}
    assert decode(raw["log/perception"].payload, LogLine).service == "perception"
    assert decode(raw["perception/mask"].payload, SegmentationMask).backend == "effnet"
    assert not any("sim/pose" in k or k.startswith("tf") for k in raw)
