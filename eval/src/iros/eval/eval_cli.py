"""`iros eval`: many closed-loop episodes in lockstep with the simulator, or open-loop
scoring of a labelled dataset (``--dataset``), with the paper's metrics.

    iros eval --presets all --goal-distance 10 --out docs/results --markdown docs/results.md
    iros eval --dataset /tmp/ds --out /tmp/scores
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any

from iros.shared.config import Config, ConfigError, load_config


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval",
        help="evaluate the pure cores in lockstep with the simulator (or score a labelled dataset)",
        description="Closed loop: presets x goals x seeds x configurations, deterministic, simulated "
        "time. Open loop (--dataset): per-frame decisions on an `iros sim export` folder.",
    )
    p.add_argument(
        "--presets",
        help="comma-separated building presets, or 'all' (default: tiny, or none when --building is given)",
    )
    p.add_argument(
        "--building",
        action="append",
        default=[],
        metavar="PATH:ROOM",
        help="a building file (services/camera/examples/*.yaml) and the room to drive to; "
        "repeatable; runs beside --presets",
    )
    p.add_argument("--goals", help="comma-separated rooms for every preset (default: picked per preset)")
    p.add_argument(
        "--goals-per-preset",
        type=int,
        default=2,
        help="rooms per preset when --goals is not given (default 2: with 6 presets, n = 12 per "
        "configuration, under ~30 min on 2 cores at --goal-distance 10)",
    )
    p.add_argument(
        "--goal-distance",
        type=float,
        default=20.0,
        help="pick the rooms whose route is nearest this many metres (0: spread over the floor)",
    )
    p.add_argument("--seeds", default="0", help="comma-separated building/noise seeds (default: 0)")
    p.add_argument(
        "--variants",
        default="vlm_only,vlm_kfc,iros,iros_noaug,iros_kfc30,iros_kfc60",
        help="configurations to compare (default: all six)",
    )
    p.add_argument(
        "--sweep-presets",
        help="run the KFC threshold sweep (iros_kfc30, iros_kfc60) only on these presets "
        "(default: every preset)",
    )
    p.add_argument("--latency", choices=("modelled", "measured"), default="modelled")
    p.add_argument("--system-one-s", default="0.7,0.9", help="modelled System One latency range (s)")
    p.add_argument("--system-two-s", default="17,19", help="modelled System Two latency range (s)")
    p.add_argument("--time-limit-s", type=float, default=120.0, help="episode time limit floor (simulated s)")
    p.add_argument("--time-limit-s-per-m", type=float, default=10.0, help="plus this per metre of route")
    p.add_argument("--width", type=int, help="simulated camera width (default: the config's camera.width)")
    p.add_argument("--height", type=int, help="simulated camera height (default: the config's camera.height)")
    p.add_argument("--workers", type=int, default=0, help="worker processes (default: CPU count, at most 4)")
    p.add_argument("--dataset", type=Path, help="open loop: score this `iros sim export` folder instead")
    p.add_argument(
        "--out", "-o", type=Path, default=Path("eval-out"), help="folder for results.json and plots"
    )
    p.add_argument("--markdown", type=Path, help="where the Markdown report goes (default: OUT/results.md)")
    p.add_argument(
        "--from-results",
        type=Path,
        action="append",
        help="re-render the report and plots from a results.json of an earlier run (no episodes run); "
        "repeatable: runs with the same settings (e.g. one variant run on its own) make one report",
    )
    p.add_argument("--notes", type=Path, help="Markdown put under the paper comparison (reading notes)")
    p.add_argument(
        "--json",
        type=Path,
        metavar="OUT",
        help="also write every episode to OUT as a JSON list of objects (building, goal, variant, "
        "seed, arrived, success, distance_m, route_length_m, collisions, sim_time_s, vlm_calls, ...)",
    )
    p.add_argument("--no-route-plots", action="store_true", help="skip the per-episode route plots")
    p.add_argument("--no-progress", action="store_true")
    p.set_defaults(func=cmd_eval)


def _range(text: str, flag: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in text.split(","))
    except ValueError:
        raise SystemExit(f"iros eval: {flag} must be LOW,HIGH in seconds, e.g. 17,19; got {text!r}") from None
    return lo, hi


def _list(text: str | None) -> list[str]:
    return [t.strip() for t in (text or "").split(",") if t.strip()]


def cmd_eval(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from iros.camera.sim.building import PRESETS, UnknownRoomError
    from iros.eval.settings import VARIANTS, EvalSettings

    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    try:
        config: Config = load_config(getattr(args, "config", None))
    except ConfigError as exc:
        print(f"iros eval: {exc}", file=sys.stderr)
        return 2
    names = _list(args.variants)
    unknown = [n for n in names if n not in VARIANTS]
    if unknown or not names:
        print(f"iros eval: --variants: unknown {unknown}; choose from {', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    variants = [VARIANTS[n] for n in names]
    try:
        settings = EvalSettings(
            latency=args.latency,
            system_one_s=_range(args.system_one_s, "--system-one-s"),
            system_two_s=_range(args.system_two_s, "--system-two-s"),
            table_s=_range(args.system_two_s, "--system-two-s"),
            width=args.width or config.camera.width,  # the deployment's camera, as `iros demo` runs it
            height=args.height or config.camera.height,
            time_limit_s=args.time_limit_s,
            time_limit_s_per_m=args.time_limit_s_per_m,
        )
    except ValidationError as exc:
        print(f"iros eval: {exc.errors()[0]['msg']}", file=sys.stderr)
        return 2
    command = "iros " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if len(sys.argv) > 1 else "iros eval"
    if args.dataset is not None:
        return _open_loop(args, config, variants, settings, command)

    from iros.eval.report import write_report
    from iros.eval.runner import building_plan, make_plan, run_plan

    if args.notes is not None and not args.notes.is_file():
        print(f"iros eval: --notes {args.notes}: no such file", file=sys.stderr)
        return 2
    if args.from_results is not None:
        return _rerender(args)
    chosen = args.presets if args.presets is not None else ("" if args.building else "tiny")
    presets = list(PRESETS) if chosen.strip() == "all" else _list(chosen)
    buildings: list[tuple[str, str]] = []
    for item in args.building:
        path, sep, room = item.rpartition(":")
        if not sep or not path or not room:
            print(f"iros eval: --building {item!r}: give PATH:ROOM, e.g. floor.yaml:306", file=sys.stderr)
            return 2
        buildings.append((path, room))
    bad = [p for p in presets if p not in PRESETS]
    if bad or not (presets or buildings):
        print(
            f"iros eval: --presets: unknown {bad}; choose from {', '.join(PRESETS)} or 'all'", file=sys.stderr
        )
        return 2
    try:
        seeds = [int(s) for s in _list(args.seeds)]
    except ValueError:
        print(f"iros eval: --seeds must be integers, e.g. 0,1,2; got {args.seeds!r}", file=sys.stderr)
        return 2
    sweep = {"iros_kfc30", "iros_kfc60"}
    main_variants = [v for v in variants if v.name not in sweep or not args.sweep_presets]
    try:
        plan = make_plan(
            presets,
            args.goals_per_preset,
            seeds,
            main_variants,
            _list(args.goals) or None,
            args.goal_distance or None,
        )
        sweeps = [v for v in variants if v.name in sweep]
        if args.sweep_presets and sweeps:
            extra = make_plan(
                _list(args.sweep_presets),
                args.goals_per_preset,
                seeds,
                sweeps,
                _list(args.goals) or None,
                args.goal_distance or None,
            )
            plan = type(plan)(plan.episodes + extra.episodes)
        if buildings:
            plan = type(plan)(plan.episodes + building_plan(buildings, seeds, main_variants).episodes)
    except (UnknownRoomError, KeyError, ValueError) as exc:
        print(f"iros eval: {exc}", file=sys.stderr)
        return 2
    workers = args.workers or min(4, os.cpu_count() or 1)
    workers = max(1, min(workers, len(plan.episodes)))
    started = time.perf_counter()
    on_record = None
    if args.json is not None:
        # one line per episode as it completes (OUT.partial.jsonl), so a long run shows its progress
        partial = args.json.with_suffix(".partial.jsonl")
        partial.parent.mkdir(parents=True, exist_ok=True)
        partial.write_text("")

        def on_record(record: Any) -> None:
            with partial.open("a") as f:
                f.write(json.dumps(episode_summary(record)) + "\n")

    records = run_plan(
        plan, config, settings, workers=workers, progress=not args.no_progress, on_record=on_record
    )
    wall = time.perf_counter() - started
    data = write_report(
        records,
        settings,
        args.out,
        command=command,
        wall_s=wall,
        workers=workers,
        markdown=args.markdown,
        route_plots=not args.no_route_plots,
        notes=args.notes.read_text() if args.notes is not None else None,
    )
    if args.json is not None:
        write_episodes_json(records, args.json)
    for name, s in data["summaries"].items():
        print(
            f"{name:>11}: success {s['successes']}/{s['episodes']}, accuracy "
            f"{_p(s['accuracy'])}, System One {_p(s['system_one_share'])}, turnover recall per frame "
            f"{_p(s['turnover_recall_frames'])} (per encounter {_p(s['junction_recall'])}), "
            f"{s['time_per_m'] or 0:.1f} s/m"
        )
    print(
        f"iros eval: {len(records)} episodes in {wall:.0f} s; "
        f"report {args.markdown or args.out / 'results.md'}"
    )
    return 0


EPISODE_FIELDS = (
    "goal", "variant", "seed", "arrived", "success", "distance_m", "route_length_m", "collisions",
    "sim_time_s", "vlm_calls", "final_distance_to_goal_m", "end_reason", "wall_s", "corridor_walks_max",
    "corridor_most_walked",
)  # fmt: skip


def episode_summary(record: Any) -> dict[str, Any]:
    """One episode as ``--json`` writes it: ``building`` (a preset name or a file path) first."""
    out: dict[str, Any] = {"building": record.preset}
    out.update({name: getattr(record, name) for name in EPISODE_FIELDS})
    route = record.route_length_m
    out["route_ratio"] = record.distance_m / route if route else None
    return out


def write_episodes_json(records: list[Any], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps([episode_summary(r) for r in records], indent=1) + "\n")


def _p(v: float | None) -> str:
    return "–" if v is None else f"{v * 100:.1f} %"


def _open_loop(
    args: argparse.Namespace, config: Config, variants: list[Any], settings: Any, command: str
) -> int:
    from iros.eval.open_loop import DatasetError, open_loop_markdown, read_dataset, score_dataset
    from iros.eval.runner import load_cores

    try:
        read_dataset(args.dataset)  # a bad folder fails before the models load
        cores = load_cores(config)
        meta, scores = score_dataset(args.dataset, cores, variants, settings, progress=not args.no_progress)
    except DatasetError as exc:
        print(f"iros eval --dataset: {exc}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "open_loop.json").write_text(
        json.dumps(
            {"command": command, "dataset": str(args.dataset), "scores": [s.to_json() for s in scores]},
            indent=1,
        )
    )
    md = args.markdown or args.out / "open_loop.md"
    md.write_text(open_loop_markdown(args.dataset, meta, scores, command))
    for s in scores:
        print(
            f"{s.variant:>11}: accuracy {_p(s.accuracy)}, System One {_p(s.system_one_share)}, "
            f"turnover recall {_p(s.turnover_run_recall)}, frames {s.frames}"
        )
    print(f"iros eval: report {md}")
    return 0


def _rerender(args: argparse.Namespace) -> int:
    from iros.eval.records import EpisodeRecord
    from iros.eval.report import write_report
    from iros.eval.settings import EvalSettings

    runs: list[tuple[Path, dict[str, Any], list[EpisodeRecord], EvalSettings]] = []
    for path in args.from_results:
        try:
            data = json.loads(path.read_text())
            records = [EpisodeRecord.from_json(e) for e in data["episodes"]]
            settings = EvalSettings.model_validate(data["settings"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            print(f"iros eval --from-results {path}: not a results.json ({exc})", file=sys.stderr)
            return 2
        runs.append((path, data, records, settings))
    first_path, _, _, settings = runs[0]
    for path, _, _, other in runs[1:]:
        if other != settings:  # one report, one latency model and time limit
            print(
                f"iros eval --from-results {path}: its settings differ from {first_path}'s; "
                "merge only runs made with the same latency, cameras and time limits",
                file=sys.stderr,
            )
            return 2
    records = [r for _, _, rs, _ in runs for r in rs]
    keys = [(r.variant, r.preset, r.goal, r.seed) for r in records]
    repeated = sorted({k for k in keys if keys.count(k) > 1})
    if repeated:
        print(f"iros eval --from-results: episodes in more than one run: {repeated[:3]}", file=sys.stderr)
        return 2
    data = {
        "command": " ; ".join(d["command"] for _, d, _, _ in runs),
        "wall_s": sum(float(d["wall_s"]) for _, d, _, _ in runs),
        "workers": max(int(d["workers"]) for _, d, _, _ in runs),
    }
    write_report(
        records,
        settings,
        args.out,
        command=data["command"],
        wall_s=float(data["wall_s"]),
        workers=int(data["workers"]),
        markdown=args.markdown,
        route_plots=not args.no_route_plots,
        notes=args.notes.read_text() if args.notes is not None else None,
    )
    print(
        f"iros eval: {len(records)} episodes from {len(runs)} run(s) re-rendered; "
        f"report {args.markdown or args.out / 'results.md'}"
    )
    return 0
