"""`iros record` writes the bus to MCAP; `iros replay` puts it back: same keys, same bytes."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from iros.camera.mcap_log import McapLog, read_messages
from iros.camera.sim.building import make_building
from iros.camera.sim.world import CameraRig, SimWorld
from iros.shared.codec import decode, encode
from iros.shared.messages import Action, ActionKind, Decision, FrameSet, RangeReading, VelocityCommand
from iros.shared.testing import Router, spawn, stop_process

from .conftest import Listener


def _messages(robot_root: str) -> list[tuple[str, bytes]]:
    world = SimWorld(make_building("tiny"), rig=CameraRig.default(64, 48))
    out: list[tuple[str, bytes]] = []
    for i in range(10):
        out.append((f"{robot_root}/camera/frames", encode(world.frame_set(i, 100.0 + i))))
        out.append((f"{robot_root}/base/range", encode(world.ranges(100.0 + i))))
        out.append(
            (f"{robot_root}/base/cmd", encode(VelocityCommand(seq=i, stamp=100.0 + i, vx=0.1, ttl_s=0.3)))
        )
        decision = Decision(seq=i, stamp=100.0 + i, action=Action(kind=ActionKind.FORWARD), source="system1")
        out.append((f"{robot_root}/decision", encode(decision)))
    return out


@pytest.mark.unit
def test_mcap_file_round_trip(tmp_path: Path) -> None:
    msgs = _messages("iros/r")
    with McapLog(tmp_path / "log.mcap") as log:
        for i, (key, payload) in enumerate(msgs):
            log.write(key, payload, 1_000_000 * i)
        log.write("iros/r/junk", b"\x00not msgpack", 999_000_000)
    back = list(read_messages(tmp_path / "log.mcap"))
    assert [(m.key, m.payload) for m in back[:-1]] == msgs
    assert back[-1].kind == "unknown" and back[-1].payload == b"\x00not msgpack"
    assert {m.kind for m in back[:4]} == {"frame_set", "range_reading", "velocity_command", "decision"}
    frames = decode(back[0].payload, FrameSet)
    assert frames.cameras[0].labels is not None


def _wait_line(path: Path, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        time.sleep(0.05)
    raise TimeoutError(f"{text!r} not in {path}: {path.read_text() if path.exists() else ''}")


@pytest.mark.integration
def test_record_then_replay_over_the_bus(router: Router, tmp_path: Path) -> None:
    config = router.write_config(tmp_path / "config.yaml")
    log_file = tmp_path / "bus.mcap"
    rec_out = tmp_path / "record.out"
    recorder = spawn(["-m", "iros.shared.cli", "record", "--out", str(log_file), "--duration", "4"],
                     config_path=config, log_path=rec_out)  # fmt: skip
    session = router.client()
    try:
        _wait_line(rec_out, "recording", 20.0)
        time.sleep(0.5)  # the subscriber's declaration reaches the router
        msgs = _messages(router.keys.root)
        publishers = {}
        for key, payload in msgs:
            pub = publishers.get(key) or publishers.setdefault(key, session.declare_publisher(key))
            pub.put(payload)
            time.sleep(0.01)
        assert recorder.wait(20) == 0, rec_out.read_text()
        for pub in publishers.values():
            pub.undeclare()
        recorded = [(m.key, m.payload) for m in read_messages(log_file)]
        assert recorded == msgs  # every message, in order, byte for byte
        times = [m.log_time_ns for m in read_messages(log_file)]
        assert times == sorted(times)

        # replay, as another robot: the same payloads arrive on that robot's keys
        other = router.write_config(tmp_path / "other.yaml", {"robot_id": "replaybot"})
        listener = Listener(session, "iros/replaybot/**")
        cmd = ["-m", "iros.shared.cli", "--config", str(other), "replay", str(log_file), "--speed", "4"]
        out = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        assert listener.wait_for(lambda s: len(s) >= len(msgs), 5.0)
        replayed = listener.snapshot()
        assert [p for _, p in replayed] == [p for _, p in msgs]
        assert [k for k, _ in replayed] == [k.replace(router.keys.root, "iros/replaybot") for k, _ in msgs]
        listener.close()
        decode(replayed[1][1], RangeReading)
    finally:
        session.close()
        stop_process(recorder)


@pytest.mark.integration
def test_camera_replays_frames_from_an_mcap_log(router: Router, tmp_path: Path) -> None:
    log_file = tmp_path / "frames.mcap"
    world = SimWorld(make_building("tiny"), rig=CameraRig.default(64, 48))
    with McapLog(log_file) as log:
        for i in range(6):
            log.write(
                "iros/old/camera/frames",
                encode(world.frame_set(i, 50.0 + 0.1 * i)),
                int((50.0 + 0.1 * i) * 1e9),
            )
    config = router.write_config(
        tmp_path / "config.yaml", {"camera": {"source": "replay", "dataset": str(log_file)}}
    )
    session = router.client()
    frames = Listener(session, router.keys.frames)
    proc = spawn(
        ["-m", "iros.shared.cli", "service", "camera"], config_path=config, log_path=tmp_path / "cam.log"
    )
    try:
        assert proc.wait(30) == 0, (tmp_path / "cam.log").read_text()
        got = [decode(p, FrameSet) for _, p in frames.snapshot()]
        assert len(got) >= 4
        logged = {c.data for m in read_messages(log_file) for c in decode(m.payload, FrameSet).cameras}
        # passed through as recorded (no re-encoding), re-stamped and re-numbered
        assert all(c.data in logged for f in got for c in f.cameras)
        assert [f.seq for f in got] == list(range(got[0].seq, got[0].seq + len(got)))
        assert all(f.source.startswith("replay:") for f in got)
        assert np.median(np.diff([f.stamp for f in got])) == pytest.approx(0.1, abs=0.03)
    finally:
        frames.close()
        session.close()
        stop_process(proc)


@pytest.mark.integration
def test_replay_of_a_damaged_log_is_a_clear_error(router: Router, tmp_path: Path) -> None:
    config = router.write_config(tmp_path / "config.yaml")
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"this is not an mcap file at all")
    cmd = ["-m", "iros.shared.cli", "--config", str(config), "replay", str(bad)]
    out = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "not a readable MCAP log" in out.stderr
    missing = subprocess.run(
        [sys.executable, *cmd[:-1], str(tmp_path / "none.mcap")], capture_output=True, text=True, timeout=60
    )
    assert missing.returncode == 2 and "no such MCAP file" in missing.stderr
