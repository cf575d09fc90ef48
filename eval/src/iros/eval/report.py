"""An evaluation run's outputs: ``results.json``, ``results.md`` (tables) and PNG plots."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from iros.eval import plots
from iros.eval.metrics import Summary, paired_reduction, summarise
from iros.eval.records import EpisodeRecord
from iros.eval.settings import VARIANTS, EvalSettings

# The paper's headline figures (§6, abstract) for the side-by-side table.
PAPER = {
    "system_one_share": 0.536,
    "travel_time_reduction": 0.66,
    "turnover_recall": 1.0,  # per frame (Fig. 7's confusion matrix)
    "turnover_accuracy": 0.72,
    "false_positive_rate": 0.35,
    "success_iros": 0.675,
    "success_vlm_only": 0.0583,
    "system_one_s": "0.7-0.9 s",
    "system_two_s": "17-19 s",
}


# The oracle row: IROS on the simulator's ground-truth masks (settings.VARIANTS).
ORACLE = "iros_gt_masks"


def pct(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value * 100:.{digits}f} %"


def num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def rate(r: Mapping[str, Any], digits: int = 1) -> str:
    """'k/n (x %, 95 % CI a-b %)' from a :class:`~iros.eval.metrics.Rate` as JSON."""
    if not r or not r.get("n"):
        return "– (n=0)"
    lo, hi = r["ci95"]
    return f"{r['k']}/{r['n']} ({pct(r['value'], digits)}, CI {lo * 100:.{digits}f}-{hi * 100:.{digits}f} %)"


def med(q: Mapping[str, Any], digits: int = 2, unit: str = "") -> str:
    """'median [Q1-Q3] (n)' from :func:`~iros.eval.metrics.quartiles`."""
    if not q or not q.get("n"):
        return "– (n=0)"
    return f"{q['median']:.{digits}f}{unit} [{q['q1']:.{digits}f}-{q['q3']:.{digits}f}] (n={q['n']})"


def summaries(records: Sequence[EpisodeRecord]) -> dict[str, Summary]:
    by_variant: dict[str, list[EpisodeRecord]] = {}
    for r in records:
        by_variant.setdefault(r.variant, []).append(r)
    # the declared order (the oracle row next to the headline), whatever order the runs came in
    order = {name: i for i, name in enumerate(VARIANTS)}
    names = sorted(by_variant, key=lambda n: order.get(n, len(order)))
    return {name: summarise(name, by_variant[name]) for name in names}


def travel_time_reduction(
    s: Mapping[str, Summary], fast: str = "iros", slow: str = "vlm_only"
) -> float | None:
    """1 - (time per metre of ``fast``) / (time per metre of ``slow``)."""
    a, b = s.get(fast), s.get(slow)
    if a is None or b is None or a.time_per_m is None or not b.time_per_m:
        return None
    return 1.0 - a.time_per_m / b.time_per_m


def _title(name: str) -> str:
    v = VARIANTS.get(name)
    return v.title if v is not None and v.title else name


def main_table(s: Mapping[str, Summary]) -> list[str]:
    lines = [
        "| configuration | success (episodes) | per-frame accuracy (frames) | System One share (decisions) | "
        "needed-turnover recall per frame (paper's definition) | recall per junction encounter | "
        "turnover confusion [[TP, FN], [FP, TN]] | time per metre, per episode: median [Q1-Q3] | "
        "time per metre, pooled | VLM calls per metre | latency per decision: median [Q1-Q3] | "
        "episodes walking one corridor more than twice |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, x in s.items():
        lines.append(
            f"| {_title(name)} | {rate(x.success)} | {rate(x.accuracy_rate)} | {rate(x.system_one_rate)} | "
            f"{rate(x.recall_frames)} | {rate(x.recall_encounters)} | {x.confusion} | "
            f"{med(x.time_per_m_episodes, 2, ' s/m')} | {num(x.time_per_m)} s/m | "
            f"{num(x.vlm_calls_per_m, 3)} | {med(x.latency_all_s, 2, ' s')} | {rate(x.corridor_over_twice)} |"
        )
    return lines


def latency_table(s: Mapping[str, Summary]) -> list[str]:
    lines = [
        "| configuration | source | decisions | median [s] | Q1-Q3 [s] | p95 [s] |",
        "|---|---|---|---|---|---|",
    ]
    for name, x in s.items():
        for source, p in x.decision_latency_s.items():
            lines.append(
                f"| {_title(name)} | {source} | {p['n']} | {num(p['p50'])} | "
                f"{num(p.get('p25'))}-{num(p.get('p75'))} | {num(p['p95'])} |"
            )
    return lines


STAGES = ("encoder", "kfc", "segmentation", "vp_zones", "ocr", "description", "matching", "total")


def stage_table(s: Mapping[str, Summary]) -> list[str]:
    """p50 / p95 per System One stage (ms), one row per configuration."""
    lines = [
        "| configuration | key frames | " + " | ".join(STAGES) + " |",
        "|---|---|" + "---|" * len(STAGES),
    ]
    for name, x in s.items():
        if not x.stage_ms:
            continue
        n = max(int(p["n"] or 0) for p in x.stage_ms.values())
        cells = []
        for stage in STAGES:
            p = x.stage_ms.get(stage)
            cells.append("–" if p is None else f"{num(p['p50'], 0)} / {num(p['p95'], 0)}")
        lines.append(f"| {_title(name)} | {n} | " + " | ".join(cells) + " |")
    return lines


def episode_table(records: Sequence[EpisodeRecord]) -> list[str]:
    lines = [
        "| configuration | preset | goal | seed | result | sim time [s] | travelled [m] | route [m] | "
        "left to goal [m] | most walks of one corridor | VLM calls | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        result = "success" if r.success else r.end_reason
        lines.append(
            f"| {r.variant} | {r.preset} | {r.goal} | {r.seed} | {result} | {r.sim_time_s:.0f} | "
            f"{r.distance_m:.1f} | {r.route_length_m:.1f} | {num(r.final_distance_to_goal_m, 1)} | "
            f"{walks(r)} | {r.vlm_calls} | {r.wall_s:.0f} |"
        )
    return lines


def walks(r: EpisodeRecord) -> str:
    if r.corridor_walks_max is None:
        return "–"  # a record from before walks were scored
    return f"{r.corridor_walks_max} ({r.corridor_most_walked})" if r.corridor_most_walked else "0"


def paper_table(
    s: Mapping[str, Summary], settings: EvalSettings, records: Sequence[EpisodeRecord] = ()
) -> list[str]:
    """Ours next to the paper, each row with the paper's definition (DESIGN.md §6)."""
    iros, vlm, oracle = s.get("iros"), s.get("vlm_only"), s.get(ORACLE)
    paired = paired_reduction(records, limit_s=time_limit(settings))
    latency_note = (
        f"modelled: System One {settings.system_one_s[0]:g}-{settings.system_one_s[1]:g} s, "
        f"System Two {settings.system_two_s[0]:g}-{settings.system_two_s[1]:g} s"
        if settings.latency == "modelled"
        else "measured on this machine"
    )
    rows = [
        (
            "System One share of decisions",
            pct(PAPER["system_one_share"]),
            rate(iros.system_one_rate) if iros else "–",
            "offline defaults (decisions do not depend on latency); k of n decisions",
        ),
        (
            "travel-time reduction vs VLM-only (time to arrive)",
            pct(PAPER["travel_time_reduction"], 0),
            (
                f"{pct(paired['median'])} [{pct(paired['q1'])}-{pct(paired['q3'])}] "
                f"(median [Q1-Q3] of {paired['n']} routes; VLM-only never arrived on {paired['censored']}, "
                "counted at its time limit: a lower bound there)"
                if paired["n"]
                else "–"
            ),
            f"offline defaults + {latency_note}; per route (preset, goal, seed) both ran, a failed "
            "episode counted at its time limit; VLM-only keeps the last action between inferences, "
            "as the paper's baseline",
        ),
        (
            "recall of needed turnovers, per frame (the paper's definition)",
            pct(PAPER["turnover_recall"], 0),
            rate(iros.recall_frames) if iros else "–",
            "offline defaults; TP / (TP + FN) over key frames (confusion matrix below)",
        ),
        (
            "recall of needed turnovers, per junction encounter (ours)",
            "not reported",
            rate(iros.recall_encounters) if iros else "–",
            "offline defaults; an encounter is recalled when any of its frames took a turnover",
        ),
        (
            "turnover accuracy (TP + TN over all key frames)",
            f"~{pct(PAPER['turnover_accuracy'], 0)}",
            (pct(_turnover_accuracy(iros.confusion)) + f" (n={sum(map(sum, iros.confusion))})")
            if iros
            else "–",
            "offline defaults",
        ),
        (
            "turnovers not needed (FP / (FP + TN))",
            f"~{pct(PAPER['false_positive_rate'], 0)}",
            rate(iros.false_positive_rate) if iros else "–",
            "offline defaults",
        ),
        (
            "episode success, IROS",
            pct(PAPER["success_iros"]),
            rate(iros.success) if iros else "–",
            f"offline defaults + {latency_note} (time limit)",
        ),
        (
            f"episode success, {_title(ORACLE)}",
            "not run (a real camera has no ground-truth masks)",
            rate(oracle.success) if oracle else "–",
            f"`--variants {ORACLE}`: the simulator's label images in place of the trained segmenter "
            f"(the only configuration that reads them), everything else as IROS; {latency_note}",
        ),
        (
            "episode success, VLM-only",
            pct(PAPER["success_vlm_only"], 2),
            rate(vlm.success) if vlm else "–",
            f"offline defaults + {latency_note} (time limit); keeps the last action between inferences",
        ),
        (
            "System One latency",
            PAPER["system_one_s"],
            latency_note.split(",")[0],
            "input of the model, not a result",
        ),
        (
            "System Two latency",
            PAPER["system_two_s"],
            f"{settings.system_two_s[0]:g}-{settings.system_two_s[1]:g} s"
            if settings.latency == "modelled"
            else "measured",
            "input of the model, not a result",
        ),
    ]
    lines = [
        "| figure | paper (real robot, Gemma3-4B) | ours (simulator) | where ours comes from |",
        "|---|---|---|---|",
    ]
    lines += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return lines


def time_limit(settings: EvalSettings) -> Callable[[EpisodeRecord], float]:
    """An episode's simulated time limit (as run_episode sets it)."""
    return lambda r: settings.time_limit_s + settings.time_limit_s_per_m * r.route_length_m


def _turnover_accuracy(matrix: Sequence[Sequence[int]]) -> float | None:
    (tp, fn), (fp, tn) = matrix
    n = tp + fn + fp + tn
    return (tp + tn) / n if n else None


def budget_line(records: Sequence[EpisodeRecord], wall_s: float, workers: int) -> str:
    """What the run covered and what it cost: the page states its own budget."""
    presets = sorted({r.preset for r in records})
    seeds = sorted({r.seed for r in records})
    routes = {(r.preset, r.goal, r.seed) for r in records}
    variants = sorted({r.variant for r in records})
    return (
        f"Budget: {len(records)} episodes = {len(routes)} routes (presets {', '.join(presets)}; "
        f"seeds {', '.join(map(str, seeds))}) x up to {len(variants)} configurations, in "
        f"{wall_s / 60:.1f} min wall on {workers} worker process(es); the defaults are sized so the "
        "command above stays under about 30 minutes on a shared 2-core machine. Rates are k/n with a "
        "95 % Wilson interval, times medians with quartiles."
    )


def _route_plot(record: EpisodeRecord, building: Any, path: Path) -> None:
    from iros.camera.sim.geometry import Pose
    from iros.shared.messages import Action, Decision

    poses = [Pose(x, y, yaw) for x, y, yaw in record.path]
    decisions = [
        (
            Pose(d.x, d.y, d.yaw),
            Decision(
                seq=d.seq,
                stamp=d.t,
                action=Action.parse(d.action),
                source=d.source,  # type: ignore[arg-type]
                latency_ms=d.latency_s * 1000.0,
            ),
        )
        for d in record.decisions
    ]
    result = "success" if record.success else record.end_reason
    title = (
        f"{_title(record.variant)} — {record.preset}, room {record.goal}, seed {record.seed}: "
        f"{result}, {record.sim_time_s:.0f} s, {record.distance_m:.1f} m"
    )
    plots.route_plot(building, poses, decisions, path, title, goal_room=record.goal)


def write_plots(
    records: Sequence[EpisodeRecord], s: Mapping[str, Summary], out: Path, route_plots: bool = True
) -> list[Path]:
    from iros.camera.sim.building import make_building

    written: list[Path] = []
    points = {
        _title(n): (x.mean_latency_per_decision_s or 0.0, x.accuracy or 0.0)
        for n, x in s.items()
        if x.accuracy is not None
    }
    p = out / "accuracy_latency.png"
    plots.accuracy_latency_scatter(points, p)
    written.append(p)
    p = out / "occupancy.png"
    plots.occupancy_bars({n: x.occupancy for n, x in s.items()}, p)
    written.append(p)
    for name, x in s.items():
        if name in ("iros", ORACLE, "iros_noaug"):
            p = out / f"confusion_{name}.png"
            plots.confusion_plot(x.confusion, p, f"Turnover confusion per key frame — {_title(name)}")
            written.append(p)
    stages = {
        _title(n): {k: float(v["mean"] or 0.0) for k, v in x.stage_ms.items() if k != "total"}
        for n, x in s.items()
        if x.stage_ms
    }
    p = out / "latency_breakdown.png"
    plots.latency_breakdown(stages, p)
    written.append(p)
    iros = [r for r in records if r.variant == "iros"] or list(records)
    latencies: dict[str, list[float]] = {}
    for r in iros:
        for d in r.decisions:
            latencies.setdefault(d.source, []).append(d.latency_s)
    p = out / "latency_histogram.png"
    plots.latency_histogram(latencies, p)
    written.append(p)
    p = out / "time_distance.png"
    plots.time_distance(
        {_title(n): [(r.distance_m, r.sim_time_s) for r in records if r.variant == n] for n in s}, p
    )
    written.append(p)
    if route_plots:
        buildings: dict[tuple[str, int], Any] = {}
        for r in records:
            key = (r.preset, r.seed)
            if key not in buildings:
                buildings[key] = make_building(r.preset, r.seed)
            p = out / "routes" / f"{r.preset}_{r.goal}_s{r.seed}_{r.variant}.png"
            _route_plot(r, buildings[key], p)
            written.append(p)
    return written


def write_report(
    records: Sequence[EpisodeRecord],
    settings: EvalSettings,
    out: Path,
    *,
    command: str,
    wall_s: float,
    workers: int,
    markdown: Path | None = None,
    route_plots: bool = True,
    notes: str | None = None,
) -> dict[str, Any]:
    """Write results.json, the plots and the Markdown report (``markdown`` or out/results.md)."""
    out.mkdir(parents=True, exist_ok=True)
    s = summaries(records)
    written = write_plots(records, s, out, route_plots)
    data = {
        "command": command,
        "settings": settings.model_dump(mode="json"),
        "wall_s": wall_s,
        "workers": workers,
        "summaries": {n: x.to_json() for n, x in s.items()},
        "travel_time_reduction_vs_vlm_only": travel_time_reduction(s),
        "travel_time_reduction_vs_vlm_kfc": travel_time_reduction(s, "iros", "vlm_kfc"),
        "travel_time_reduction_paired_vs_vlm_only": paired_reduction(records, limit_s=time_limit(settings)),
        "travel_time_reduction_paired_vs_vlm_kfc": paired_reduction(
            records, "iros", "vlm_kfc", limit_s=time_limit(settings)
        ),
        "episodes": [r.to_json() for r in records],
    }
    (out / "results.json").write_text(json.dumps(data, separators=(",", ":")))
    md = markdown or out / "results.md"
    rel = _relative(out, md.parent)
    lines = [
        "# IROS-Nav evaluation results",
        "",
        "Produced by one command (regenerate with it):",
        "",
        "```",
        command,
        "```",
        "",
        f"{len(records)} episodes in {wall_s:.0f} s wall on {workers} worker process(es). Latency: "
        + (
            f"**modelled** (System One {settings.system_one_s[0]:g}-{settings.system_one_s[1]:g} s per frame "
            f"set, System Two {settings.system_two_s[0]:g}-{settings.system_two_s[1]:g} s per request, table "
            f"{settings.table_s[0]:g}-{settings.table_s[1]:g} s)."
            if settings.latency == "modelled"
            else "**measured** (the wall time the cores took on this machine)."
        ),
        f"Cameras {settings.width}x{settings.height} at {settings.camera_hz:g} Hz; an episode ends at an "
        f"Idle decision (success when it is within {settings.success_radius_m:g} m of the door along the "
        f"route) or at its time limit ({settings.time_limit_s:g} s + {settings.time_limit_s_per_m:g} s per "
        "metre of the shortest route, simulated).",
        "",
        budget_line(records, wall_s, workers),
        "",
        "## Ours next to the paper",
        "",
        *paper_table(s, settings, records),
        "",
        *([notes.rstrip(), ""] if notes else []),
        "## Configurations",
        "",
        *main_table(s),
        "",
        f"![accuracy vs latency]({rel}/accuracy_latency.png) ![occupancy]({rel}/occupancy.png)",
        "",
        "## Latency per decision (simulated, capture to decision)",
        "",
        *latency_table(s),
        "",
        f"![latency histogram]({rel}/latency_histogram.png) "
        f"![latency breakdown]({rel}/latency_breakdown.png)",
        "",
        "## System One stages (measured wall time on this machine, ms per key frame, p50 / p95)",
        "",
        *stage_table(s),
        "",
        "## Turnovers",
        "",
        *[f"![confusion]({rel}/{p.name})" for p in written if p.name.startswith("confusion_")],
        "",
        "## Travel time",
        "",
        f"![time vs distance]({rel}/time_distance.png)",
        "",
        "## Episodes",
        "",
        *episode_table(records),
        "",
    ]
    routes = [p for p in written if p.parent.name == "routes"]
    if routes:
        lines += ["## Routes (decision points sized by latency, coloured by System One / Two)", ""]
        lines += [f"![{p.stem}]({rel}/routes/{p.name})" for p in routes]
        lines.append("")
    md.write_text("\n".join(lines))
    return data


def _relative(target: Path, start: Path) -> str:
    import os

    return os.path.relpath(target.resolve(), start.resolve())
