"""Decision latency of Additional Thinking on the full Gemma3-4B architecture (random weights).

Builds Gemma3ForConditionalGeneration with google/gemma-3-4b-it's architecture directly on
the GPU in bfloat16 (no 16 GB of CPU RAM, no download: random weights cost the same FLOPs as
trained ones), with Gemma3's real tokenizer and its 896 px / 256-token image processor, and
times thinks at the paper's budget of 150 tokens on three 640x480 camera images, with and
without prefix-cache reuse. The paper reports 17-19 s per System Two decision on a Jetson
Orin NX 16 GB. Prints a Markdown table; exits 2 with a message when there is no CUDA GPU.

    .venv/bin/python benchmarks/gpu_reasoner_4b.py [--repeats 3] [--budget 150]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOKENIZER = ROOT / ".cache" / "gemma3-tokenizer"
PAPER_S = (17.0, 19.0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--budget", type=int, default=150)
    parser.add_argument("--tokenizer", type=Path, default=TOKENIZER)
    parser.add_argument("--json")
    parser.add_argument(
        "--smoke",
        action="store_true",
        help="check this script on the CPU with a tiny config (no timing value)",
    )
    args = parser.parse_args()

    import torch

    if not args.smoke and not torch.cuda.is_available():
        print("gpu_reasoner_4b: no CUDA GPU visible to torch; run this on a GPU machine", file=sys.stderr)
        return 2
    if not (args.tokenizer / "tokenizer.json").is_file():
        print(
            f"no Gemma3 tokenizer in {args.tokenizer}; run services/reasoner/fetch_tokenizer.sh",
            file=sys.stderr,
        )
        return 2

    import numpy as np
    from transformers import Gemma3Config, Gemma3ForConditionalGeneration

    from iros.reasoner.backends import VLMBackend
    from iros.reasoner.loading import LoadedVLM
    from iros.reasoner.random_model import (
        TINY_IMAGE_SIZE,
        TINY_TOKENS_PER_IMAGE,
        gemma3_4b_config_kwargs,
        gemma3_processor,
        junction_think_request,
        tiny_gemma3_config,
    )
    from iros.shared.config import ReasonerSettings
    from iros.shared.messages import ThinkRequest

    device, dtype = ("cpu", torch.float32) if args.smoke else ("cuda", torch.bfloat16)
    config = tiny_gemma3_config() if args.smoke else Gemma3Config(**gemma3_4b_config_kwargs())
    image_size, image_tokens = (TINY_IMAGE_SIZE, TINY_TOKENS_PER_IMAGE) if args.smoke else (896, 256)
    started = time.perf_counter()
    torch.manual_seed(0)
    previous = torch.get_default_dtype()
    torch.set_default_dtype(dtype)  # weights are born in bfloat16 on the GPU: no 16 GB CPU copy
    with torch.device(device):
        model = Gemma3ForConditionalGeneration(config)
    torch.set_default_dtype(previous)
    model = model.to(dtype=dtype).eval()

    def sync() -> None:
        if device == "cuda":
            torch.cuda.synchronize()

    sync()
    build_s = time.perf_counter() - started
    params = sum(p.numel() for p in model.parameters()) / 1e9
    processor = gemma3_processor(args.tokenizer, image_size=image_size, tokens_per_image=image_tokens)
    dtype_name = str(dtype).removeprefix("torch.")
    loaded = LoadedVLM(
        model=model, processor=processor, directory=args.tokenizer, device=device, dtype=dtype_name
    )

    rng = np.random.default_rng(0)

    def request(i: int) -> ThinkRequest:
        return junction_think_request(i, rng, width=640, height=480)

    paper = f"{PAPER_S[0]:g}-{PAPER_S[1]:g}"
    rows = []
    summary: dict[str, dict[str, float]] = {}
    for mode, reuse in (("cold", False), ("reused", True)):
        settings = ReasonerSettings(backend="gemma3", token_budget=args.budget, prefix_cache=reuse)
        backend = VLMBackend(settings, loaded)
        backend.think(request(0))  # warm-up: CUDA kernels, and the trip's one prefix prefill
        sync()
        walls, stats = [], []
        for i in range(args.repeats):
            t0 = time.perf_counter()
            decision = backend.think(request(i + 1))
            sync()
            walls.append(time.perf_counter() - t0)
            stats.append(decision.stats)
        med = statistics.median
        summary[mode] = {
            "prompt_tokens": stats[0]["prompt_tokens"],
            "reused_prefix_tokens": stats[0]["reused_prefix_tokens"],
            "ttft_median_ms": med(s["ttft_s"] for s in stats) * 1000,
            "tokens_median": med(s["tokens"] for s in stats),
            "tokens_per_s_median": med(s["tokens_per_s"] for s in stats),
            "decision_median_s": med(walls),
            "decision_max_s": max(walls),
        }
        rows.append(
            f"| {mode} | {stats[0]['prompt_tokens']:.0f} | {stats[0]['reused_prefix_tokens']:.0f} | "
            f"{med(s['ttft_s'] for s in stats) * 1000:.0f} | {med(s['tokens'] for s in stats):.0f} | "
            f"{med(s['tokens_per_s'] for s in stats):.1f} | {med(walls):.2f} | {paper} |"
        )
    name = torch.cuda.get_device_name(0) if device == "cuda" else "CPU (smoke test, not a timing)"
    peak = torch.cuda.max_memory_allocated() / 2**30 if device == "cuda" else 0.0
    print(
        f"{'Tiny smoke-test' if args.smoke else 'Gemma3-4B'} architecture, random weights "
        f"({params:.2f} B parameters, built in {build_s:.1f} s), {dtype_name} on {name}, "
        f"budget {args.budget}, 3 cameras x {image_tokens} image tokens, median of "
        f"{args.repeats}; peak GPU memory {peak:.1f} GiB\n"
    )
    header = ("prefix", "prompt tokens", "reused tokens", "TTFT ms", "tokens", "tokens/s", "decision s")
    print("| " + " | ".join(header) + " | paper s (Orin NX) |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    if args.json:
        import json

        Path(args.json).write_text(
            json.dumps(
                {"device": name, "dtype": dtype_name, "budget": args.budget, "repeats": args.repeats,
                 "parameters_b": params, "peak_gpu_gib": peak, "paper_s": list(PAPER_S), "summary": summary,
                 "smoke": args.smoke},
                indent=2,
            )
        )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
