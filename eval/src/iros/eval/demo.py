"""`iros demo`: drive the simulated robot to a room through every service, over Zenoh.

It starts a router and each service as its own process (the code the containers run), the
simulator as camera source and base, records the trip to MCAP, sends the goal, and follows
the trip with a one-line progress display until arrival or the time limit. The run folder
gets ``report.json``, ``trip.mcap``, ``route.png``, ``base.jsonl`` and ``services.log``.
Exit 0 only on arrival.

``--runs N`` repeats the trip N times (``run-1`` … under the run folder) and writes
``summary.json`` and a Markdown table: arrivals, median and worst arrival time, route ratio
(travelled / shortest route), collisions, protective stops, recoveries, e-stop latches and
System Two requests while the robot stood still. ``--load SHARE`` runs each trip beside a CPU
load (:class:`iros.shared.load.CpuLoad`) that occupies that share of every core.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from iros.shared.config import Config
from iros.shared.load import CpuLoad
from iros.shared.messages import ActionKind, Decision, Diagnostics, DiagnosticsRequest, ExecutorState, Goal
from iros.shared.runtime import Node, Received
from iros.shared.stack import Stack
from iros.shared.testing import free_port, spawn, stop_process

SERVICES = ("camera", "perception", "reasoner", "matcher", "executor")
ARRIVAL_RADIUS_M = 2.5  # ground truth: within this of the goal door counts as there
INTERRUPTED = threading.Event()  # Ctrl-C / SIGTERM: ends this trip and every run after it


@dataclass
class Progress:
    """What the demo knows of the trip: from decisions, executor state and the base log."""

    started: float
    decisions: Counter[str] = field(default_factory=Counter)
    action: str = "-"
    state: str = "starting"
    pose: tuple[float, float, float] | None = None
    distance_m: float | None = None
    travelled_m: float = 0.0
    collisions: int = 0
    poses: list[tuple[float, float, float]] = field(default_factory=list)
    decided_at: list[tuple[tuple[float, float, float], Decision]] = field(default_factory=list)
    arrival: Decision | None = None
    route_m: float | None = None  # the first distance to the goal: the shortest route at the start
    estop_latches: int = 0  # executor states entering estop
    protective_stops: int = 0  # executor states entering a protective stop
    counters: dict[str, dict[str, int]] = field(default_factory=dict)  # diag/<service> at the end
    _estop: bool = False
    _protect: bool = False

    def on_state(self, state: ExecutorState) -> None:
        self.state = state.state if state.safety == "go" else f"{state.state} ({state.safety})"
        if state.estop and not self._estop:
            self.estop_latches += 1
        if state.safety == "protect" and not self._protect:
            self.protective_stops += 1
        self._estop, self._protect = state.estop, state.safety == "protect"

    def line(self) -> str:
        d = "?" if self.distance_m is None else f"{self.distance_m:5.1f} m"
        s1, s2 = self.decisions["system1"], self.decisions["system2"]
        total = sum(n for k, n in self.decisions.items() if k != "turnover")
        other = total - s1 - s2
        return (
            f"[{time.monotonic() - self.started:6.1f} s] to goal {d} | travelled {self.travelled_m:5.1f} m | "
            f"decisions {total:3d} (S1 {s1}, S2 {s2}, other {other}) | "
            f"action {self.action:<9} | {self.state}"
        )


class BaseLogTail:
    """Follows the simulator's JSON-lines base log (pose, ground truth distance, collisions)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._offset = 0
        self._partial = ""

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        with self.path.open() as handle:
            handle.seek(self._offset)
            chunk = handle.read()
            self._offset = handle.tell()
        text = self._partial + chunk
        lines = text.split("\n")
        self._partial = lines.pop()
        return [json.loads(line) for line in lines if line.strip()]


def _apply_base_record(progress: Progress, record: dict[str, Any]) -> None:
    if "x" in record:
        progress.pose = (record["x"], record["y"], math.radians(record.get("yaw_deg", 0.0)))
        progress.poses.append(progress.pose)
    if "distance_to_goal" in record:
        progress.distance_m = float(record["distance_to_goal"])
        if progress.route_m is None:
            progress.route_m = progress.distance_m
    if "travelled_m" in record:
        progress.travelled_m = float(record["travelled_m"])
    if record.get("event") == "collision":
        progress.collisions += 1


def run_demo(config: Config, args: argparse.Namespace, out: IO[str]) -> int:
    run_dir = Path(args.out or f"runs/demo-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    goal_room = args.goal or config.camera.goal_room or "303"
    preset = args.preset or config.camera.preset
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    base_log = run_dir / "base.jsonl"
    env = {
        "IROS__CAMERA__SOURCE": "sim",
        "IROS__CAMERA__PRESET": preset,
        "IROS__CAMERA__GOAL_ROOM": goal_room,
        "IROS__CAMERA__BASE_LOG": str(base_log),
        "HF_HUB_OFFLINE": "1",
    }
    services_log = (run_dir / "services.log").open("w")
    stack = Stack(SERVICES, endpoint, config_path=args.config, out=services_log, env=env)
    stop = INTERRUPTED
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    out.write(f"iros demo: preset {preset}, goal room {goal_room}, run folder {run_dir}\n")
    client_config = config.model_copy(
        update={"zenoh": config.zenoh.model_copy(update={"connect": [endpoint], "mode": "client"})}
    )
    progress = Progress(started=time.monotonic())
    recorder = None
    node: Node | None = None
    arrived = False
    try:
        stack.start()
        node = Node.open("demo", client_config, install_signals=False, setup_logs=False)
        record_cfg = run_dir / "record.yaml"
        record_cfg.write_text(
            f"robot_id: {config.robot_id}\nzenoh:\n  connect: [{endpoint}]\n  mode: client\n"
            # the simulator's building and base log: the MCAP gets the floor plan, pose and route
            f"camera:\n  source: sim\n  preset: {json.dumps(preset)}\n  seed: {config.camera.seed}\n"
            f"  base_log: {json.dumps(str(base_log))}\n"
            + (
                f"  building_file: {json.dumps(str(config.camera.building_file))}\n"
                if config.camera.building_file is not None
                else ""
            )
        )
        recorder = spawn(
            [
                "-m",
                "iros.shared.cli",
                "--config",
                str(record_cfg),
                "record",
                "--out",
                str(run_dir / "trip.mcap"),
            ],
            log_path=run_dir / "record.log",
        )
        decisions = node.subscribe(node.keys.decision, Decision)
        states = node.subscribe(node.keys.executor_state, ExecutorState)
        goals = node.publisher(node.keys.goal, Goal)
        if not _wait_for_services(node, stack, progress, out, stop, timeout=args.startup_timeout):
            return 1
        goal = Goal(
            id=f"demo-{int(time.time())}",
            text=f"go to room {goal_room}",
            destination_text=goal_room,
            stamp=time.time(),
        )
        goals.put(goal)
        out.write(f"goal sent: {goal.text!r}\n")
        tail = BaseLogTail(base_log)
        deadline = time.monotonic() + args.time_limit
        last_print = 0.0
        tty = out.isatty()
        while not stop.is_set() and time.monotonic() < deadline:
            event = node.next_event(0.1)
            if isinstance(event, Received) and event.inbox is decisions:
                decision: Decision = event.message
                if decision.turnover:  # "System Two is thinking": its answer is the decision
                    progress.decisions["turnover"] += 1
                    progress.state = "turnover: waiting for System Two"
                    continue
                progress.decisions[decision.source] += 1
                progress.action = str(decision.action)
                if progress.pose is not None:
                    progress.decided_at.append((progress.pose, decision))
                if decision.action.kind is ActionKind.IDLE:  # System One's arrival or System Two's "here"
                    progress.arrival = decision
            elif isinstance(event, Received) and event.inbox is states:
                progress.on_state(event.message)
            for record in tail.read():
                _apply_base_record(progress, record)
            exited = stack.poll()
            if exited:
                out.write(f"\nservice exited: {exited}\n")
                break
            now = time.monotonic()
            if now - last_print >= (0.2 if tty else 5.0):
                out.write(("\r" if tty else "") + progress.line() + ("" if tty else "\n"))
                out.flush()
                last_print = now
            if progress.arrival is not None and progress.distance_m is not None:
                arrived = progress.distance_m <= ARRIVAL_RADIUS_M
                break
        out.write(("\n" if tty else "") + progress.line() + "\n")
    finally:
        if node is not None:
            progress.counters = _diagnostics(node, ("executor", "matcher"))
            node.close()
        if recorder is not None:
            recorder.send_signal(signal.SIGINT)
            stop_process(recorder, timeout=10.0)
        codes = stack.stop()
        services_log.close()
    report = _report(progress, arrived, goal_room, preset, args, codes, run_dir)
    (run_dir / "report.json").write_text(json.dumps(report, indent=2))
    _plot(preset, config, progress, goal_room, run_dir / "route.png", out)
    verdict = "ARRIVED" if arrived else "did not arrive"
    out.write(f"{verdict}: report {run_dir / 'report.json'}, route {run_dir / 'route.png'}\n")
    return 0 if arrived else 1


def _diagnostics(node: Node, services: tuple[str, ...]) -> dict[str, dict[str, int]]:
    """Each service's counters from diag/<service> (empty when it does not answer)."""
    out: dict[str, dict[str, int]] = {}
    for name in services:
        try:
            diag = node.request(node.keys.diag(name), DiagnosticsRequest(), Diagnostics, timeout=5.0)
            out[name] = dict(diag.counters)
        except Exception as exc:  # a service that died: the report says so, the demo goes on
            out[name] = {}
            print(f"iros demo: no diagnostics from {name}: {exc}", file=sys.stderr)
    return out


def _wait_for_services(
    node: Node, stack: Stack, progress: Progress, out: IO[str], stop: threading.Event, timeout: float
) -> bool:
    deadline = time.monotonic() + timeout
    missing: set[str] = set(SERVICES)
    while time.monotonic() < deadline and not stop.is_set():
        replies = node.session.liveliness().get(node.keys.health_all, timeout=0.5)
        alive = {node.keys.service_of_health_key(str(r.ok.key_expr)) for r in replies if r.ok is not None}
        missing = set(SERVICES) - alive
        if not missing:
            out.write(f"all services alive after {time.monotonic() - progress.started:.1f} s\n")
            return True
        if stack.poll():
            break
        time.sleep(0.3)
    out.write(f"services not alive: {sorted(missing)}; see services.log\n")
    return False


def _report(
    progress: Progress,
    arrived: bool,
    goal_room: str,
    preset: str,
    args: argparse.Namespace,
    codes: dict[str, int],
    run_dir: Path,
) -> dict[str, Any]:
    latencies = [d.latency_ms for _, d in progress.decided_at]
    return {
        "arrived": arrived,
        "preset": preset,
        "goal_room": goal_room,
        "wall_time_s": round(time.monotonic() - progress.started, 2),
        "time_limit_s": args.time_limit,
        "distance_to_goal_m": progress.distance_m,
        "travelled_m": progress.travelled_m,
        "collisions": progress.collisions,
        "route_m": progress.route_m,
        "route_ratio": (round(progress.travelled_m / progress.route_m, 3) if progress.route_m else None),
        "estop_latches": progress.estop_latches,
        "protective_stops": progress.protective_stops,
        "recoveries": progress.counters.get("executor", {}).get("recovery", 0),
        "system2_requests": progress.counters.get("matcher", {}).get("think_requests", 0),
        "system2_requests_while_stopped": progress.counters.get("matcher", {}).get(
            "escalation.asked_while_stopped", 0
        ),
        "system2_suppressed_while_stopped": progress.counters.get("matcher", {}).get(
            "escalation.suppressed_same_scene", 0
        ),
        "system2_asked_again_while_stopped": progress.counters.get("matcher", {}).get(
            "escalation.asked_again_while_stopped", 0
        ),
        "system2_beyond_bound": _beyond_bound(progress.counters.get("matcher", {})),
        "stop_episodes": progress.counters.get("matcher", {}).get("escalation.stop_episodes", 0),
        "counters": progress.counters,
        "load_share": getattr(args, "load", 0.0),
        "decisions": dict(progress.decisions),
        "arrival_decision": progress.arrival.model_dump(mode="json") if progress.arrival else None,
        "decision_latency_ms": {
            "median": sorted(latencies)[len(latencies) // 2] if latencies else None,
            "max": max(latencies) if latencies else None,
        },
        "service_exit_codes": codes,
        "files": sorted(p.name for p in run_dir.iterdir()),
    }


def _plot(preset: str, config: Config, progress: Progress, goal_room: str, path: Path, out: IO[str]) -> None:
    from iros.camera.sim.world import Pose
    from iros.camera.world_setup import building_from
    from iros.eval.plots import route_plot

    building = building_from(config.camera.model_copy(update={"preset": preset, "goal_room": goal_room}))
    poses = [Pose(*p) for p in progress.poses]
    decisions = [(Pose(*p), d) for p, d in progress.decided_at]
    route_plot(building, poses, decisions, path, title=f"iros demo: {preset}, room {goal_room}")


def cmd_demo(args: argparse.Namespace) -> int:
    from iros.shared.cli import config_from_args

    config = config_from_args(args)
    if args.runs < 1:
        print("iros demo: --runs must be at least 1", file=sys.stderr)
        return 2
    if not 0.0 <= args.load < 1.0:
        print(f"iros demo: --load {args.load}: give a share of the CPU in [0, 1), e.g. 0.66", file=sys.stderr)
        return 2
    bound = args.time_limit + args.startup_timeout + 120.0  # the load stops by itself after this
    if args.runs == 1 and args.load == 0.0:
        return run_demo(config, args, sys.stdout)
    base = Path(args.out or f"runs/demo-{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    reports: list[dict[str, Any]] = []
    for k in range(1, args.runs + 1):
        run_args = argparse.Namespace(**{**vars(args), "out": str(base / f"run-{k}")})
        sys.stdout.write(f"--- run {k}/{args.runs} (load {args.load:.0%}) ---\n")
        with CpuLoad(args.load, bound):
            run_demo(config, run_args, sys.stdout)
        report_path = base / f"run-{k}" / "report.json"
        if report_path.exists() and not INTERRUPTED.is_set():
            reports.append(json.loads(report_path.read_text()))
        if INTERRUPTED.is_set():
            sys.stdout.write(f"interrupted: {len(reports)} of {args.runs} runs complete\n")
            break
    summary = summarise(reports, args.runs, args.load)
    summary["command"] = "iros " + " ".join(sys.argv[1:]) if sys.argv[1:] else "iros demo"
    summary["started_utc"] = started
    (base / "summary.json").write_text(json.dumps(summary, indent=2))
    sys.stdout.write(summary_table(summary) + "\n")
    sys.stdout.write(f"summary: {base / 'summary.json'}\n")
    return 0 if summary["arrived"] == args.runs else 1


def _median(values: list[float]) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    mid = len(ordered) // 2
    return ordered[mid] if len(ordered) % 2 else (ordered[mid - 1] + ordered[mid]) / 2.0


def summarise(reports: list[dict[str, Any]], runs: int, load: float) -> dict[str, Any]:
    """N demo reports -> the figures of the reliability table."""
    arrived = [r for r in reports if r.get("arrived")]
    times = [float(r["wall_time_s"]) for r in arrived]
    ratios = [float(r["route_ratio"]) for r in arrived if r.get("route_ratio") is not None]

    def total(key: str) -> int:
        return int(sum(int(r.get(key) or 0) for r in reports))

    return {
        "runs": runs,
        "preset": reports[0].get("preset") if reports else None,
        "goal_room": reports[0].get("goal_room") if reports else None,
        "completed": len(reports),
        "load_share": load,
        "arrived": len(arrived),
        "arrival_time_s": {"median": _median(times), "worst": max(times) if times else None},
        "route_ratio": {"median": _median(ratios), "worst": max(ratios) if ratios else None},
        "collisions": total("collisions"),
        "protective_stops": total("protective_stops"),
        "recoveries": total("recoveries"),
        "estop_latches": total("estop_latches"),
        "system2_requests": total("system2_requests"),
        "system2_requests_while_stopped": total("system2_requests_while_stopped"),
        "system2_suppressed_while_stopped": total("system2_suppressed_while_stopped"),
        "system2_asked_again_while_stopped": total("system2_asked_again_while_stopped"),
        "system2_beyond_bound": total("system2_beyond_bound"),
        "stop_episodes": total("stop_episodes"),
        "per_run": [
            {
                k: r.get(k)
                for k in (
                    "arrived",
                    "wall_time_s",
                    "route_ratio",
                    "collisions",
                    "protective_stops",
                    "recoveries",
                    "estop_latches",
                    "system2_requests",
                    "system2_requests_while_stopped",
                    "system2_asked_again_while_stopped",
                    "system2_suppressed_while_stopped",
                    "system2_beyond_bound",
                    "stop_episodes",
                )
            }
            for r in reports
        ],
    }


def summary_table(summary: dict[str, Any]) -> str:
    def fmt(value: Any, unit: str = "") -> str:
        return (
            "-" if value is None else f"{value:.1f}{unit}" if isinstance(value, float) else f"{value}{unit}"
        )

    t, r = summary["arrival_time_s"], summary["route_ratio"]
    head = (
        "| load | arrived | arrival time median / worst | route ratio median / worst | collisions | "
        "protective stops | recoveries | e-stop latches | System Two asks (while stopped; again in a "
        "stop for a changed view; same view not asked again) | asks beyond once per stop and view |"
    )
    row = (
        f"| {summary['load_share']:.0%} | {summary['arrived']}/{summary['runs']} | "
        f"{fmt(t['median'], ' s')} / {fmt(t['worst'], ' s')} | "
        f"{fmt(r['median'])} / {fmt(r['worst'])} | {summary['collisions']} | "
        f"{summary['protective_stops']} | {summary['recoveries']} | {summary['estop_latches']} | "
        f"{summary['system2_requests']} ({summary['system2_requests_while_stopped']}; "
        f"{summary['system2_asked_again_while_stopped']}; {summary['system2_suppressed_while_stopped']}) | "
        f"{summary.get('system2_beyond_bound', '-')} |"
    )
    return "\n".join([head, "|" + "---|" * 10, row])


def _beyond_bound(matcher: dict[str, int]) -> int:
    """System Two asks beyond the bound (once per stop episode and changed view): asks again
    within a standstill that neither a changed view nor an unanswered question let through."""
    again = matcher.get("escalation.asked_again_while_stopped", 0)
    allowed = matcher.get("escalation.scene_changes", 0) + matcher.get("escalation.unanswered_asked_again", 0)
    return max(0, again - allowed)


def register(sub: Any) -> None:
    p = sub.add_parser("demo", help="drive the simulated robot to a room through every service")
    p.add_argument("--preset", help="building preset (default: camera.preset)")
    p.add_argument("--goal", help="room to go to (default: camera.goal_room, else 303)")
    p.add_argument("--time-limit", type=float, default=600.0, help="seconds of trip before giving up")
    p.add_argument(
        "--startup-timeout", type=float, default=180.0, help="seconds for every service to come up"
    )
    p.add_argument("--out", help="run folder (default: runs/demo-DATE)")
    p.add_argument(
        "--runs", type=int, default=1, help="repeat the trip N times and summarise (run-K folders)"
    )
    p.add_argument(
        "--load", type=float, default=0.0, help="run beside a CPU load occupying this share of every core"
    )
    p.set_defaults(func=cmd_demo)
