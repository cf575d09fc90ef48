"""Time to first token of Additional Thinking with and without prefix-cache reuse (CPU).

A small random Gemma3 (the real architecture classes, Gemma3's real tokenizer, hidden 512,
6 layers) thinks on a T-junction scene with three camera images and the rule-based table
in its prompt. "cold" prefills the whole prompt each think; "reused" prefills the static
prefix (system prompt + goal + table + views heading) once per trip and copies its KV cache
per think. The modes alternate think by think (ABBA); the ratio is the median of the paired
cold / reused ratios.
Prints a Markdown table. Needs the tokenizer: services/reasoner/fetch_tokenizer.sh.

    .venv/bin/python benchmarks/bench_reasoner.py [--repeats 5] [--budget 24]
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
TOKENIZER = ROOT / ".cache" / "gemma3-tokenizer"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--budget", type=int, default=24)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--tokenizer", type=Path, default=TOKENIZER)
    parser.add_argument("--json")
    args = parser.parse_args()
    if not (args.tokenizer / "tokenizer.json").is_file():
        print(
            f"no Gemma3 tokenizer in {args.tokenizer}; run services/reasoner/fetch_tokenizer.sh",
            file=sys.stderr,
        )
        return 2

    import numpy as np
    import torch

    from iros.reasoner.backends import VLMBackend
    from iros.reasoner.loading import LoadedVLM
    from iros.reasoner.random_model import (
        gemma3_processor,
        junction_think_request,
        random_gemma3,
        tiny_gemma3_config,
    )
    from iros.shared.config import ReasonerSettings
    from iros.shared.messages import ThinkRequest

    torch.set_num_threads(args.threads)
    image_size, tokens_per_image = 64, 16
    config = tiny_gemma3_config(layers=6, hidden=512, heads=4, kv_heads=2, head_dim=128)
    config.vision_config.image_size = image_size
    config.vision_config.patch_size = 8
    config.mm_tokens_per_image = tokens_per_image
    model = random_gemma3(config)
    processor = gemma3_processor(args.tokenizer, image_size=image_size, tokens_per_image=tokens_per_image)
    loaded = LoadedVLM(
        model=model, processor=processor, directory=args.tokenizer, device="cpu", dtype="float32"
    )

    rng = np.random.default_rng(0)

    def request(i: int) -> ThinkRequest:
        return junction_think_request(i, rng, width=320, height=240)

    modes = {"cold": False, "reused": True}
    backends = {
        mode: VLMBackend(
            ReasonerSettings(backend="gemma3", token_budget=args.budget, prefix_cache=reuse), loaded
        )
        for mode, reuse in modes.items()
    }
    for backend in backends.values():
        backend.think_result(request(0))  # warm-up (and, when reusing, the trip's one prefill)
    results: dict[str, list[Any]] = {mode: [] for mode in modes}
    order = list(modes)
    for i in range(args.repeats):
        # Interleaved, the order alternating (ABBA), so that load from other processes (and
        # whatever the previous think left in the caches) hits both alike; both modes think on
        # the same request.
        for mode in order if i % 2 == 0 else order[::-1]:
            results[mode].append(backends[mode].think_result(request(i + 1)))
    # Each cold think and the reused one next to it saw about the same load: the median of
    # these paired ratios moves less with load drifting over the run than a ratio of medians.
    pairs = zip(results["cold"], results["reused"], strict=True)
    paired = [c.stats.ttft_s / r.stats.ttft_s for c, r in pairs]
    rows = []
    ttft: dict[str, float] = {}
    for mode, runs in results.items():
        t = statistics.median(r.stats.ttft_s for r in runs)
        ttft[mode] = t
        s = runs[0].stats
        rows.append(
            f"| {mode} | {s.prompt_tokens} | {s.reused_prefix_tokens} | {t * 1000:.1f} | "
            f"{min(r.stats.ttft_s for r in runs) * 1000:.1f} | "
            f"{statistics.median(r.stats.total_s for r in runs) * 1000:.1f} | "
            f"{statistics.median(r.stats.tokens for r in runs):.0f} | "
            f"{statistics.median(r.stats.tokens_per_s for r in runs):.1f} |"
        )
    print(
        f"Additional Thinking on a random Gemma3 (6 layers, hidden 512, real 262k vocabulary), "
        f"CPU x{args.threads} thread, budget {args.budget}, median of {args.repeats}\n"
    )
    header = ("prefix", "prompt tokens", "reused tokens", "TTFT ms (median)", "TTFT ms (min)", "total ms")
    print("| " + " | ".join(header) + " | tokens | tokens/s |")
    print("|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print(
        f"\nTTFT ratio cold / reused: {statistics.median(paired):.2f}x, median of {len(paired)} interleaved "
        f"pairs (ratio of the medians {ttft['cold'] / ttft['reused']:.2f}x; target >= 3x)"
    )
    if args.json:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from common import machine, percentile, write_json

        summary = {}
        for mode, runs in results.items():
            ttfts = [r.stats.ttft_s * 1000 for r in runs]
            summary[mode] = {
                "ttft_median_ms": statistics.median(ttfts),
                "ttft_p95_ms": percentile(ttfts, 0.95),
                "ttft_min_ms": min(ttfts),
                "total_median_ms": statistics.median(r.stats.total_s * 1000 for r in runs),
                "tokens_median": statistics.median(r.stats.tokens for r in runs),
                "tokens_per_s_median": statistics.median(r.stats.tokens_per_s for r in runs),
                "prompt_tokens": runs[0].stats.prompt_tokens,
                "reused_prefix_tokens": runs[0].stats.reused_prefix_tokens,
            }
        write_json(
            args.json,
            {
                "machine": machine(),
                "threads": args.threads,
                "budget": args.budget,
                "repeats": args.repeats,
                "summary": summary,
                "ttft_ratio_median": statistics.median(paired),
                "ttft_ratio_of_medians": ttft["cold"] / ttft["reused"],
                "ttft_ratios_paired": paired,
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
