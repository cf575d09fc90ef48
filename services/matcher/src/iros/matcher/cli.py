"""`iros` subcommands of the matcher: goal, trip, calibrate, matcher-dataset.

iros goal "go to room 306"                 # publish a Goal on mission/goal
iros trip                                  # the matcher's current trip and table
iros matcher-dataset data/synthetic        # write a labelled synthetic scene set
iros calibrate data/synthetic --out out/   # sweep the threshold, write JSON + PNG
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import uuid
from pathlib import Path
from typing import Any

from iros.matcher.arrival import destination_from_goal
from iros.shared.cli import config_from_args
from iros.shared.codec import encode

# --------------------------------------------------------------------------- iros goal


def cmd_goal(args: argparse.Namespace) -> int:
    import zenoh

    from iros.shared.keys import Keys
    from iros.shared.messages import Goal
    from iros.shared.runtime import open_session

    config = config_from_args(args)
    try:
        goal = Goal(
            id=args.id or f"goal-{uuid.uuid4().hex[:8]}",
            text=args.text,
            destination_text=args.destination or destination_from_goal(args.text),
            stamp=time.time(),
        )
    except ValueError as exc:
        print(f"iros goal: {str(exc).splitlines()[-1].strip()}", file=sys.stderr)
        return 2
    key = Keys(config.robot_id).goal
    try:
        session = open_session(config.zenoh)
    except ConnectionError as exc:
        print(f"iros goal: {exc}", file=sys.stderr)
        return 3
    try:
        publisher = session.declare_publisher(key, reliability=zenoh.Reliability.RELIABLE)
        # Readiness by asking: wait until a subscriber (the matcher) is there, up to --wait.
        deadline = time.monotonic() + args.wait
        while not publisher.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.05)
        matched = publisher.matching_status.matching
        publisher.put(encode(goal))
        time.sleep(0.2)  # let the reliable sample leave before the session closes
        publisher.undeclare()
    finally:
        session.close()
    note = "" if matched else f" (no subscriber on {key} within {args.wait:g} s: is the matcher up?)"
    print(f"goal {goal.id}: {goal.text!r} destination {goal.destination_text!r} -> {key}{note}")
    return 0 if matched else 1


# --------------------------------------------------------------------------- iros trip


def cmd_trip(args: argparse.Namespace) -> int:
    from iros.shared.codec import DecodeError, decode
    from iros.shared.keys import Keys
    from iros.shared.messages import TripRequest, TripState
    from iros.shared.runtime import open_session

    config = config_from_args(args)
    key = Keys(config.robot_id).trip
    try:
        session = open_session(config.zenoh)
    except ConnectionError as exc:
        print(f"iros trip: {exc}", file=sys.stderr)
        return 3
    # A plain session, not a Node: a CLI must not declare a service health token.
    try:
        replies = list(session.get(key, payload=encode(TripRequest()), timeout=args.timeout))
    finally:
        session.close()
    for reply in replies:
        if reply.ok is None:
            continue
        try:
            state = decode(reply.ok.payload.to_bytes(), TripState)
        except DecodeError as exc:
            print(f"iros trip: reply did not decode: {exc}", file=sys.stderr)
            return 1
        print(json.dumps(state.model_dump(mode="json"), indent=2, ensure_ascii=False))
        return 0
    print(f"iros trip: no answer on {key} within {args.timeout:g} s (is the matcher up?)", file=sys.stderr)
    return 1


# --------------------------------------------------------------------------- datasets


def cmd_dataset(args: argparse.Namespace) -> int:
    from iros.matcher.dataset import write_dataset
    from iros.matcher.synthetic import generate

    out = Path(args.out)
    path = out / "scenes.jsonl" if out.suffix != ".jsonl" else out
    n = write_dataset(path, generate(args.n, args.seed, noise=args.noise))
    print(f"wrote {n} labelled synthetic scenes to {path}")
    return 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    import torch

    from iros.matcher.calibrate import calibrate, markdown_summary, plot_reports
    from iros.matcher.dataset import DatasetError, read_dataset
    from iros.matcher.embedding import CachedEmbedder, load_text_embedder
    from iros.shared.models import ModelNotFound

    config = config_from_args(args)
    settings = config.matcher
    threads = args.threads or settings.torch_threads
    if threads:
        torch.set_num_threads(threads)
    try:
        records = read_dataset(Path(args.dataset))
    except DatasetError as exc:
        print(f"iros calibrate: {exc}", file=sys.stderr)
        return 2
    try:
        embedder = CachedEmbedder(load_text_embedder(settings.text_model), settings.embedding_cache)
    except ModelNotFound as exc:
        print(f"iros calibrate: {exc}", file=sys.stderr)
        return 2
    methods = ["structured", "literal"] if args.matcher == "both" else [args.matcher]
    reports = [
        calibrate(
            records,
            embedder,
            settings,
            method,  # type: ignore[arg-type]
            holdout=args.holdout,
            seed=args.seed,
            min_coverage=args.min_coverage,
        )
        for method in methods
    ]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plot = plot_reports(reports, out / "precision_coverage.png")
    doc: dict[str, Any] = {
        "dataset": str(args.dataset),
        "scenes": len(records),
        "holdout": args.holdout,
        "seed": args.seed,
        "min_coverage": args.min_coverage,
        "chosen": {r.method: r.threshold for r in reports},
        "reports": [r.as_dict() for r in reports],
    }
    (out / "calibration.json").write_text(json.dumps(doc, indent=2))
    print(markdown_summary(reports))
    print()
    for r in reports:
        print(
            f"{r.method}: chosen threshold {r.threshold:.2f} "
            f"(set matcher.threshold, with matcher.matcher: {r.method})"
        )
    print(f"wrote {out / 'calibration.json'} and {plot}")
    return 0


# --------------------------------------------------------------------------- registration


def register(subparsers: Any) -> None:
    """Add the matcher's subcommands to `iros` (the ``iros.cli`` entry point)."""
    p = subparsers.add_parser("goal", help="publish a Goal, e.g. iros goal 'go to room 306'")
    p.add_argument("text", help="what to do, in words")
    p.add_argument("--id", help="goal id (default: a fresh one)")
    p.add_argument("--destination", help="the text to read on arrival (default: from the goal, e.g. 306)")
    p.add_argument("--wait", type=float, default=5.0, help="seconds to wait for the matcher to subscribe")
    p.set_defaults(func=cmd_goal)

    p = subparsers.add_parser("trip", help="show the matcher's current trip and table")
    p.add_argument("--timeout", type=float, default=2.0)
    p.set_defaults(func=cmd_trip)

    p = subparsers.add_parser("matcher-dataset", help="write a labelled synthetic scene set (JSON lines)")
    p.add_argument("out", help="directory (writes scenes.jsonl) or a .jsonl path")
    p.add_argument("--n", type=int, default=500)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--noise", type=float, default=1.0, help="scales slivers, missed detections, misreads")
    p.set_defaults(func=cmd_dataset)

    p = subparsers.add_parser("calibrate", help="sweep the matching threshold on a labelled dataset")
    p.add_argument("dataset", help="JSON-lines labelled scenes (or a directory with scenes.jsonl)")
    p.add_argument("--out", required=True, help="directory for calibration.json and precision_coverage.png")
    p.add_argument("--matcher", choices=["structured", "literal", "both"], default="both")
    p.add_argument("--holdout", type=float, default=0.2, help="share held out (paper: 20 %%)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--min-coverage", type=float, default=0.05, help="least System One share to accept")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: matcher.torch_threads)")
    p.set_defaults(func=cmd_calibrate)
