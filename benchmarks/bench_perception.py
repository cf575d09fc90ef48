"""Perception benchmark: every stage of a key frame with the FULL-SIZE architectures.

Random weights of the real architectures cost the same FLOPs as trained ones (DESIGN.md
§4): SigLIP base patch16-224, SegFormer-b0 (512x512, 150 ADE20K classes), docTR
db_mobilenet_v3_large + crnn_mobilenet_v3_small, and rapidocr-onnxruntime (its shipped
models). Three 640x480 cameras from the simulator (or the test corridors if the simulator
is not installed), every frame set forced to be a key frame.

    naive:          each camera through each model on its own, stages one after another, OCR
                    on the whole images, SegFormer's 150 logit planes upsampled to image size
                    before the argmax (transformers' post-processing)
    optimized:      cameras batched in one forward pass, argmax at SegFormer's 1/4 output
                    then the labels enlarged (perception.segmentation_upsample: labels), OCR
                    only inside the segmentation's signboard/poster regions
                    (perception.ocr_regions: segmentation), OCR || vanishing points + zones
    optimized-full: batched cameras, labels enlarged, segmentation || OCR of the whole images
                    on two threads (the defaults: what perception does without ocr_regions)
    optimized-full and optimized run SigLIP and SegFormer in bfloat16 where the CPU computes
    it natively (AMX/AVX512-BF16; the robot's GPU config runs them in float16), else float32

The ladder (``LADDER``) adds one optimisation at a time from naive to the shipped defaults
(optimized-full) and on to optimized, so each optimisation's own gain is a row of its own,
named algorithmic (less work), scheduling (the same work overlapped or batched) or precision.

All configurations share the models and are interleaved key frame by key frame.

SegFormer runs at full cost, but random weights give meaningless masks (text regions would
be anywhere or nowhere), so the masks handed on are the simulator's ground-truth labels:
what a trained SegFormer-ADE20K is expected to find ('signboard, sign', 'poster'). Every
configuration gets the same masks, so vanishing points and zones do the same work too.

    .venv/bin/python benchmarks/bench_perception.py [--reps 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
from common import machine, markdown_table, percentile, write_json

from iros.shared.messages import CameraImage, FrameSet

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


def half_dtype() -> str:
    """bfloat16 where this CPU computes it natively (AMX / AVX512-BF16), else float32: the
    "half precision where the device supports it" of the optimized paths (the robot's GPU
    config, deploy/config/robot.yaml, runs SigLIP and SegFormer in float16)."""
    import torch

    native = getattr(torch.ops.mkldnn, "_is_mkldnn_bf16_supported", None)
    return "bfloat16" if native is not None and native() else "float32"


def build_models():  # -> {dtype: encoder}, {(segmentation_upsample, dtype): segmenter}, doctr, rapidocr
    import copy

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
    segformer = SegformerForSemanticSegmentation(SegformerConfig(num_labels=150)).eval()  # b0 defaults
    processor = SegformerImageProcessor(size={"height": 512, "width": 512})
    encoders, segmenters = {}, {}
    for dtype in sorted({"float32", half_dtype()}):
        torch_dtype = getattr(torch, dtype)
        sig = siglip if dtype == "float32" else copy.deepcopy(siglip).to(torch_dtype)
        seg = segformer if dtype == "float32" else copy.deepcopy(segformer).to(torch_dtype)
        encoders[dtype] = SiglipEncoder(sig, SiglipImageProcessor(), None, "cpu", torch_dtype)
        # One model, both ways to bring its masks to image size (perception.segmentation_upsample).
        for upsample in ("logits", "labels"):
            segmenter = SegformerSegmenter(seg, processor, "cpu", torch_dtype, upsample)
            segmenters[(upsample, dtype)] = SimMasksAfterSegformer(segmenter)
    doctr = DoctrReader.build("db_mobilenet_v3_large", "crnn_mobilenet_v3_small", weights=None)
    return encoders, segmenters, doctr, RapidOcrReader()


class SimMasksAfterSegformer:
    """SegFormer's full forward pass (the cost), then the simulator's label masks (the content)."""

    name = "segformer"

    def __init__(self, segformer: Any) -> None:
        self.segformer = segformer

    def segment(
        self, images: Sequence[np.ndarray], cameras: Sequence[CameraImage]
    ) -> list[np.ndarray | None]:
        masks = self.segformer.segment(images, cameras)
        out: list[np.ndarray | None] = []
        for camera, mask in zip(cameras, masks, strict=True):
            labels = camera.labels.to_numpy() if camera.labels is not None else None
            same = labels is not None and mask is not None and labels.shape == mask.shape
            out.append(labels if same else mask)
        return out


PAPER_ORIN_MS: dict[str, str] = {  # the paper's Jetson Orin NX 16 GB figures (a different machine)
    "segmentation": "301",
    "ocr": "383",
    "description": "4.1",
    "total": "700-900 (System One, with matching)",
}

# The ladder: (step, what it adds, kind, perception.batch_cameras, perception.parallel_stages,
# perception.segmentation_upsample, perception.ocr_regions, model dtype: "half" = half_dtype()).
LADDER: tuple[tuple[str, str, str, bool, bool, str, str, str], ...] = (
    ("naive", "each camera alone, stages in sequence, logits upsampled, whole-image OCR, float32",
     "baseline", False, False, "logits", "full", "float32"),
    ("batched", "+ cameras in one forward pass (perception.batch_cameras)",
     "scheduling", True, False, "logits", "full", "float32"),
    ("labels", "+ argmax at 1/4, labels enlarged (perception.segmentation_upsample: labels)",
     "algorithmic", True, False, "labels", "full", "float32"),
    ("optimized-full-fp32", "+ segmentation and OCR in parallel, two threads (perception.parallel_stages)",
     "scheduling", True, True, "labels", "full", "float32"),
    ("optimized-full", "+ bfloat16 where native (perception.*_model.dtype): the shipped defaults",
     "precision", True, True, "labels", "full", "half"),
    ("optimized", "+ OCR only in segmentation's sign regions (perception.ocr_regions: segmentation; "
     "not the default)", "algorithmic", True, True, "labels", "segmentation", "half"),
)  # fmt: skip
DEFAULTS = "optimized-full"  # what PerceptionSettings ships (ocr_regions: full)
# name -> (ocr, batched cameras, parallel stages, torch intra-op threads, perception.ocr_regions,
# perception.segmentation_upsample, model dtype)
CONFIGS: dict[str, tuple[str, bool, bool, int, str, str, str]] = {
    f"{ocr}/{step}": (ocr, batch, parallel, 2, regions, upsample, dtype)
    for ocr in ("doctr", "rapidocr")
    for step, _what, _kind, batch, parallel, upsample, regions, dtype in LADDER
}
VARIANTS: dict[str, str] = {
    "optimized-full": "the shipped defaults: batched cameras, bf16 where native, labels enlarged, "
    "segmentation || whole-image OCR",
    "optimized": "optimized-full + OCR only in segmentation regions || zones",
}


def run_once(perception, frame: FrameSet, times: dict[str, list[float]]) -> None:
    perception.key_frame = None  # force a key frame: every stage runs
    scene = perception.process(frame).scene
    assert scene is not None
    for stage in STAGES:
        times[stage].append(scene.latency_ms.get(stage, 0.0))


def stage_rows(naive: dict[str, list[float]], fast: dict[str, list[float]]) -> list[list[object]]:
    rows: list[list[object]] = []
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
                PAPER_ORIN_MS.get(stage, "-"),
            ]
        )
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=3, help="timed key frames per configuration")
    parser.add_argument("--json")
    args = parser.parse_args()

    import torch

    from iros.perception.pipeline import Perception
    from iros.shared.config.perception import PerceptionSettings

    t0 = time.perf_counter()
    encoders, segmenters, doctr, rapid = build_models()
    half = half_dtype()
    readers = {"doctr": doctr, "rapidocr": rapid}
    frames = frame_sets(4)
    default_threads = torch.get_num_threads()
    print(f"models built in {time.perf_counter() - t0:.1f} s; {machine()}", flush=True)
    pipelines = {}
    skipped = {f"{o}/optimized-full-fp32" for o in readers} if half == "float32" else set()
    for name, (ocr_name, batch, parallel, _threads, regions, upsample, dtype) in CONFIGS.items():
        if name in skipped:
            continue  # no native half precision here: optimized-full is float32 already
        dtype = half if dtype == "half" else dtype
        settings = PerceptionSettings(
            batch_cameras=batch,
            parallel_stages=parallel,
            ocr=ocr_name,
            ocr_regions=regions,
            segmentation="segformer",
            segmentation_upsample=upsample,
        )
        pipelines[name] = Perception(
            encoders[dtype], segmenters[(upsample, dtype)], readers[ocr_name], settings, time.perf_counter
        )
    results: dict[str, dict[str, list[float]]] = {name: {s: [] for s in STAGES} for name in pipelines}
    order = list(pipelines)
    try:
        for rep in range(args.reps + 1):  # rep 0 is the warm-up: first-call allocations, ORT sessions
            # interleaved, the order alternating, so load from other processes hits every config alike
            for name in order if rep % 2 == 0 else order[::-1]:
                torch.set_num_threads(CONFIGS[name][3])
                sink: dict[str, list[float]] = {s: [] for s in STAGES} if rep == 0 else results[name]
                run_once(pipelines[name], frames[rep % len(frames)], sink)
            torch.set_num_threads(default_threads)
            print(f"  rep {rep}/{args.reps} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    finally:
        for p in pipelines.values():
            p.close()

    headers = [
        "stage (3 cameras)",
        "naive median ms",
        "naive p95",
        "optimized median ms",
        "optimized p95",
        "naive / optimized",
        "paper Orin NX ms (other machine)",
    ]
    summary: dict[str, dict[str, float]] = {}
    for name, times in results.items():
        summary[name] = {f"{s}_median_ms": float(np.median(v)) for s, v in times.items()}
        summary[name] |= {f"{s}_p95_ms": percentile(v, 0.95) for s, v in times.items()}
    for ocr_name in ("doctr", "rapidocr"):
        label = "docTR db_mobilenet_v3_large + crnn_mobilenet_v3_small" if ocr_name == "doctr" else "rapidocr"
        for variant, note in VARIANTS.items():
            print(
                f"\n### Key frame, SigLIP-base + SegFormer-b0 (512x512) + {label}: naive (per camera, "
                f"stages in sequence, whole-image OCR, logits upsampled) vs {variant} ({note}); "
                f"torch x{default_threads}, n={args.reps}, random weights, CPU\n"
            )
            naive, fast = results[f"{ocr_name}/naive"], results[f"{ocr_name}/{variant}"]
            print(markdown_table(headers, stage_rows(naive, fast)))
    ladder: dict[str, list[dict[str, Any]]] = {}
    for ocr_name in ("doctr", "rapidocr"):
        naive_ms = float(np.median(results[f"{ocr_name}/naive"]["total"]))
        prev_ms, rows = naive_ms, []
        ladder[ocr_name] = []
        for step, what, kind, *_ in LADDER:
            name = f"{ocr_name}/{step}"
            if name not in results:
                continue
            ms = float(np.median(results[name]["total"]))
            note = what
            if step == "optimized-full" and f"{ocr_name}/optimized-full-fp32" not in results:
                # no native half precision: this step is the parallel stages alone, in float32
                kind, note = (
                    "scheduling",
                    next(w for st, w, *_ in LADDER if st == "optimized-full-fp32")
                    + ("; the shipped defaults (no native bf16 on this CPU: float32, no precision step)"),
                )
            ladder[ocr_name].append(
                {"step": step, "what": note, "kind": kind, "total_median_ms": ms,
                 "step_gain": prev_ms / ms, "vs_naive": naive_ms / ms}
            )  # fmt: skip
            rows.append([step, note, kind, ms, f"{prev_ms / ms:.2f}x", f"{naive_ms / ms:.2f}x"])
            prev_ms = ms
        print(f"\n### Each optimisation's own gain, {ocr_name}: the ladder from naive to the defaults\n")
        print(
            markdown_table(
                ["step", "what it adds", "kind", "key frame p50 ms", "gain of this step", "naive / this"],
                rows,
            )
        )
    print(
        "\n(optimized-full overlaps segmentation and ocr, optimized overlaps ocr and vp_zones, so "
        "their total is less than the sum of the stages; masks: the simulator's labels after "
        "SegFormer's forward pass, see the script's docstring)"
    )
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    write_json(
        args.json,
        {
            "machine": machine(),
            "reps": args.reps,
            "torch_threads_default": default_threads,
            "half_dtype": half,
            "defaults": DEFAULTS,
            "ladder": ladder,
            "configs": {k: list(v) for k, v in CONFIGS.items()},
            "paper_orin_ms": PAPER_ORIN_MS,
            "summary": summary,
            "results": results,
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
