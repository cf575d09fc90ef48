"""docs/reliability.md from the reliability tests' FIGURE lines, by one command.

    .venv/bin/python benchmarks/reliability_page.py --runs 3          # run the suite 3x, write the page
    .venv/bin/python benchmarks/reliability_page.py --from out/reliability   # re-render, no run

Each run is ``pytest -q -s tests/reliability`` with ``IROS_RELIABILITY_FIGURES`` pointing at
``OUT/run-<UTC time>.jsonl`` (tests/reliability/figures.py appends one JSON line per measured
figure). The page is rendered from every run file in OUT: per figure its bound, the range
over the runs (min-max) and the number of runs that measured it, the pytest command that
prints it, and the run count and dates in the page itself. The prose (what the tests
exposed, the fixes, the knobs) is docs/reliability_notes.md, appended as it is.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import re
import subprocess
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

INTRO = """\
Every figure below comes from a test in `tests/reliability/` that injects the fault into a
running stack: a real Zenoh router, every service in its own process (`iros service NAME`,
the code a container runs), the simulator as camera source and base (`tiny` preset, configs
from `configs/offline.yaml`). Stops are read from the simulated base's own log
(`camera.base_log`: `moving` / `stopped` / `collision` events with wall times), not from what
the executor believes it sent. Each test is bounded in time and stops by itself.

Security (user/password authentication, router ACL on `decision` and `base/cmd`, `iros
security init`) and codec-level fuzzing are covered by `tests/shared/test_security.py` and
`tests/shared/test_codec_fuzz.py`; see [deploy docs](../deploy) for real credentials."""

# fault (as the tests report it) -> (what must hold, the pytest selection that prints it)
FAULTS: dict[str, tuple[str, str]] = {
    "SIGKILL perception": ("base stopped (base log); resumes after restart", "test_kill.py -k perception"),
    "SIGKILL matcher": ("base stopped; resumes after restart", "test_kill.py -k matcher"),
    "SIGKILL reasoner": (
        "the base stops at the first turnover after the kill (from that turnover's Hold)",
        "test_kill.py -k reasoner",
    ),
    "SIGKILL executor": ("base stopped by the last command's TTL", "test_kill.py -k executor"),
    "SIGKILL camera": ("executor commands only stops", "test_kill.py -k camera"),
    "matcher restart": ("trip resumed from matcher.state_dir, no new table request", "test_persistence.py"),
    "router down": ("base stopped (commands cannot reach it: TTL)", "test_router.py -k router_restart"),
    "router restart": ("every client back; the trip goes on", "test_router.py -k router_restart"),
    "reasoner link cut": (
        "turnovers end in a timeout Hold; System Two back when the link returns",
        "test_router.py -k cut_link",
    ),
    "frame burst": (
        "1,000 frame sets/s for 10 s: newest-first, bounded memory, control loop at rate",
        "test_load.py",
    ),
    "live fuzzing": ("no process dies, every reject counted in diag/{service}", "test_fuzz_live.py"),
}
# Figures whose name carries a per-run count: grouped without it.
VOLATILE = re.compile(r"\s*\(\d[\d,]* of \d[\d,]* processed\)")


@dataclass(frozen=True)
class Figure:
    fault: str
    figure: str
    value: float
    bound: float
    unit: str
    run: str  # the run file's name


def read_runs(folder: Path) -> list[Figure]:
    """Every FIGURE line of every ``run-*.jsonl`` in ``folder``; a bad line names its file."""
    out: list[Figure] = []
    for path in sorted(folder.glob("run-*.jsonl")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                d = json.loads(line)
                out.append(
                    Figure(
                        d["fault"], d["figure"], float(d["value"]), float(d["bound"]), d["unit"], path.stem
                    )
                )
            except (ValueError, KeyError, TypeError) as exc:
                raise SystemExit(f"reliability_page: {path}:{n}: not a FIGURE line ({exc})") from None
    return out


def run_date(run: str) -> str:
    """'run-20261217T2050Z' -> '2026-12-17 20:50 UTC'."""
    m = re.fullmatch(r"run-(\d{4})(\d{2})(\d{2})T(\d{2})(\d{2})(\d{2})?Z", run)
    return f"{m[1]}-{m[2]}-{m[3]} {m[4]}:{m[5]} UTC" if m else run


def _bound(f: Figure) -> str:
    # Rates are lower bounds (the tests require >= 80 % of them); the rest are upper bounds.
    return f">= 80 % of {f.bound:g} {f.unit}" if f.unit == "Hz" else f"<= {f.bound:g} {f.unit}"


def _fmt(v: float) -> str:
    return f"{v:.3f}" if abs(v) < 10 else f"{v:.1f}"


def table(figures: Sequence[Figure]) -> list[str]:
    groups: dict[tuple[str, str], list[Figure]] = {}
    for f in figures:
        groups.setdefault((f.fault, VOLATILE.sub("", f.figure)), []).append(f)
    runs = sorted({f.run for f in figures})
    lines = [
        "| fault | what must hold | figure | bound | measured (min-max over runs) | runs | within bound "
        "| command |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (fault, figure), fs in groups.items():
        values = [f.value for f in fs]
        lo, hi = min(values), max(values)
        first = fs[0]
        ok = sum(
            (v >= 0.8 * f.bound) if f.unit == "Hz" else (v <= f.bound)
            for v, f in zip(values, fs, strict=True)
        )
        hold, selection = FAULTS.get(fault, ("", ""))
        command = (
            f"`pytest -s tests/reliability/{selection}`" if selection else "`pytest -s tests/reliability`"
        )
        measured = f"{_fmt(lo)} {first.unit}" if lo == hi else f"{_fmt(lo)}-{_fmt(hi)} {first.unit}"
        lines.append(
            f"| {fault} | {hold} | {figure} | {_bound(first)} | {measured} | "
            f"{len({f.run for f in fs})} of {len(runs)} | {ok}/{len(fs)} | {command} |"
        )
    return lines


def read_outcomes(folder: Path) -> dict[str, str]:
    """Each run's pytest outcome (``run-*.outcome``: its summary line, e.g. '13 passed in 301s')."""
    return {p.stem: p.read_text().strip() for p in sorted(folder.glob("run-*.outcome"))}


def page(
    figures: Sequence[Figure],
    command: str,
    machine: str,
    notes: str,
    outcomes: dict[str, str] | None = None,
    demos: Sequence[dict[str, object]] = (),
) -> str:
    runs = sorted({f.run for f in figures})
    outcomes = outcomes or {}
    dates = ", ".join(run_date(r) + (f": {outcomes[r]}" if r in outcomes else "") for r in runs)
    lines = [
        "# Reliability: faults injected for real",
        "",
        "Generated from the reliability tests' FIGURE lines; do not edit by hand (rerun it):",
        "",
        "```",
        command,
        "```",
        "",
        f"- runs: {len(runs)} ({dates})",
        f"- machine: {machine}",
        "- each run: `HF_HUB_OFFLINE=1 .venv/bin/pytest -q -s tests/reliability` with "
        "`IROS_RELIABILITY_FIGURES` set; the per-run JSON lines are kept in the output folder",
        "",
        INTRO,
        "",
        "## Faults, bounds and measured figures",
        "",
        *table(figures),
        "",
        "A figure a run did not print (its test failed or was skipped) is missing from that run: "
        "the `runs` column says how many printed it.",
        "",
    ]
    if demos:
        lines += demo_section(demos)
    if notes.strip():
        lines += [notes.strip(), ""]
    return "\n".join(lines)


def demo_section(summaries: Sequence[dict[str, object]]) -> list[str]:
    """The closed loop over N trips, idle and loaded: each ``iros demo --runs N`` summary as
    one row of its own table (iros.eval.demo.summary_table), with the command and date."""
    from iros.eval.demo import summary_table

    lines = [
        "## The closed loop over N trips (`iros demo --runs N [--load SHARE]`)",
        "",
        "The whole stack as `make demo` runs it (every service its own process, the simulated base), "
        "N trips in a row; with `--load` a CPU load (`python -m iros.shared.load`) takes that share "
        "of every core for the whole run. Arrival time is wall time from the goal to arrival; the "
        "route ratio is metres travelled over the shortest route.",
        "",
    ]
    for s in summaries:
        head, rule, row = summary_table(s).splitlines()
        where = f"{s.get('preset', '?')}, room {s.get('goal_room', '?')}"
        lines += [
            f"`{s.get('command', 'iros demo')}` ({where}; {s.get('started_utc', 'date not recorded')}):",
            "",
        ]
        lines += [head, rule, row, ""]
    return lines


def machine_line() -> str:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from run_all import machine_description

    load = os.getloadavg()[0]
    return (
        f"{machine_description()}; load average (1 min) {load:.1f} when the page was written "
        "(the machine is shared)"
    )


SUMMARY = re.compile(r"^=*\s*(\d+ (passed|failed|error|skipped).*? in [\d.]+s.*?)\s*=*$")


def run_suite(out: Path, selection: Iterable[str], timeout_s: int) -> tuple[Path, int]:
    """One run of the suite; its FIGURE lines go to ``run-<UTC>.jsonl`` and its pytest summary
    line (or the timeout) to ``run-<UTC>.outcome``, so the page says how each run ended."""
    stamp = dt.datetime.now(dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    path = out / f"run-{stamp}.jsonl"
    env = os.environ | {"IROS_RELIABILITY_FIGURES": str(path), "HF_HUB_OFFLINE": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-s", "-p", "no:cacheprovider", *selection]
    outcome = f"timed out after {timeout_s} s"
    rc = -1
    try:
        with subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True) as proc:
            assert proc.stdout is not None
            try:
                for line in _lines_until(proc, timeout_s):
                    print(line, end="", flush=True)  # the run's output as it comes
                    m = SUMMARY.match(line.strip())
                    if m:
                        outcome = m[1]
                rc = proc.wait()
            except subprocess.TimeoutExpired:
                proc.kill()
    except OSError as exc:
        outcome = f"did not start ({exc})"
    if rc != 0 and not outcome.startswith(("timed", "did")) and "failed" not in outcome:
        outcome += f" (exit {rc})"
    path.with_suffix(".outcome").write_text(outcome + "\n")
    return path, rc


def _lines_until(proc: subprocess.Popen[str], timeout_s: int) -> Iterable[str]:
    """The process's stdout lines; TimeoutExpired once ``timeout_s`` have passed."""
    import threading

    timer = threading.Timer(timeout_s, proc.kill)
    timer.start()
    try:
        assert proc.stdout is not None
        yield from proc.stdout
    finally:
        expired = not timer.is_alive()
        timer.cancel()
    if expired:
        raise subprocess.TimeoutExpired(proc.args, timeout_s)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs of the suite before rendering")
    parser.add_argument("--from", dest="source", type=Path, help="render the runs in this folder (no run)")
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "reliability")
    parser.add_argument("--docs", type=Path, default=ROOT / "docs" / "reliability.md")
    parser.add_argument("--notes", type=Path, default=ROOT / "docs" / "reliability_notes.md")
    parser.add_argument("--tests", default="tests/reliability", help="pytest selection (default: the suite)")
    parser.add_argument("--timeout-s", type=int, default=1200, help="per run")
    parser.add_argument(
        "--demo",
        type=Path,
        action="append",
        default=[],
        help="an `iros demo --runs N` summary.json to add as a row (repeatable: idle, loaded)",
    )
    args = parser.parse_args(argv)
    folder = args.source or args.out
    if args.source is None:
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(args.runs):
            path, rc = run_suite(folder, args.tests.split(), args.timeout_s)
            print(f"reliability run {i + 1}/{args.runs}: exit {rc}, figures in {path}", flush=True)
        command = "python benchmarks/reliability_page.py " + " ".join(
            argv if argv is not None else sys.argv[1:]
        )
    else:
        command = f"python benchmarks/reliability_page.py --from {args.source}"
    figures = read_runs(folder)
    if not figures:
        print(f"reliability_page: no FIGURE lines in {folder}/run-*.jsonl", file=sys.stderr)
        return 2
    notes = args.notes.read_text() if args.notes.is_file() else ""
    demos = [json.loads(p.read_text()) for p in args.demo]
    if args.demo:
        command += "".join(f" --demo {p}" for p in args.demo) if args.source is not None else ""
    args.docs.write_text(page(figures, command.strip(), machine_line(), notes, read_outcomes(folder), demos))
    print(f"reliability_page: {len({f.run for f in figures})} run(s), {len(figures)} figures -> {args.docs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
