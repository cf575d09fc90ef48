"""Bus benchmark: our codec + runtime against raw eclipse-zenoh, same bytes, same router.

One-way latency = round trip / 2 through a second process that echoes, on loopback through
a router: a three-camera FrameSet (3 x 640x480 JPEG) and a Decision. The modes are
interleaved message by message in one run (one echo process serves all of them on their
own keys), so load from other processes hits them alike:

    raw       eclipse-zenoh put/subscribe of the encoded bytes; the echo re-puts them from
              its callback (no decode, no validation, no queue)
    raw+hop   raw, but the echo hands the bytes to a second thread that puts them (the cost
              of one queue hop alone, the runtime's design: callbacks never do work)
    raw+codec raw zenoh with our codec by hand: encode before put, decode + validate in the
              callbacks, the echo re-encodes (the codec's cost alone, no runtime)
    ours      Node.publisher().put(message) / Node.subscribe(): encode, decode + validate,
              bounded queue, next_event; the echo decodes and re-publishes the message

Throughput: a burst of messages sent back to back, echoed; received pongs per second.

    .venv/bin/python benchmarks/bench_bus.py [--n 200] [--json out.json] [--plot cdf.png]
"""

from __future__ import annotations

import argparse
import collections
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import msgpack
import numpy as np
from common import machine, markdown_table, summary_ms, write_json

from iros.shared.codec import _default, decode, encode
from iros.shared.config import Config, load_config
from iros.shared.images import camera_image
from iros.shared.messages import SCHEMA_VERSION, Action, Decision, FrameSet, Message
from iros.shared.runtime import Inbox, Node, Publisher, Received, open_router, open_session
from iros.shared.testing import free_port

MODES = ("raw", "raw+hop", "raw+codec", "ours")
KINDS: dict[str, type[Message]] = {"frame_set": FrameSet, "decision": Decision}


def ping(mode: str, kind: str) -> str:
    return f"iros/bench/{mode.replace('+', '_')}/{kind}/ping"


def pong(mode: str, kind: str) -> str:
    return f"iros/bench/{mode.replace('+', '_')}/{kind}/pong"


def corridor_like(seed: int) -> np.ndarray:
    """A 640x480 image with JPEG-realistic content (gradients + edges + noise)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:480, 0:640]
    base = ((x // 40 + y // 40) % 2 * 60 + 80 + y / 6).astype(np.float32)
    img = np.stack([base, base * 0.9, base * 0.8], axis=-1) + rng.normal(0, 6, (480, 640, 3))
    return np.clip(img, 0, 255).astype(np.uint8)


_CAMERAS: list = []


def frame_set(seq: int) -> FrameSet:
    if not _CAMERAS:  # JPEG-encode the three cameras once; every message carries the same bytes
        _CAMERAS.extend(
            camera_image(name, corridor_like(i), yaw_deg=yaw)
            for i, (name, yaw) in enumerate((("left", 60.0), ("front", 0.0), ("right", -60.0)))
        )
    return FrameSet(seq=seq, stamp=time.time(), source="bench", cameras=list(_CAMERAS))


def decision(seq: int) -> Decision:
    return Decision(
        seq=seq, stamp=time.time(), action=Action.parse("CW(90)"), source="system1", reason="bench"
    )


def bench_config(endpoint: str) -> Config:
    return load_config(env={}, overrides={"zenoh.connect": [endpoint], "robot_id": "bench"})


# --------------------------------------------------------------------------- echo process


def echo(endpoint: str) -> None:
    """Serve every mode and kind until stdin closes."""
    config = bench_config(endpoint)
    session = open_session(config.zenoh)
    handles = []
    hop: collections.deque[tuple[object, bytes]] = collections.deque()
    hop_cond = threading.Condition()
    for kind in KINDS:
        raw_pub = session.declare_publisher(pong("raw", kind))
        handles += [raw_pub, session.declare_subscriber(ping("raw", kind), _reput(raw_pub))]
        hop_pub = session.declare_publisher(pong("raw+hop", kind))

        def to_hop(sample: object, pub: object = hop_pub) -> None:
            data = sample.payload.to_bytes()  # type: ignore[attr-defined]
            with hop_cond:
                hop.append((pub, data))
                hop_cond.notify()

        handles += [hop_pub, session.declare_subscriber(ping("raw+hop", kind), to_hop)]
        codec_pub = session.declare_publisher(pong("raw+codec", kind))

        def recode(sample: object, pub: object = codec_pub, cls: type[Message] = KINDS[kind]) -> None:
            pub.put(encode(decode(sample.payload.to_bytes(), cls)))  # type: ignore[attr-defined]

        handles += [codec_pub, session.declare_subscriber(ping("raw+codec", kind), recode)]
    stop = threading.Event()

    def hop_worker() -> None:
        while not stop.is_set():
            with hop_cond:
                while not hop and not stop.is_set():
                    hop_cond.wait(0.1)
                item = hop.popleft() if hop else None
            if item is not None:
                item[0].put(item[1])  # type: ignore[attr-defined]

    worker = threading.Thread(target=hop_worker, daemon=True)
    worker.start()
    node = Node.open("echo", config, install_signals=False, setup_logs=False)
    routes: dict[Inbox, Publisher] = {}
    for kind, cls in KINDS.items():
        inbox = node.subscribe(ping("ours", kind), cls, latest_wins=False, capacity=256)
        routes[inbox] = node.publisher(pong("ours", kind), cls)
    print("ready", flush=True)
    threading.Thread(target=lambda: (sys.stdin.read(), node.stop()), daemon=True).start()
    while node.running:
        event = node.next_event(0.1)
        if isinstance(event, Received):
            routes[event.inbox].put(event.message)
    stop.set()
    worker.join(1.0)
    node.close()
    session.close()


def _reput(pub: object) -> Callable[[object], None]:
    return lambda sample: pub.put(sample.payload.to_bytes())  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- measuring side


class Client:
    """The measuring side: a raw session and a Node, both connected to the same router."""

    def __init__(self, config: Config) -> None:
        self.session = open_session(config.zenoh)
        self.node = Node.open("bench", config, install_signals=False, setup_logs=False)
        self.raw_got = threading.Event()
        self.raw_count = 0
        self.raw_pubs = {}
        self.inboxes: dict[str, Inbox] = {}
        self.typed: dict[str, Publisher] = {}
        self._subs = []
        for kind, cls in KINDS.items():
            for mode in ("raw", "raw+hop"):
                self.raw_pubs[(mode, kind)] = self.session.declare_publisher(ping(mode, kind))
                self._subs.append(self.session.declare_subscriber(pong(mode, kind), self._on_raw))
            self.raw_pubs[("raw+codec", kind)] = self.session.declare_publisher(ping("raw+codec", kind))
            on_codec = lambda s, c=cls: self._on_codec(s, c)  # noqa: E731
            self._subs.append(self.session.declare_subscriber(pong("raw+codec", kind), on_codec))
            self.inboxes[kind] = self.node.subscribe(pong("ours", kind), cls, latest_wins=False, capacity=256)
            self.typed[kind] = self.node.publisher(ping("ours", kind), cls)

    def _on_raw(self, sample: object) -> None:
        sample.payload.to_bytes()  # type: ignore[attr-defined]  # what any raw user does: take the bytes
        self.raw_count += 1
        self.raw_got.set()

    def _on_codec(self, sample: object, cls: type[Message]) -> None:
        decode(sample.payload.to_bytes(), cls)  # type: ignore[attr-defined]
        self.raw_count += 1
        self.raw_got.set()

    def one_way(self, mode: str, kind: str, payload: bytes, message: Message) -> float | None:
        """Round trip / 2 of one message, seconds; None when it was lost (2 s)."""
        if mode == "ours":
            start = time.perf_counter()
            self.typed[kind].put(message)
            event = self.node.next_event(2.0)
            ok = isinstance(event, Received) and event.inbox is self.inboxes[kind]
        else:
            self.raw_got.clear()
            start = time.perf_counter()
            self.raw_pubs[(mode, kind)].put(encode(message) if mode == "raw+codec" else payload)
            ok = self.raw_got.wait(2.0)
        return (time.perf_counter() - start) / 2 if ok else None

    def burst(self, mode: str, kind: str, payloads: list[bytes], messages: list[Message]) -> dict:
        """Send all back to back; pongs per second until the last arrives (or 3 s pass)."""
        n = len(payloads)
        self.raw_count = 0
        got = 0
        start = time.perf_counter()
        last = start
        if mode == "ours":
            for m in messages:
                self.typed[kind].put(m)
            deadline = start + 3.0
            while got < n and time.perf_counter() < deadline:
                event = self.node.next_event(0.2)
                if isinstance(event, Received):
                    got += 1
                    last = time.perf_counter()
        else:
            pub = self.raw_pubs[(mode, kind)]
            for p in payloads:
                pub.put(p)
            deadline = start + 3.0
            while self.raw_count < n and time.perf_counter() < deadline:
                time.sleep(0.0005)
            got, last = self.raw_count, time.perf_counter()
        elapsed = max(last - start, 1e-9)
        return {
            "sent": n,
            "received": got,
            "msgs_per_s": got / elapsed,
            "mb_per_s": got * len(payloads[0]) / elapsed / 1e6,
        }

    def close(self) -> None:
        self.node.close()
        self.session.close()


def run(n: int, burst: int) -> dict:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = open_router([endpoint])
    child = subprocess.Popen(
        [sys.executable, __file__, "--echo", endpoint],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    results: dict = {}
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        client = Client(bench_config(endpoint))
        time.sleep(0.5)  # routes settle
        for kind, make in (("frame_set", frame_set), ("decision", decision)):
            messages = [make(i) for i in range(n)]
            payloads = [encode(m) for m in messages]
            samples: dict[str, list[float]] = {m: [] for m in MODES}
            lost = {m: 0 for m in MODES}
            for i in range(n):
                order = MODES if i % 2 == 0 else MODES[::-1]  # interleaved, order alternates
                for mode in order:
                    t = client.one_way(mode, kind, payloads[i], messages[i])
                    if t is None:
                        lost[mode] += 1
                    elif i >= 5:  # warm-up
                        samples[mode].append(t)
            entry: dict = {"bytes": len(payloads[0]), "samples_ms": {}}
            for mode in MODES:
                entry[mode] = summary_ms(samples[mode]) | {"lost": lost[mode]}
                entry["samples_ms"][mode] = [s * 1000 for s in samples[mode]]
            entry["ratio_median"] = entry["ours"]["median_ms"] / entry["raw"]["median_ms"]
            entry["ratio_p95"] = entry["ours"]["p95_ms"] / entry["raw"]["p95_ms"]
            repeat = burst // len(messages) + 1
            bp, bm = (payloads * repeat)[:burst], (messages * repeat)[:burst]
            entry["throughput"] = {}
            for mode in ("raw", "ours"):
                client.burst(mode, kind, bp[:10], bm[:10])  # warm-up
                entry["throughput"][mode] = client.burst(mode, kind, bp, bm)
            rates = {m: entry["throughput"][m]["msgs_per_s"] for m in ("raw", "ours")}
            entry["throughput_ratio"] = rates["raw"] / max(rates["ours"], 1e-9)
            results[kind] = entry
        client.close()
    finally:
        if child.stdin is not None:
            child.stdin.close()
        try:
            child.wait(10)
        except subprocess.TimeoutExpired:
            child.kill()
        router.close()
    results["codec"] = codec_costs()
    return results


def encode_via_model_dump(message: Message) -> bytes:
    """The codec's encode before this benchmark's change (a model_dump() dict tree, then msgpack)."""
    body = message.model_dump(mode="python")
    envelope = {"v": SCHEMA_VERSION, "k": message.KIND, "d": body}
    return msgpack.packb(envelope, use_bin_type=True, default=_default)


def codec_costs(reps: int = 200) -> dict:
    """In-process encode / decode cost per message (no bus); encode before/after, interleaved."""
    out = {}
    for kind, make in (("frame_set", frame_set), ("decision", decision)):
        message = make(0)
        payload = encode(message)
        assert encode_via_model_dump(message) == payload
        enc, before, dec = [], [], []
        for _ in range(reps):
            t = time.perf_counter()
            encode(message)
            enc.append(time.perf_counter() - t)
            t = time.perf_counter()
            encode_via_model_dump(message)
            before.append(time.perf_counter() - t)
            t = time.perf_counter()
            decode(payload, KINDS[kind])
            dec.append(time.perf_counter() - t)
        # The same calls after 2 ms asleep, as on the bus between frames: caches and branch
        # predictors have gone cold, which is what a message in flight meets.
        idle_enc, idle_dec = [], []
        for _ in range(max(reps // 2, 1)):
            time.sleep(0.002)
            t = time.perf_counter()
            encode(message)
            idle_enc.append(time.perf_counter() - t)
            time.sleep(0.002)
            t = time.perf_counter()
            decode(payload, KINDS[kind])
            idle_dec.append(time.perf_counter() - t)
        out[kind] = {
            "encode": summary_ms(enc),
            "encode_before": summary_ms(before),
            "decode": summary_ms(dec),
            "encode_after_idle": summary_ms(idle_enc),
            "decode_after_idle": summary_ms(idle_dec),
        }
    return out


def report(results: dict) -> str:
    rows = []
    for kind in KINDS:
        e = results[kind]
        rows.append(
            [kind, e["bytes"]]
            + [x for m in MODES for x in (e[m]["median_ms"], e[m]["p95_ms"])]
            + [f"{e['ratio_median']:.2f}x"]
        )
    headers = ["message", "bytes"]
    for m in MODES:
        headers += [f"{m} p50 ms", f"{m} p95 ms"]
    headers.append("ours / raw (p50)")
    lines = [
        "One-way latency (round trip / 2 through an echo process and a router, loopback); modes "
        "interleaved message by message in one run.\n",
        markdown_table(headers, rows),
        "",
    ]
    trows = []
    for kind in KINDS:
        t = results[kind]["throughput"]
        trows.append(
            [kind, t["raw"]["sent"], t["raw"]["msgs_per_s"], t["raw"]["received"], t["ours"]["msgs_per_s"],
             t["ours"]["received"], f"{results[kind]['throughput_ratio']:.2f}x"]
        )  # fmt: skip
    lines.append("Throughput (a burst sent back to back and echoed: pongs per second)\n")
    headers = ["message", "burst", "raw msg/s", "raw received", "ours msg/s", "ours received", "raw / ours"]
    lines.append(markdown_table(headers, trows))
    c = results["codec"]
    lines.append("")
    crows = [
        [k, c[k]["encode_before"]["median_ms"] * 1e3, c[k]["encode"]["median_ms"] * 1e3,
         f"{c[k]['encode_before']['median_ms'] / c[k]['encode']['median_ms']:.2f}x",
         c[k]["decode"]["median_ms"] * 1e3, c[k]["encode_after_idle"]["median_ms"] * 1e3,
         c[k]["decode_after_idle"]["median_ms"] * 1e3]
        for k in KINDS
    ]  # fmt: skip
    lines.append(
        "Codec per message, in process: hot (back to back; encode before = model_dump() then msgpack) "
        "and after 2 ms asleep (cold caches, what a message on the bus meets)\n"
    )
    lines.append(
        markdown_table(
            ["message", "encode before µs", "encode now µs", "before / now", "decode µs",
             "encode after idle µs", "decode after idle µs"],
            crows,
        )
    )  # fmt: skip
    return "\n".join(lines)


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, kind in zip(axes, KINDS, strict=True):
        for mode in MODES:
            xs = np.sort(results[kind]["samples_ms"][mode])
            ax.plot(xs, np.linspace(0, 1, len(xs)), label=mode)
        ax.set_title(f"{kind} ({results[kind]['bytes']} B)")
        ax.set_xlabel("one-way latency, ms")
        ax.set_xlim(0, 1.2 * max(np.percentile(results[kind]["samples_ms"][m], 99) for m in MODES))
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("CDF")
    axes[0].legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--n", type=int, default=200, help="messages per mode and kind")
    parser.add_argument("--burst", type=int, default=200, help="messages per throughput burst")
    parser.add_argument("--json")
    parser.add_argument("--plot", type=Path, help="write a latency CDF PNG here")
    parser.add_argument("--echo", metavar="ENDPOINT", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.echo:
        echo(args.echo)
        return 0
    results = run(args.n, args.burst)
    print(f"## Bus — {machine()}\n")
    print(report(results))
    if args.plot:
        plot(results, args.plot)
    write_json(args.json, {"machine": machine(), "n": args.n, "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
