"""Time to first token of Additional Thinking with and without prefix-cache reuse (CPU).

A random Gemma3 with the text tower of google/gemma-3-270m (18 layers, hidden 640: the
smallest released Gemma3, real 262k vocabulary; a small vision tower) thinks on a T-junction
scene with three camera images and the rule-based table in its
prompt, through the real classes and Gemma3's real tokenizer. "cold" prefills the whole
prompt each think; "reused" prefills the static prefix (system prompt + goal + table + views
heading) once per trip and copies its KV cache per think. The modes alternate think by think
(ABBA); the ratio is the median of the paired cold / reused ratios. Each dtype in --dtypes
is one such run (float32 first: the target; bfloat16 where the CPU has bf16 matrix units).
``--model toy`` is the earlier hidden-512 6-layer model, whose 262k-vocabulary projection
outweighs its layers.

``--tokens-per-image`` (default 256, Gemma3-4B's count per image; 16 was the earlier, lighter
workload) sets how many image tokens each of the three cameras adds to the per-think suffix:
with the 4B's token counts the prompt splits into prefix and suffix as the 4B's does, so the
cold / reused ratio measured here on the 270M tower is printed as the **estimate** for the 4B
(prefill cost per token scaled alike; the 4B's SigLIP-400M vision tower, which both modes
pay, is left out: it would lower the 4B's ratio further). Not a 4B measurement.
Prints a Markdown table. Needs the tokenizer: services/reasoner/fetch_tokenizer.sh.

    .venv/bin/python benchmarks/bench_reasoner.py [--repeats 5] [--budget 24] [--dtypes float32]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine, percentile, write_json

ROOT = Path(__file__).resolve().parents[1]
TOKENIZER = ROOT / ".cache" / "gemma3-tokenizer"
PATCH_SIZE, TOKENS_PER_IMAGE = 8, 256  # Gemma3-4B: 256 image tokens per image


def image_size_for(tokens_per_image: int) -> int:
    """The tiny vision tower's input side giving ``tokens_per_image`` after Gemma3's pooling."""
    import math

    side = math.isqrt(tokens_per_image)
    if side * side != tokens_per_image:
        raise SystemExit(f"--tokens-per-image must be a square (16, 64, 256), got {tokens_per_image}")
    return max(64, PATCH_SIZE * side)


MODELS = {
    "gemma3-270m": "text tower of google/gemma-3-270m (18 layers, hidden 640)",
    "toy": "toy text tower (6 layers, hidden 512)",
}


def build_config(model: str, tokens_per_image: int = TOKENS_PER_IMAGE) -> Any:
    from transformers import Gemma3Config

    from iros.reasoner.random_model import gemma3_270m_text_kwargs, tiny_gemma3_config

    if model == "toy":
        config = tiny_gemma3_config(layers=6, hidden=512, heads=4, kv_heads=2, head_dim=128)
    else:
        tiny = tiny_gemma3_config()
        config = Gemma3Config(
            text_config=gemma3_270m_text_kwargs(),
            vision_config=tiny.vision_config.to_dict(),
            image_token_index=tiny.image_token_index,
            boi_token_index=tiny.boi_token_index,
            eoi_token_index=tiny.eoi_token_index,
        )
    config.vision_config.image_size = image_size_for(tokens_per_image)
    config.vision_config.patch_size = PATCH_SIZE
    config.mm_tokens_per_image = tokens_per_image
    return config


def measure(loaded: Any, repeats: int, budget: int) -> dict[str, Any]:
    """ABBA-interleaved cold and reused thinks on the same requests."""
    import numpy as np

    from iros.reasoner.backends import VLMBackend
    from iros.reasoner.random_model import junction_think_request
    from iros.shared.config import ReasonerSettings

    rng = np.random.default_rng(0)
    modes = {"cold": False, "reused": True}
    backends = {
        mode: VLMBackend(ReasonerSettings(backend="gemma3", token_budget=budget, prefix_cache=reuse), loaded)
        for mode, reuse in modes.items()
    }
    for backend in backends.values():  # warm-up (and, when reusing, the trip's one prefill)
        backend.think_result(junction_think_request(0, rng, width=320, height=240))
    results: dict[str, list[Any]] = {mode: [] for mode in modes}
    order = list(modes)
    for i in range(repeats):
        # Interleaved, the order alternating (ABBA), so that load from other processes (and
        # whatever the previous think left in the caches) hits both alike; both modes think on
        # the same request.
        request = junction_think_request(i + 1, rng, width=320, height=240)
        for mode in order if i % 2 == 0 else order[::-1]:
            results[mode].append(backends[mode].think_result(request))
        print(f"  think {i + 1}/{repeats}", file=sys.stderr, flush=True)
    # Each cold think and the reused one next to it saw about the same load: the median of
    # these paired ratios moves less with load drifting over the run than a ratio of medians.
    pairs = zip(results["cold"], results["reused"], strict=True)
    paired = [c.stats.ttft_s / r.stats.ttft_s for c, r in pairs]
    return {"results": results, "paired": paired}


def summarise(runs: list[Any]) -> dict[str, float]:
    ttfts = [r.stats.ttft_s * 1000 for r in runs]
    return {
        "ttft_median_ms": statistics.median(ttfts),
        "ttft_p95_ms": percentile(ttfts, 0.95),
        "ttft_min_ms": min(ttfts),
        "total_median_ms": statistics.median(r.stats.total_s * 1000 for r in runs),
        "tokens_median": statistics.median(r.stats.tokens for r in runs),
        "tokens_per_s_median": statistics.median(r.stats.tokens_per_s for r in runs),
        "prompt_tokens": runs[0].stats.prompt_tokens,
        "reused_prefix_tokens": runs[0].stats.reused_prefix_tokens,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--budget", type=int, default=24)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--model", choices=sorted(MODELS), default="gemma3-270m")
    parser.add_argument(
        "--dtypes", default="float32,bfloat16", help="comma-separated; the first is the target"
    )
    parser.add_argument("--tokens-per-image", type=int, default=TOKENS_PER_IMAGE)
    parser.add_argument("--tokenizer", type=Path, default=TOKENIZER)
    parser.add_argument("--json")
    args = parser.parse_args()
    if not (args.tokenizer / "tokenizer.json").is_file():
        print(
            f"no Gemma3 tokenizer in {args.tokenizer}; run services/reasoner/fetch_tokenizer.sh",
            file=sys.stderr,
        )
        return 2
    dtypes = [d.strip() for d in args.dtypes.split(",") if d.strip()]
    if not dtypes or any(d not in ("float32", "bfloat16") for d in dtypes):
        print(f"--dtypes {args.dtypes!r}: use float32 and/or bfloat16", file=sys.stderr)
        return 2

    import torch

    from iros.reasoner.loading import LoadedVLM
    from iros.reasoner.random_model import gemma3_processor, random_gemma3

    torch.set_num_threads(args.threads)
    started = time.perf_counter()
    tpi = args.tokens_per_image
    model = random_gemma3(build_config(args.model, tpi))
    processor = gemma3_processor(args.tokenizer, image_size=image_size_for(tpi), tokens_per_image=tpi)
    print(f"model built in {time.perf_counter() - started:.1f} s", file=sys.stderr, flush=True)

    by_dtype: dict[str, Any] = {}
    for dtype in dtypes:
        model = model.to(getattr(torch, dtype))
        loaded = LoadedVLM(
            model=model, processor=processor, directory=args.tokenizer, device="cpu", dtype=dtype
        )
        run = measure(loaded, args.repeats, args.budget)
        by_dtype[dtype] = {
            "summary": {mode: summarise(runs) for mode, runs in run["results"].items()},
            "ttft_ratio_median": statistics.median(run["paired"]),
            "ttft_ratios_paired": run["paired"],
        }
        s = by_dtype[dtype]["summary"]
        by_dtype[dtype]["ttft_ratio_of_medians"] = s["cold"]["ttft_median_ms"] / s["reused"]["ttft_median_ms"]

    print(
        f"Additional Thinking on a random Gemma3 ({MODELS[args.model]}, real 262k vocabulary, "
        f"{tpi} tokens per image), CPU x{args.threads} thread, budget {args.budget}, "
        f"median of {args.repeats}\n"
    )
    header = (
        "dtype",
        "prefix",
        "prompt tokens",
        "reused tokens",
        "TTFT ms (median)",
        "TTFT ms (min)",
        "total ms",
    )
    print("| " + " | ".join(header) + " | tokens | tokens/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for dtype, res in by_dtype.items():
        for mode, s in res["summary"].items():
            print(
                f"| {dtype} | {mode} | {s['prompt_tokens']} | {s['reused_prefix_tokens']} | "
                f"{s['ttft_median_ms']:.1f} | {s['ttft_min_ms']:.1f} | {s['total_median_ms']:.1f} | "
                f"{s['tokens_median']:.0f} | {s['tokens_per_s_median']:.1f} |"
            )
    for dtype, res in by_dtype.items():
        print(
            f"\n{dtype}: TTFT ratio cold / reused {res['ttft_ratio_median']:.2f}x, median of "
            f"{len(res['ttft_ratios_paired'])} interleaved pairs (ratio of the medians "
            f"{res['ttft_ratio_of_medians']:.2f}x; target >= 3x, float32)"
        )
    first = by_dtype[dtypes[0]]
    s0 = first["summary"]["reused"]  # the cold summary reuses nothing
    bound = s0["prompt_tokens"] / max(s0["prompt_tokens"] - s0["reused_prefix_tokens"], 1)
    estimate = (
        f"\n**Gemma3-4B, estimated (not measured):** {first['ttft_ratio_median']:.2f}x cold / reused, "
        f"the ratio above at the 4B's token counts ({tpi} per image: {s0['prompt_tokens']} prompt "
        f"tokens, {s0['reused_prefix_tokens']} reused; by token count at most {bound:.2f}x), assuming "
        "the 4B's prefill cost per token scales alike; its vision tower, paid by both modes, would "
        "lower it."
        if tpi == 256
        else f"\n({tpi} tokens per image is not the 4B's 256: no 4B estimate from this run)"
    )
    print(estimate)
    if args.json:
        first = by_dtype[dtypes[0]]
        write_json(
            args.json,
            {
                "machine": machine(),
                "model": args.model,
                "model_description": MODELS[args.model],
                "threads": args.threads,
                "budget": args.budget,
                "repeats": args.repeats,
                "dtype": dtypes[0],
                "tokens_per_image": tpi,
                "estimate_4b": {
                    "ttft_ratio": first["ttft_ratio_median"] if tpi == 256 else None,
                    "token_bound": bound,
                    "note": "estimated from the 270M tower at the 4B's token counts, not measured",
                },
                # the target's figures at the top level (the report reads these)
                "summary": first["summary"],
                "ttft_ratio_median": first["ttft_ratio_median"],
                "ttft_ratio_of_medians": first["ttft_ratio_of_medians"],
                "ttft_ratios_paired": first["ttft_ratios_paired"],
                "by_dtype": by_dtype,
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
