"""Drawn arrows read beside sign lines (iros.perception.arrows) on simulator renders.

Poses every STEP metres along every corridor of each building, both headings, all three
cameras at 640x480; each camera read by the shipped OCR (PP-OCRv6-tiny) and levelled re-read,
then the arrow reader. Only room ranges OCR read *without* an arrow count; each is matched to
the building's boards by its numbers (the hundreds and below, so 'A317' read as '4317' still
matches). Per building: how many such lines got an arrow, how many of those are an arrow the
board draws for that range (``right``), a direction the board does not give it (``wrong``), an
arrow on a range no board lists (``unlisted``: a misread, or a false arrow); and the lines a
board draws an up-arrow for that stayed without one (``missed``). Ground truth scores here;
it never reaches the reader.

    .venv/bin/python benchmarks/bench_drawn_arrows.py [--presets tiny,office] [--seeds 1] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine, markdown_table, write_json


def _key(reading: Any) -> tuple[int, int] | None:  # iros.shared.text.Reading
    if not reading.ranges:
        return None
    r = reading.ranges[0]
    return r.low.number % 1000, r.high.number % 1000


def run(preset: str, seed: int, step: float) -> dict:
    from iros.camera.sim.building import make_building
    from iros.camera.sim.geometry import Pose
    from iros.camera.sim.world import CameraRig, SimWorld
    from iros.perception.arrows import with_drawn_arrows
    from iros.perception.ocr import RapidOcrReader
    from iros.perception.rectify import reread_slanted
    from iros.shared import text as grammar
    from iros.shared.config import load_config

    config = Path(__file__).resolve().parents[1] / "configs" / "offline.yaml"
    settings = load_config(config, env={}).perception  # the shipped reader, as the eval runs it
    reader = RapidOcrReader(
        settings.ocr_min_confidence, settings.rapidocr_models, upright=settings.ocr_upright_text
    )
    building = make_building(preset, seed)
    truth: dict[tuple[int, int], set[str]] = {}
    for d in building.decals:
        if d.kind == "sign":
            for line, arrow in zip(d.lines, d.arrows, strict=False):
                key = _key(grammar.read(line))
                if key is not None and arrow:
                    truth.setdefault(key, set()).add("forward" if arrow == "ahead" else arrow)
    rig = CameraRig.default(640, 480)
    world = SimWorld(building, building.start_pose, rig, noise_seed=seed)
    counts = dict.fromkeys(("lines", "given", "right", "wrong", "unlisted", "missed"), 0)
    nodes = building.spec.nodes
    for corridor in building.spec.corridors:
        (ax, ay), (bx, by) = nodes[corridor.a], nodes[corridor.b]
        length = math.hypot(bx - ax, by - ay)
        for yaw in (math.atan2(by - ay, bx - ax), math.atan2(ay - by, ax - bx)):
            for s in np.arange(0.5, length, step):
                world.teleport(Pose(ax + (bx - ax) * s / length, ay + (by - ay) * s / length, yaw))
                for view in world.render().values():
                    (plain,) = reader.read([view.rgb])
                    plain = reread_slanted(view.rgb, plain, reader)
                    for before, after in zip(plain, with_drawn_arrows(view.rgb, plain), strict=True):
                        reading = grammar.read(before.text)
                        key = _key(reading)
                        if key is None or reading.arrow is not None:
                            continue
                        counts["lines"] += 1
                        drawn = truth.get(key)
                        if after.text == before.text:
                            counts["missed"] += drawn is not None and "forward" in drawn
                            continue
                        counts["given"] += 1
                        got = grammar.read(after.text).arrow
                        if drawn is None:
                            counts["unlisted"] += 1
                        elif got in drawn:
                            counts["right"] += 1
                        else:
                            counts["wrong"] += 1
    return {"preset": preset, "seed": seed, **counts}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="tiny,glass,textureless_a,textureless_b,office,residential")
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--step", type=float, default=2.5, help="metres between poses along a corridor")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    rows = []
    for preset in args.presets.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            row = run(preset, seed, args.step)
            rows.append(row)
            print(row, flush=True)
    cols = ["preset", "seed", "lines", "given", "right", "wrong", "unlisted", "missed"]
    print(markdown_table(cols, [[r[c] for c in cols] for r in rows]))
    if args.json:
        write_json(args.json, {"machine": machine(), "step_m": args.step, "rows": rows})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
