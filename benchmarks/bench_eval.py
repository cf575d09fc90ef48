"""How much faster than real time the lockstep evaluation runs, per configuration.

    .venv/bin/python benchmarks/bench_eval.py [--seconds 30] [--preset tiny]

One short episode per configuration (modelled latencies, offline defaults) on one worker;
prints a Markdown table of simulated seconds per wall second and where the wall time went.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    from iros.camera.sim.building import make_building
    from iros.eval.episode import EpisodeSpec, run_episode
    from iros.eval.runner import load_cores
    from iros.eval.settings import VARIANTS, EvalSettings
    from iros.shared.config import load_config

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per episode")
    parser.add_argument("--preset", default="tiny")
    parser.add_argument("--goal", default="306")
    parser.add_argument("--variants", default="vlm_only,vlm_kfc,iros")
    args = parser.parse_args()

    config = load_config("configs/offline.yaml" if os.path.exists("configs/offline.yaml") else None)
    started = time.perf_counter()
    cores = load_cores(config)
    load_s = time.perf_counter() - started
    settings = EvalSettings(time_limit_s=args.seconds, time_limit_s_per_m=0.0)
    print(f"cores loaded in {load_s:.1f} s; {args.preset}/{args.goal}, {args.seconds:g} s simulated each\n")
    print("| configuration | sim s | wall s | sim s per wall s | key frames | OCR ms p50 | decisions |")
    print("|---|---|---|---|---|---|---|")
    for name in args.variants.split(","):
        spec = EpisodeSpec(args.preset, args.goal, 0, VARIANTS[name.strip()])
        record = run_episode(spec, cores, settings, make_building(args.preset))
        ocr = sorted(record.stage_ms.get("ocr", [])) or [float("nan")]
        keys = sum(f.is_key for f in record.frames)
        print(
            f"| {name} | {record.sim_time_s:.0f} | {record.wall_s:.1f} | "
            f"{record.sim_time_s / record.wall_s:.1f} | {keys} | {ocr[len(ocr) // 2]:.0f} | "
            f"{len(record.decisions)} |"
        )


if __name__ == "__main__":
    main()
