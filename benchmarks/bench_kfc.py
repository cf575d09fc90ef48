"""KFC gate cost per frame set against the frame period at 30 fps (33.3 ms).

The gate is what perception does on EVERY frame set (paper §4.1.1): decode and check the
three JPEGs, encode them (one batch) and Key Frame Compare against the last key frame. It
is timed inside the real core, ``Perception.process``, from the call to the moment the gate
is handed out (``on_gate``: before any key-frame stage), on simulator frame sets of the tiny
building driven along a corridor, with the offline encoder (``patch_descriptor``) at the
configured (320x240) and the robot's (640x480) resolution. Also the breakdown (JPEG decode at
the gate's scale, encoder, compare) and, on the same frames, the gate as it was before this
optimisation (full-size decode, 224-pixel descriptor, one camera pair compared at a time) as
the before/after ratio.

    .venv/bin/python benchmarks/bench_kfc.py [--frames 60] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine, markdown_table, summary_ms, write_json

from iros.shared.messages import FrameSet

FPS = 30.0
PERIOD_MS = 1000.0 / FPS


def corridor_frames(n: int, width: int, height: int) -> list[FrameSet]:
    from iros.camera.sim.building import make_building
    from iros.camera.sim.world import CameraRig, Pose, SimWorld

    building = make_building("tiny")
    world = SimWorld(building, building.start_pose, CameraRig.default(width, height))
    start = building.start_pose
    frames = []
    for i in range(n):  # 5 cm a frame: a robot at 1.5 m/s seen at 30 fps
        d = 0.05 * i
        world.teleport(Pose(start.x + math.cos(start.yaw) * d, start.y + math.sin(start.yaw) * d, start.yaw))
        frames.append(world.frame_set(i, i / FPS))
    return frames


def measure(runs: dict[str, list[FrameSet]], reps: int) -> dict[str, dict[str, object]]:
    """Every measurement for every resolution, interleaved frame set by frame set (the
    resolutions alternate), so that load from other work hits them alike."""
    from iros.perception.encoders import PatchDescriptorEncoder
    from iros.perception.kfc import compare, patch_similarity
    from iros.perception.loading import build_perception
    from iros.shared.config import load_config
    from iros.shared.images import decode_jpeg, largest_scale

    settings = load_config(env={}).perception.model_copy(
        update={"encoder": "patch_descriptor", "segmentation": "sim_labels", "ocr": "none",
                "kfc_max_interval_s": 0.0}
    )  # fmt: skip
    names = list(runs)
    n = min(len(f) for f in runs.values())
    perceptions = {name: build_perception(settings, time.perf_counter) for name in names}
    before_encoder = PatchDescriptorEncoder(size=224, grid=settings.descriptor_grid)
    series = ("gate", "jpeg_decode", "encoder", "compare", "before")
    times: dict[str, dict[str, list[float]]] = {name: {k: [] for k in series} for name in names}
    keys = dict.fromkeys(names, 0)
    try:
        for r in range(reps):
            for i in range(n):
                for name in names if i % 2 == 0 else names[::-1]:
                    started = time.perf_counter()
                    at: list[float] = []
                    mark = lambda _gate, at=at: at.append(time.perf_counter())  # noqa: E731
                    result = perceptions[name].process(runs[name][i], None, on_gate=mark)
                    if r == 0 and i == 0:
                        continue  # warm-up
                    if at:
                        times[name]["gate"].append(at[0] - started)
                    keys[name] += bool(result.gate is not None and result.gate.is_key)
        last: dict[str, dict | None] = dict.fromkeys(names)
        last_before: dict[str, dict | None] = dict.fromkeys(names)
        for i in range(n):
            for name in names if i % 2 == 0 else names[::-1]:
                frame, encoder, t_ = runs[name][i], perceptions[name].encoder, times[name]
                t = time.perf_counter()
                images = [
                    decode_jpeg(c.data, largest_scale(c.width, c.height, encoder.input_side))
                    for c in frame.cameras
                ]
                t_["jpeg_decode"].append(time.perf_counter() - t)
                t = time.perf_counter()
                encodings = encoder.encode(images)
                t_["encoder"].append(time.perf_counter() - t)
                current = {c.camera: e for c, e in zip(frame.cameras, encodings, strict=True)}
                if last[name] is not None:
                    t = time.perf_counter()
                    compare(current, last[name], threshold=settings.kfc_threshold, method=settings.kfc_method)
                    t_["compare"].append(time.perf_counter() - t)
                last[name] = current
                # Before: every camera decoded in full, the 224-pixel descriptor, pairs one by one.
                t = time.perf_counter()
                full = [decode_jpeg(c.data) for c in frame.cameras]
                before = {
                    c.camera: e for c, e in zip(frame.cameras, before_encoder.encode(full), strict=True)
                }
                if last_before[name] is not None:
                    for camera, enc in before.items():
                        patch_similarity(enc, last_before[name][camera])
                    t_["before"].append(time.perf_counter() - t)
                last_before[name] = before
    finally:
        for p in perceptions.values():
            p.close()
    out: dict[str, dict[str, object]] = {}
    for name in names:
        gate = summary_ms(times[name]["gate"])
        before = summary_ms(times[name]["before"])
        first = runs[name][0].cameras[0]
        out[name] = {
            "gate": gate,
            "jpeg_decode": summary_ms(times[name]["jpeg_decode"]),
            "encoder": summary_ms(times[name]["encoder"]),
            "compare": summary_ms(times[name]["compare"]),
            "before": before,
            "decode_scale": largest_scale(first.width, first.height, settings.descriptor_size),
            "key_frames": keys[name],
            "fraction_of_period_median": gate["median_ms"] / PERIOD_MS,
            "before_over_gate": before["median_ms"] / gate["median_ms"],
            "fraction_of_period_p95": gate["p95_ms"] / PERIOD_MS,
        }
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60, help="frame sets per resolution")
    parser.add_argument("--reps", type=int, default=2, help="passes over the frame sets")
    parser.add_argument("--json")
    args = parser.parse_args()
    results: dict[str, object] = {"machine": machine(), "fps": FPS, "period_ms": PERIOD_MS}
    rows = []
    sizes = ((320, 240), (640, 480))
    measured = measure({f"{w}x{h}": corridor_frames(args.frames, w, h) for w, h in sizes}, args.reps)
    for width, height in sizes:
        res = measured[f"{width}x{height}"]
        results[f"{width}x{height}"] = res
        gate = res["gate"]
        rows.append(
            [
                f"{width}x{height}",
                f"1/{res['decode_scale']}",
                res["jpeg_decode"]["median_ms"],  # type: ignore[index]
                res["encoder"]["median_ms"],  # type: ignore[index]
                res["compare"]["median_ms"],  # type: ignore[index]
                gate["median_ms"],  # type: ignore[index]
                gate["p95_ms"],  # type: ignore[index]
                f"{res['fraction_of_period_median']:.1%}",
                f"{res['fraction_of_period_p95']:.1%}",
                res["before"]["median_ms"],  # type: ignore[index]
                f"{res['before_over_gate']:.2f}x",
            ]
        )
    print(f"## KFC gate (offline patch_descriptor encoder, 3 cameras) — {machine()}\n")
    print(
        markdown_table(
            ["resolution", "decode scale", "JPEG decode ms", "encoder ms", "compare ms", "gate p50 ms",
             "gate p95 ms", f"p50 / {PERIOD_MS:.1f} ms", "p95 / period", "before ms", "before / now"],
            rows,
        )
    )  # fmt: skip
    print(
        f"\n(gate = Perception.process until on_gate; {args.frames} frame sets x {args.reps} passes, "
        "the resolutions interleaved)"
    )
    write_json(args.json, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
