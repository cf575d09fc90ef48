"""Perception benchmark: every stage of a key frame with the FULL-SIZE architectures.

Random weights of the real architectures cost the same FLOPs as trained ones (DESIGN.md
§4): SigLIP base patch16-224, SegFormer-b0 (512x512, 150 ADE20K classes), docTR
db_mobilenet_v3_large + crnn_mobilenet_v3_small, and rapidocr-onnxruntime (its shipped
models). Three 640x480 cameras from the simulator (or the test corridors if the simulator
is not installed), every frame set forced to be a key frame.

    naive:     each camera through each model on its own, stages one after another
    optimized: cameras batched in one forward pass, segmentation || OCR on two threads

    .venv/bin/python benchmarks/bench_perception.py [--reps 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from common import machine, markdown_table, percentile, write_json

from iros.shared.messages import FrameSet

STAGES = ("encoder", "kfc", "segmentation", "vp_zones", "ocr", "description", "total")


def frame_sets(n: int) -> list[FrameSet]:
    try:
        from iros.camera.sim.building import make_building
        from iros.camera.sim.world import CameraRig, Pose, SimWorld

        building = make_building("tiny")
        world = SimWorld(building, building.start_pose, CameraRig.default())
        out = []
        for i in range(n):
            world.teleport(Pose(2.0 + 2.5 * i, 0.0, math.radians(5.0 * (i % 3 - 1))))
            out.append(world.frame_set(i, float(i)))
        return out
    except ImportError:
        from tests.perception.corridor_scenes import frame_set, junction

        return [frame_set(junction(), 1.0 + 2.0 * i, seq=i, width=640, height=480) for i in range(n)]


def build_models():  # -> encoder, segmenter, doctr, rapidocr
    import torch
    from transformers import (
        SegformerConfig,
        SegformerForSemanticSegmentation,
        SegformerImageProcessor,
        SiglipImageProcessor,
        SiglipVisionConfig,
        SiglipVisionModel,
    )

    from iros.perception.encoders import SiglipEncoder
    from iros.perception.ocr import DoctrReader, RapidOcrReader
    from iros.perception.segmentation import SegformerSegmenter

    torch.manual_seed(0)
    torch.set_grad_enabled(False)
    siglip = SiglipVisionModel(SiglipVisionConfig()).eval()  # the base patch16-224 defaults
    encoder = SiglipEncoder(siglip, SiglipImageProcessor(), None, "cpu", torch.float32)
    segformer = SegformerForSemanticSegmentation(SegformerConfig(num_labels=150)).eval()  # b0 defaults
    processor = SegformerImageProcessor(size={"height": 512, "width": 512})
    segmenter = SegformerSegmenter(segformer, processor, "cpu", torch.float32)
    doctr = DoctrReader.build("db_mobilenet_v3_large", "crnn_mobilenet_v3_small", weights=None)
    return encoder, segmenter, doctr, RapidOcrReader()


def run(perception, frames: list[FrameSet], reps: int) -> dict[str, list[float]]:
    times: dict[str, list[float]] = {s: [] for s in STAGES}
    perception.key_frame = None
    perception.process(frames[0])  # warm-up: first-call allocations, onnxruntime sessions
    for r in range(reps):
        perception.key_frame = None  # force a key frame: every stage runs
        scene = perception.process(frames[r % len(frames)]).scene
        assert scene is not None
        for stage in STAGES:
            times[stage].append(scene.latency_ms.get(stage, 0.0))
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--json")
    args = parser.parse_args()

    from iros.perception.pipeline import Perception
    from iros.shared.config.perception import PerceptionSettings

    t0 = time.perf_counter()
    encoder, segmenter, doctr, rapid = build_models()
    frames = frame_sets(4)
    print(f"models built in {time.perf_counter() - t0:.1f} s; {machine()}", flush=True)
    results: dict[str, dict[str, list[float]]] = {}
    for ocr_name, ocr in (("doctr", doctr), ("rapidocr", rapid)):
        for mode, batch in (("naive", False), ("optimized", True)):
            settings = PerceptionSettings(batch_cameras=batch, parallel_stages=batch, ocr=ocr_name)
            perception = Perception(encoder, segmenter, ocr, settings, time.perf_counter)
            results[f"{ocr_name}/{mode}"] = run(perception, frames, args.reps)
            perception.close()
            total = np.median(results[f"{ocr_name}/{mode}"]["total"])
            print(f"  {ocr_name}/{mode}: total median {total:.0f} ms", flush=True)

    headers = [
        "stage (3 cameras)",
        "naive median ms",
        "naive p95",
        "optimized median ms",
        "optimized p95",
        "naive / optimized",
    ]
    for ocr_name in ("doctr", "rapidocr"):
        naive, fast = results[f"{ocr_name}/naive"], results[f"{ocr_name}/optimized"]
        rows = []
        for stage in STAGES:
            n_med, f_med = float(np.median(naive[stage])), float(np.median(fast[stage]))
            rows.append(
                [
                    stage,
                    n_med,
                    percentile(naive[stage], 0.95),
                    f_med,
                    percentile(fast[stage], 0.95),
                    f"{n_med / f_med:.2f}x" if f_med > 0 else "-",
                ]
            )
        label = "docTR db_mobilenet_v3_large + crnn_mobilenet_v3_small" if ocr_name == "doctr" else "rapidocr"
        print(f"\n### Key frame, SigLIP-base + SegFormer-b0 + {label} (n={args.reps}, random weights, CPU)\n")
        print(markdown_table(headers, rows))
    print("\n(segmentation and ocr overlap in 'optimized', so total < the sum of the stages)")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    write_json(args.json, {"machine": machine(), "reps": args.reps, "results": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
