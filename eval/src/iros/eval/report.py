"""An evaluation run's outputs: ``results.json``, ``results.md`` (tables) and PNG plots."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from iros.eval import plots
from iros.eval.metrics import Summary, summarise
from iros.eval.records import EpisodeRecord
from iros.eval.settings import VARIANTS, EvalSettings

# The paper's headline figures (§6, abstract) for the side-by-side table.
PAPER = {
    "system_one_share": 0.536,
    "travel_time_reduction": 0.66,
    "junction_recall": 1.0,
    "success_iros": 0.675,
    "success_vlm_only": 0.0583,
    "system_one_s": "0.7-0.9 s",
    "system_two_s": "17-19 s",
}


def pct(value: float | None, digits: int = 1) -> str:
    return "–" if value is None else f"{value * 100:.{digits}f} %"


def num(value: float | None, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def summaries(records: Sequence[EpisodeRecord]) -> dict[str, Summary]:
    by_variant: dict[str, list[EpisodeRecord]] = {}
    for r in records:
        by_variant.setdefault(r.variant, []).append(r)
    return {name: summarise(name, rs) for name, rs in by_variant.items()}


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
        "| configuration | episodes | success | per-frame accuracy | System One share | "
        "needed-turnover recall (junctions) | turnover confusion [[TP, FN], [FP, TN]] | "
        "time per metre | VLM calls per metre | mean latency per decision |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, x in s.items():
        lines.append(
            f"| {_title(name)} | {x.episodes} | {x.successes}/{x.episodes} ({pct(x.success_rate)}) | "
            f"{pct(x.accuracy)} (n={x.frames_labelled}) | {pct(x.system_one_share)} | "
            f"{pct(x.junction_recall)} (n={x.junctions}) | {x.confusion} | {num(x.time_per_m)} s/m | "
            f"{num(x.vlm_calls_per_m, 3)} | {num(x.mean_latency_per_decision_s)} s |"
        )
    return lines


def latency_table(s: Mapping[str, Summary]) -> list[str]:
    lines = [
        "| configuration | source | decisions | p50 [s] | p95 [s] |",
        "|---|---|---|---|---|",
    ]
    for name, x in s.items():
        for source, p in x.decision_latency_s.items():
            lines.append(f"| {_title(name)} | {source} | {p['n']} | {num(p['p50'])} | {num(p['p95'])} |")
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
        "left to goal [m] | VLM calls | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in records:
        result = "success" if r.success else r.end_reason
        lines.append(
            f"| {r.variant} | {r.preset} | {r.goal} | {r.seed} | {result} | {r.sim_time_s:.0f} | "
            f"{r.distance_m:.1f} | {r.route_length_m:.1f} | {num(r.final_distance_to_goal_m, 1)} | "
            f"{r.vlm_calls} | {r.wall_s:.0f} |"
        )
    return lines


def paper_table(s: Mapping[str, Summary], settings: EvalSettings) -> list[str]:
    iros, vlm = s.get("iros"), s.get("vlm_only")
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
            pct(iros.system_one_share) if iros else "–",
            "offline defaults (decisions do not depend on latency)",
        ),
        (
            "travel-time reduction vs VLM-only (time per metre)",
            pct(PAPER["travel_time_reduction"], 0),
            pct(travel_time_reduction(s)),
            f"offline defaults + {latency_note}",
        ),
        (
            "recall of needed turnovers",
            pct(PAPER["junction_recall"], 0),
            pct(iros.junction_recall) if iros else "–",
            "offline defaults; per junction encounter",
        ),
        (
            "episode success, IROS",
            pct(PAPER["success_iros"]),
            pct(iros.success_rate) if iros else "–",
            f"offline defaults + {latency_note} (time limit)",
        ),
        (
            "episode success, VLM-only",
            pct(PAPER["success_vlm_only"], 2),
            pct(vlm.success_rate) if vlm else "–",
            f"offline defaults + {latency_note} (time limit)",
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
        if name in ("iros", "iros_noaug"):
            p = out / f"confusion_{name}.png"
            plots.confusion_plot(x.confusion, p, f"Turnover confusion — {_title(name)}")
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
        "## Ours next to the paper",
        "",
        *paper_table(s, settings),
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
