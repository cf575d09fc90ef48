"""Bus benchmark: our codec + runtime against raw eclipse-zenoh, same bytes, same router.

Round trip through a second process (it echoes), halved for one-way latency: a three-camera
FrameSet (3 x 640x480 JPEG) and a Decision. Raw: the echo process re-puts the bytes it got.
Ours: it decodes and validates the message with the runtime and re-publishes it encoded.

    .venv/bin/python benchmarks/bench_bus.py [--n 200] [--json out.json]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
from common import machine, markdown_table, summary_ms, write_json

from iros.shared.codec import encode
from iros.shared.config import load_config
from iros.shared.images import camera_image
from iros.shared.messages import Action, Decision, FrameSet, Message
from iros.shared.runtime import Node, Received, open_router, open_session
from iros.shared.testing import free_port

PING, PONG = "iros/bench/ping", "iros/bench/pong"


def corridor_like(seed: int) -> np.ndarray:
    """A 640x480 image with JPEG-realistic content (gradients + edges + noise)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:480, 0:640]
    base = ((x // 40 + y // 40) % 2 * 60 + 80 + y / 6).astype(np.float32)
    img = np.stack([base, base * 0.9, base * 0.8], axis=-1) + rng.normal(0, 6, (480, 640, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


def frame_set(seq: int) -> FrameSet:
    cams = [
        camera_image(name, corridor_like(i), yaw_deg=yaw)
        for i, (name, yaw) in enumerate((("left", 60.0), ("front", 0.0), ("right", -60.0)))
    ]
    return FrameSet(seq=seq, stamp=time.time(), source="bench", cameras=cams)


def decision(seq: int) -> Decision:
    return Decision(
        seq=seq, stamp=time.time(), action=Action.parse("CW(90)"), source="system1", reason="bench"
    )


KINDS: dict[str, type[Message]] = {"frame_set": FrameSet, "decision": Decision}


def echo(mode: str, kind: str, endpoint: str) -> None:
    config = load_config(env={}, overrides={"zenoh.connect": [endpoint], "robot_id": "bench"})
    if mode == "raw":
        session = open_session(config.zenoh)
        pub = session.declare_publisher(PONG)
        session.declare_subscriber(PING, lambda s: pub.put(s.payload.to_bytes()))
        print("ready", flush=True)
        sys.stdin.read()
        session.close()
        return
    node = Node.open("echo", config, install_signals=False, setup_logs=False)
    inbox = node.subscribe(PING, KINDS[kind], latest_wins=False, capacity=64)
    pub = node.publisher(PONG, KINDS[kind])
    print("ready", flush=True)
    threading.Thread(target=lambda: (sys.stdin.read(), node.stop()), daemon=True).start()
    while node.running:
        event = node.next_event(0.1)
        if isinstance(event, Received) and event.inbox is inbox:
            pub.put(event.message)
    node.close()


def measure(
    mode: str, kind: str, endpoint: str, payloads: list[bytes], messages: list[Message]
) -> list[float]:
    child = subprocess.Popen(
        [sys.executable, __file__, "--echo", mode, kind, endpoint],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdout is not None and child.stdout.readline().strip() == "ready"
    config = load_config(env={}, overrides={"zenoh.connect": [endpoint], "robot_id": "bench"})
    got = threading.Event()
    rtts: list[float] = []
    if mode == "raw":
        session = open_session(config.zenoh)
        session.declare_subscriber(PONG, lambda s: (s.payload.to_bytes(), got.set()))
        pub = session.declare_publisher(PING)
        send = pub.put
        items: list = payloads
    else:
        node = Node.open("bench", config, install_signals=False, setup_logs=False)
        inbox = node.subscribe(PONG, KINDS[kind], latest_wins=False, capacity=64)
        typed = node.publisher(PING, KINDS[kind])
        send = typed.put
        items = messages
    time.sleep(0.5)
    for i, item in enumerate(items):
        got.clear()
        start = time.perf_counter()
        send(item)
        if mode == "raw":
            ok = got.wait(2.0)
        else:
            event = node.next_event(2.0)
            ok = isinstance(event, Received) and event.inbox is inbox
        if ok and i >= 5:  # warm-up
            rtts.append(time.perf_counter() - start)
    child.stdin.close()  # type: ignore[union-attr]
    child.wait(10)
    if mode == "raw":
        session.close()
    else:
        node.close()
    return [rtt / 2 for rtt in rtts]


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=150)
    parser.add_argument("--json")
    parser.add_argument("--echo", nargs=3, metavar=("MODE", "KIND", "ENDPOINT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        echo(*args.echo)
        return 0
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    rows, results = [], {}
    try:
        for kind, make in (("frame_set", frame_set), ("decision", decision)):
            messages = [make(i) for i in range(args.n)]
            payloads = [encode(m) for m in messages]
            raw = summary_ms(measure("raw", kind, endpoint, payloads, messages))
            ours = summary_ms(measure("ours", kind, endpoint, payloads, messages))
            ratio = ours["median_ms"] / raw["median_ms"]
            size = len(payloads[0])
            results[kind] = {"bytes": size, "raw": raw, "ours": ours, "ratio_median": ratio}
            rows.append(
                [kind, size, raw["median_ms"], raw["p95_ms"], ours["median_ms"], ours["p95_ms"], ratio]
            )
    finally:
        router.close()
    print(f"Bus one-way latency (round trip / 2 through a second process and a router), {machine()}\n")
    print(
        markdown_table(
            [
                "message",
                "bytes",
                "raw zenoh p50 ms",
                "raw p95 ms",
                "ours p50 ms",
                "ours p95 ms",
                "ours / raw (p50)",
            ],
            rows,
        )
    )
    write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
