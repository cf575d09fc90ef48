"""Renderer throughput: three-camera frame sets per second, render only and render + JPEG.

    .venv/bin/python benchmarks/bench_render.py [--seconds 2] [--presets tiny,office]

Prints a Markdown table. Targets (issue 3): >= 20 sets/s at 320x240, >= 5 at 640x480.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from iros.camera.sim.building import PRESETS, make_building
from iros.camera.sim.export import route_poses
from iros.camera.sim.world import CameraRig, SimWorld

TARGETS = {(320, 240): 20.0, (640, 480): 5.0}


def measure(preset: str, width: int, height: int, seconds: float, encode: bool) -> float:
    building = make_building(preset)
    goal = sorted(building.rooms)[len(building.rooms) // 2]
    poses = route_poses(building, goal, 0.25)  # moving along a route, like closed loop
    world = SimWorld(building, pose=poses[0], rig=CameraRig.default(width, height))
    world.render()  # build the wall atlas outside the timing
    n = 0
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        world.teleport(poses[n % len(poses)])
        if encode:
            world.frame_set(n, float(n))
        else:
            world.render()
        n += 1
    return n / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=2.0, help="per measurement")
    parser.add_argument("--presets", default="tiny,office,residential")
    parser.add_argument("--json")
    args = parser.parse_args()
    presets = [p for p in args.presets.split(",") if p in PRESETS]
    print(f"CPU: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; single process\n")
    print("| preset | resolution | render (sets/s) | render + JPEG (sets/s) | target | ok |")
    print("|---|---|---|---|---|---|")
    rows = []
    for (w, h), target in TARGETS.items():
        for preset in presets:
            raw = measure(preset, w, h, args.seconds, encode=False)
            full = measure(preset, w, h, args.seconds, encode=True)
            ok = "yes" if full >= target else "NO"
            print(f"| {preset} | {w}x{h} | {raw:.1f} | {full:.1f} | >= {target:g} | {ok} |")
            rows.append(
                {"preset": preset, "resolution": f"{w}x{h}", "render_sets_per_s": raw,
                 "render_jpeg_sets_per_s": full, "target_sets_per_s": target}
            )  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps({"seconds": args.seconds, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
