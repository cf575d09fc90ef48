"""Pure assembly of the combined benchmark report: targets, the System One table, the docs page.

Nothing here times anything: it turns the JSON each benchmark script writes into the targets
(each a ratio of ours against a baseline measured in the same run) and Markdown. Kept apart
from ``run_all.py`` so that tests/benchmarks can check it on hand-made numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

from common import markdown_table

Op = Literal["<=", ">="]

# The paper's Jetson Orin NX 16 GB figures: a different machine, a reference column only.
PAPER_ORIN_MS: dict[str, str] = {
    "segmentation": "301",
    "ocr": "383",
    "description": "4.1",
    "matching": "31.2",
    "system_one": "700-900",
}
PAPER_SYSTEM_TWO_S = (17.0, 19.0)
DEFAULTS = "optimized-full"  # bench_perception's configuration with the shipped perception settings
FRAME_PERIOD_MS = 1000.0 / 30.0


@dataclass(frozen=True)
class Target:
    """One claim of the issue: ``measured`` (a ratio) compared with ``threshold`` by ``op``."""

    name: str
    measured: float | None  # None: the benchmark did not run or gave no number
    op: Op
    threshold: float
    baseline: str  # what the ratio is taken against, measured in the same run
    detail: str = ""

    @property
    def passed(self) -> bool | None:
        if self.measured is None or math.isnan(self.measured):
            return None
        return self.measured <= self.threshold if self.op == "<=" else self.measured >= self.threshold

    @property
    def verdict(self) -> str:
        return {True: "PASS", False: "FAIL", None: "not run"}[self.passed]

    def as_dict(self) -> dict[str, Any]:
        return asdict(self) | {"passed": self.passed, "verdict": self.verdict}


def _get(data: Mapping[str, Any] | None, *path: str) -> Any:
    for key in path:
        if not isinstance(data, Mapping) or key not in data:
            return None
        data = data[key]
    return data


def targets(results: Mapping[str, Mapping[str, Any] | None]) -> list[Target]:
    """The four targets of the issue from the per-benchmark JSON (``results[name]``)."""
    out: list[Target] = []

    bus = _get(results.get("bus"), "results", "frame_set")
    detail = ""
    if bus:
        detail = (
            f"ours {bus['ours']['median_ms']:.3f} ms vs raw {bus['raw']['median_ms']:.3f} ms one-way "
            f"(p95 {bus['ours']['p95_ms']:.3f} vs {bus['raw']['p95_ms']:.3f})"
        )
    out.append(
        Target(
            "bus overhead for a FrameSet (ours / raw zenoh, one-way p50)",
            _get(bus, "ratio_median"),
            "<=",
            1.3,
            "raw eclipse-zenoh put/subscribe of the same bytes, interleaved",
            detail,
        )
    )

    perception = _get(results.get("perception"), "summary")
    for ocr in ("doctr", "rapidocr"):
        naive = _get(perception, f"{ocr}/naive", "total_median_ms")
        fast = _get(perception, f"{ocr}/{DEFAULTS}", "total_median_ms")
        ratio = naive / fast if naive and fast else None
        detail = f"naive {naive:.0f} ms vs {DEFAULTS} (shipped defaults) {fast:.0f} ms" if ratio else ""
        out.append(
            Target(
                f"key-frame System One path, {ocr}, shipped defaults (naive / {DEFAULTS}, p50)",
                ratio,
                ">=",
                2.0,
                "naive sequential per-camera path, interleaved",
                detail,
            )
        )

    kfc = results.get("kfc")
    gates = [(k, v) for k, v in (kfc or {}).items() if isinstance(v, Mapping) and "gate" in v]
    if gates:
        worst = max(gates, key=lambda kv: kv[1]["gate"]["median_ms"])
        name, gate = worst
        siglip = ""
        for dtype, sg in (_get(kfc, "siglip_640x480") or {}).items():
            siglip += (
                f"; SigLIP (the robot config's encoder, 224-pixel input) on this CPU, {dtype}: "
                f"{sg['gate']['median_ms']:.0f} ms = {sg['fraction_of_period_median']:.1f}x the period"
            )
        out.append(
            Target(
                "KFC gate per frame set / 30 fps period (offline encoder, p50)",
                gate["fraction_of_period_median"],
                "<=",
                0.10,
                f"the frame period at 30 fps ({FRAME_PERIOD_MS:.1f} ms)",
                f"{gate['gate']['median_ms']:.1f} ms at {name} (the slower resolution), "
                f"compare alone {gate['compare']['median_ms']:.2f} ms" + siglip,
            )
        )
    else:
        out.append(Target("KFC gate per frame set / 30 fps period", None, "<=", 0.10, "frame period"))

    reasoner = results.get("reasoner")
    detail = ""
    if _get(reasoner, "summary", "cold"):
        s = reasoner["summary"]  # type: ignore[index]
        cold, reused = s["cold"]["ttft_median_ms"], s["reused"]["ttft_median_ms"]
        detail = f"TTFT {cold:.0f} ms cold vs {reused:.0f} ms reused"
        estimate = _get(reasoner, "estimate_4b", "ttft_ratio")
        if estimate is not None:
            detail += f"; Gemma3-4B **estimated** from it (not measured): {estimate:.2f}x"
    tpi = _get(reasoner, "tokens_per_image")
    out.append(
        Target(
            "prefix reuse: time to first token on repeated thinks, 270M tower at "
            + (f"{tpi} image tokens per camera" if tpi else "the script's token counts")
            + (" (the 4B's)" if tpi == 256 else "")
            + " (cold / reused, p50)",
            _get(reasoner, "ttft_ratio_median"),
            ">=",
            3.0,
            "the same model and requests without prefix reuse, interleaved",
            detail,
        )
    )
    return out


def targets_table(items: Sequence[Target]) -> str:
    rows = [
        [t.name, "-" if t.measured is None else f"{t.measured:.2f}", f"{t.op} {t.threshold:g}", t.baseline,
         t.detail, f"**{t.verdict}**"]
        for t in items
    ]  # fmt: skip
    return markdown_table(["target", "measured", "wanted", "baseline (same run)", "numbers", "result"], rows)


def system_one_rows(
    perception: Mapping[str, Any] | None, matcher: Mapping[str, Any] | None, ocr: str = "doctr"
) -> list[list[Any]]:
    """Per stage, naive vs the shipped defaults (median ms), with the paper's Orin NX column; the
    key-frame path adds matching (MiniLM, sentence cache cold: every sentence new) to
    perception's total."""
    summary = _get(perception, "summary") or {}
    naive, fast = summary.get(f"{ocr}/naive"), summary.get(f"{ocr}/{DEFAULTS}")
    if not naive or not fast:
        return []
    match = _get(matcher, "structured_cold", "median_ms")
    rows: list[list[Any]] = []
    for stage in ("encoder", "kfc", "segmentation", "vp_zones", "ocr", "description"):
        n, f = naive[f"{stage}_median_ms"], fast[f"{stage}_median_ms"]
        rows.append([stage, n, f, _ratio(n, f), PAPER_ORIN_MS.get(stage, "-")])
    if match is not None:
        rows.append(["matching (MiniLM, cold cache)", match, match, "1.00x", PAPER_ORIN_MS["matching"]])
    n_total, f_total = naive["total_median_ms"], fast["total_median_ms"]
    if match is not None:
        n_total, f_total = n_total + match, f_total + match
    paper = PAPER_ORIN_MS["system_one"]
    rows.append(["**System One key frame**", n_total, f_total, _ratio(n_total, f_total), paper])
    return rows


def _ratio(a: float, b: float) -> str:
    return f"{a / b:.2f}x" if b > 0 else "-"


def system_one_table(perception: Mapping[str, Any] | None, matcher: Mapping[str, Any] | None) -> str:
    parts = []
    for ocr in ("doctr", "rapidocr"):
        rows = system_one_rows(perception, matcher, ocr)
        if rows:
            parts.append(f"OCR: {ocr}\n")
            parts.append(
                markdown_table(
                    ["stage (3 cameras)", "naive p50 ms", f"{DEFAULTS} (defaults) p50 ms",
                     f"naive / {DEFAULTS}", "paper, Orin NX ms (different machine)"],
                    rows,
                )
            )  # fmt: skip
            parts.append("")
    ladder = _get(perception, "ladder") or {}
    for ocr, steps in ladder.items():
        rows = [
            [s["step"], s["what"], s["kind"], s["total_median_ms"], f"{s['step_gain']:.2f}x",
             f"{s['vs_naive']:.2f}x"]
            for s in steps
        ]  # fmt: skip
        parts.append(
            f"Each optimisation's own gain, {ocr} (one added per row, key frame p50; matching not included)\n"
        )
        headers = ["step", "what it adds", "kind", "key frame p50 ms", "gain of this step", "naive / this"]
        parts.append(markdown_table(headers, rows))
        parts.append("")
    return "\n".join(parts) if parts else "(perception benchmark not run)"


def docs_page(
    *,
    command: str,
    date: str,
    machine: str,
    wall_s: float,
    items: Sequence[Target],
    system_one: str,
    sections: Sequence[tuple[str, str]],
    notes: str,
) -> str:
    """The whole docs/benchmarks.md."""
    passed = sum(t.passed is True for t in items)
    lines = [
        "# Benchmarks",
        "",
        "Generated by the one benchmark command; do not edit by hand (rerun it).",
        "",
        f"- command: `{command}`",
        f"- date: {date}",
        f"- machine: {machine}",
        f"- wall time of the whole run: {wall_s / 60:.1f} min",
        "",
        "Every ratio compares ours with a baseline measured in the same run, interleaved, so load "
        "from other processes on the machine hits both alike; absolute numbers move with that "
        "load, the ratios much less.",
        "",
        f"## Targets ({passed}/{len(items)} pass)",
        "",
        targets_table(items),
        "",
        "## System One per stage, full-size architectures (random weights)",
        "",
        "SigLIP-base patch16-224 on three 640x480 cameras, SegFormer-b0 at 512x512, docTR "
        "(db_mobilenet_v3_large + crnn_mobilenet_v3_small) or rapidocr, vanishing point + zones, "
        "description, all-MiniLM-L6-v2 matching. Naive: each camera on its own, stages in "
        "sequence, OCR on the whole images, SegFormer's 150 logit planes upsampled to image size "
        "before the argmax, float32. The headline is the **shipped defaults** (`optimized-full`: "
        "cameras batched, argmax at SegFormer's 1/4 output and the labels enlarged, segmentation "
        "|| whole-image OCR, SigLIP and SegFormer in bfloat16 where the CPU computes it natively; "
        "the robot's GPU config uses float16). `optimized` adds OCR only inside the "
        "segmentation's signboard/poster regions, which needs a trained segmenter and is not the "
        "default; the ladder tables give each optimisation's own gain, one per row (masks: the "
        "simulator's labels after SegFormer's full forward pass, as random weights segment "
        "nothing). The paper's column is a Jetson Orin NX 16 GB (GPU): a different machine, for "
        "reference only. Printed by `benchmarks/bench_perception.py` (the perception section below).",
        "",
        system_one,
        "",
    ]
    for title, body in sections:
        lines += [f"## {title}", "", body.strip(), ""]
    if notes.strip():
        lines += ["## Notes", "", notes.strip(), ""]
    return "\n".join(lines)


def notes(items: Sequence[Target], results: Mapping[str, Mapping[str, Any] | None]) -> str:
    """What the numbers mean, what was made faster, and why a target fails where it does."""
    perception = _get(results.get("perception"), "summary") or {}
    fast, fp32 = perception.get("rapidocr/optimized-full"), perception.get("rapidocr/optimized-full-fp32")
    half = ""
    if fast and fp32:
        half = (
            f"; SigLIP {fp32['encoder_median_ms'] / fast['encoder_median_ms']:.1f}x and SegFormer "
            f"{fp32['segmentation_median_ms'] / fast['segmentation_median_ms']:.1f}x faster than "
            "`optimized-full-fp32` in this run"
        )
    out = [
        "- **What was made faster.** The codec packs the frozen models' fields straight into msgpack "
        "(no `model_dump()` dict tree first; byte-identical output, checked by "
        "tests/benchmarks/test_codec_equivalence.py): see the codec before/after table in the bus "
        "section. Validation keeps the received JPEG `bytes` objects as they are (no copy). The KFC "
        "gate decodes each JPEG at libjpeg's 1/4 (the descriptor looks at 84x84; the exact size "
        "still comes from the JPEG header), runs the 84-pixel descriptor on the three cameras "
        "stacked (one OpenCV call per step) and compares all cameras in one pass: see the "
        "before/now column of the KFC table. Key frames batch the "
        "three cameras in one forward pass (`perception.batch_cameras`), run SigLIP and SegFormer "
        f"in bfloat16 where the CPU has native bf16 (`perception.*_model.dtype`{half}), take "
        "SegFormer's argmax at "
        "its 1/4 output and enlarge the labels (`perception.segmentation_upsample: labels`; naive "
        "upsamples 150 logit planes first, as transformers' post-processing does); `optimized` also "
        "reads text only inside the segmentation's signboard/poster regions "
        "(`perception.ocr_regions: segmentation`, OCR || vanishing points + zones), "
        "`optimized-full` is the defaults (segmentation || whole-image OCR, "
        "`perception.parallel_stages`). System Two reuses the KV cache of its static prefix "
        "(`reasoner.prefix_cache`).",
    ]
    by_name = {t.name.split(" (")[0]: t for t in items}
    bus = by_name.get("bus overhead for a FrameSet")
    frames = _get(results.get("bus"), "results", "frame_set")
    if bus is not None and bus.passed is False and frames:
        hop = frames["raw+hop"]["median_ms"] - frames["raw"]["median_ms"]
        codec = frames["raw+codec"]["median_ms"] - frames["raw"]["median_ms"]
        codec_costs = _get(results.get("bus"), "results", "codec", "frame_set") or {}
        cold = ""
        if "decode_after_idle" in codec_costs:
            us = {k: v["median_ms"] * 1000 for k, v in codec_costs.items()}
            cold = (
                f" Most of the codec's share is cold caches, not bytes: in process, a FrameSet "
                f"decodes in {us['decode']:.0f} µs back to back but {us['decode_after_idle']:.0f} µs "
                f"after 2 ms asleep (encode {us['encode']:.0f} vs {us['encode_after_idle']:.0f} µs), "
                "and a 183-byte Decision pays about the same as a 130 KB FrameSet. A message on the "
                "bus always meets cold caches; fewer instructions per message (a typed msgpack "
                "decoder such as msgspec instead of msgpack + pydantic) is the way down, a design "
                "change of the message layer, not made here."
            )
        runtime_us = (frames["ours"]["median_ms"] - frames["raw+codec"]["median_ms"]) * 1000
        allowance_us = frames["raw"]["median_ms"] * 300
        cold += (
            f" Even a free codec would not reach 1.3x by much: the runtime's own share (ours minus "
            f"raw+codec: the queue hop and its bookkeeping) is {runtime_us:.0f} µs of the "
            f"{allowance_us:.0f} µs allowance, which leaves {allowance_us - runtime_us:.0f} µs to "
            "encode, unpack (three JPEGs copied out of the payload) and validate a 130 KB message."
        )
        out.append(
            f"- **Bus: FAIL at {bus.measured:.2f}x.** Raw Zenoh moves a 130 KB FrameSet one way in "
            f"{frames['raw']['median_ms'] * 1000:.0f} µs here, so 1.3x leaves "
            f"{frames['raw']['median_ms'] * 300:.0f} µs for everything ours adds. The decomposition "
            f"measured in the same run: one queue hop (callback -> service thread, the runtime's "
            f"design) adds {hop * 1000:.0f} µs; the codec alone (encode + decode with full pydantic "
            f"validation, no runtime) adds {codec * 1000:.0f} µs; the whole runtime adds "
            f"{(frames['ours']['median_ms'] - frames['raw']['median_ms']) * 1000:.0f} µs. Validating "
            "every received message is the design contract (DESIGN.md: reject, count, never crash), "
            "so the remaining cost is the price of a validated, typed bus." + cold + " In absolute "
            "terms it is under 1 % of the 100 ms frame period at 10 Hz.",
        )
    kfc = by_name.get("KFC gate per frame set / 30 fps period")
    kfc_data = results.get("kfc") or {}
    slow = max(
        (v for v in kfc_data.values() if isinstance(v, Mapping) and "gate" in v),
        key=lambda v: v["gate"]["median_ms"],
        default=None,
    )
    if kfc is not None and slow is not None:
        verdict = "PASS" if kfc.passed else "FAIL"
        out.append(
            f"- **KFC gate: {verdict} at {kfc.measured:.0%} of the 33.3 ms period** (p50; p95 "
            f"{slow['fraction_of_period_p95']:.0%}). At 640x480 it is JPEG decoding at 1/4 "
            f"({slow['jpeg_decode']['median_ms']:.1f} ms for three cameras; libjpeg still "
            "entropy-decodes every coefficient, the floor of any gate on JPEG input; decoding the "
            "cameras on threads won ~10 % alone but lost under a 1 kHz frame burst), "
            f"the descriptor ({slow['encoder']['median_ms']:.1f} ms) and the compare "
            f"({slow['compare']['median_ms']:.2f} ms). Before (full-size decode, 224-pixel "
            f"descriptor, camera pairs compared one by one) the same frames took "
            f"{slow['before']['median_ms']:.1f} ms: {slow['before_over_gate']:.1f}x. The 84-pixel "
            "descriptor and the reduced decode change the scores a little (KFC keys on a simulator "
            "drive within one frame of the 224-pixel descriptor's); docs/results.md was regenerated "
            "with them. The margin to 10 % is "
            f"{FRAME_PERIOD_MS * 0.1 - slow['gate']['median_ms']:.1f} ms. The gate is CPU-bound JPEG "
            "decoding and pixel work, so its share of the period moves with the CPU it runs on (the "
            "machine line above); compare it between runs on the same machine only.",
        )
    summary = _get(results.get("perception"), "summary") or {}
    for t in items:
        if t.name.startswith("key-frame System One path") and t.passed is False:
            ocr = "doctr" if ", doctr" in t.name else "rapidocr"
            naive = _get(summary, f"{ocr}/naive", "total_median_ms")
            full = _get(summary, f"{ocr}/optimized", "total_median_ms")
            extra = (
                f" (`optimized`, OCR in sign regions only, not the default: {naive / full:.2f}x)"
                if naive and full
                else ""
            )
            out.append(
                f"- **{t.name.split(' (')[0]}: FAIL at {t.measured:.2f}x{extra}.** On a 2-core CPU "
                "shared with other work, batching three cameras buys little (each forward pass is "
                "already compute-bound) and two concurrent stages compete for the same two cores; the "
                "gain the design counts on is a GPU's (batched kernels, concurrent streams). The "
                "label upsampling removes most of SegFormer's post-processing; whole-image OCR, "
                "which the defaults keep, and SigLIP and SegFormer's forward passes are what is "
                "left (the ladder table gives each step's own gain)."
            )
    reuse = next((t for t in items if t.name.startswith("prefix reuse")), None)
    cold = _get(results.get("reasoner"), "summary", "cold")
    reasoner = results.get("reasoner") or {}
    if reuse is not None and cold:
        prompt, reused = cold["prompt_tokens"], _get(reasoner, "summary", "reused")
        kept = reused["reused_prefix_tokens"] if reused else 0
        bound = prompt / max(prompt - kept, 1)
        verdict = "PASS" if reuse.passed else "FAIL"
        bf16 = _get(reasoner, "by_dtype", "bfloat16")
        half = ""
        if bf16:
            b = bf16["summary"]
            half = (
                f" In bfloat16 (this CPU has AMX bf16 units) the same thinks take "
                f"{b['cold']['ttft_median_ms']:.0f} ms cold and {b['reused']['ttft_median_ms']:.0f} ms "
                f"reused ({bf16['ttft_ratio_median']:.2f}x): half precision is the bigger win here."
            )
        tpi = reasoner.get("tokens_per_image", 16)
        workload = (
            "the 4B's token counts (256 image tokens per camera), so the ratio is also the page's "
            "**estimate** for Gemma3-4B (not a measurement: it assumes the 4B's prefill cost per "
            "token scales alike, and leaves out the 4B's vision tower, which both modes pay and "
            "which would lower it)"
            if tpi == 256
            else f"{tpi} image tokens per camera, lighter than the 4B's 256: no 4B figure follows"
        )
        out.append(
            f"- **Prefix reuse: {verdict} at {reuse.measured:.2f}x** on "
            f"{reasoner.get('model_description', 'the benchmark model')}, float32, at {workload}. A "
            f"reused think still prefills its own suffix, {prompt - kept:.0f} of the {prompt:.0f} "
            "prompt tokens (three camera images through the vision tower, their image tokens, the "
            f"scene text), so by token count the ratio is bounded near {bound:.1f}x. The model is "
            "the smallest released Gemma3's text tower because its time goes where the real "
            "model's goes, into the layers. The earlier 3.3x was the same tower at 16 image tokens "
            "per camera, a prompt whose suffix is a third of the 4B's (`--tokens-per-image 16` "
            "reproduces it)." + half
        )
    gpu = results.get("gpu_reasoner_4b")
    if gpu is None:
        out.append(
            "- **System Two, Gemma3-4B:** `benchmarks/gpu_reasoner_4b.py` (CUDA, bf16, budget 150, "
            "decision latency against the paper's 17-19 s) needs a CUDA GPU; none was visible "
            "here, so it was skipped. `make bench` runs it on a GPU machine."
        )
    out.append(
        "- The SigLIP, SegFormer and OCR numbers use random weights of the full-size architectures: "
        "the same FLOPs as the trained models, so the timings hold; their outputs mean nothing. "
        "docTR's detector with random weights finds arbitrary boxes, so its recognition time is "
        "only indicative."
    )
    return "\n".join(out)
