"""The one benchmark command: every benchmark, one Markdown report, JSON, docs/benchmarks.md.

    make bench                                   # = .venv/bin/python benchmarks/run_all.py
    .venv/bin/python benchmarks/run_all.py [--budget full|quick|smoke] [--only bus,kfc]
                                           [--out out/bench] [--docs docs/benchmarks.md | --no-docs]
    .venv/bin/python benchmarks/run_all.py --render   # the page again from out/bench/

Each benchmark script runs as its own process (Zenoh is not fork-safe; torch and onnxruntime
thread pools stay apart) with the budget's arguments and ``--json``; its Markdown goes to
``OUT/NAME.md``, its numbers to ``OUT/NAME.json``. Then the targets (ratios against baselines
measured in the same run) are assembled into ``OUT/bench.json``, the bus latency CDF into
``OUT/bus_cdf.png``, and the page into docs/benchmarks.md. The ``full`` budget took 15.9
minutes on an idle 2-core CPU (2026-12-18; the reasoner at the 4B's token counts is half of
it). ``--render`` writes the page again from OUT's files without running anything (for a
change to the page's prose). Each page section names the script and
arguments that printed it. The Gemma3-4B script runs only where torch sees a CUDA GPU;
elsewhere it is listed as skipped.

(One command rather than an ``iros bench`` subcommand: ``benchmarks/`` is not an installed
distribution, so it registers no ``iros.cli`` entry point.)
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import report  # noqa: E402


@dataclass(frozen=True)
class Bench:
    name: str
    title: str
    script: str
    args: dict[str, list[str]]  # per budget
    timeout_s: int  # on an idle 2-core CPU; scaled by TIMEOUT_SCALE (a cap, not a measurement)
    plot: bool = False


BENCHES: tuple[Bench, ...] = (
    Bench(
        "bus", "Bus: codec + runtime vs raw Zenoh", "bench_bus.py",
        {"full": ["--n", "300", "--burst", "200"], "quick": ["--n", "100", "--burst", "100"],
         "smoke": ["--n", "12", "--burst", "10"]},
        120, plot=True,
    ),
    Bench(
        "kfc", "KFC gate vs the 30 fps frame period (classical and SigLIP)", "bench_kfc.py",
        {"full": ["--frames", "40", "--reps", "2", "--siglip-frames", "6"],
         "quick": ["--frames", "15", "--reps", "1", "--siglip-frames", "3"],
         "smoke": ["--frames", "3", "--reps", "1", "--siglip-frames", "1"]},
        480,
    ),
    Bench(
        "perception", "System One perception, per stage (full-size architectures)", "bench_perception.py",
        {"full": ["--reps", "3"], "quick": ["--reps", "1"], "smoke": ["--reps", "1"]},
        480,
    ),
    Bench(
        "matcher", "Matching latency (all-MiniLM-L6-v2)", "bench_matcher.py",
        {"full": ["--scenes", "100", "--cold", "20", "--labelled", "0"],
         "quick": ["--scenes", "30", "--cold", "10", "--labelled", "0"],
         "smoke": ["--scenes", "5", "--cold", "3", "--labelled", "0"]},
        180,
    ),
    Bench(
        "matcher_sim", "Matching on the labelled simulator export: structured vs literal",
        "bench_matcher_sim.py",
        {"full": ["--preset", "tiny", "--routes", "3"], "quick": ["--routes", "2", "--limit", "40"],
         "smoke": ["--routes", "1", "--limit", "6"]},
        600,
    ),
    Bench(
        "reasoner", "System Two on CPU: Gemma3-270M text tower at the 4B's token counts, prefix reuse",
        "bench_reasoner.py",
        {"full": ["--repeats", "5"], "quick": ["--repeats", "2", "--dtypes", "float32"],
         "smoke": ["--repeats", "1", "--budget", "8", "--dtypes", "float32", "--tokens-per-image", "16"]},
        600,
    ),
    Bench(
        "gpu_reasoner_4b", "System Two on GPU: Gemma3-4B architecture, bf16, budget 150",
        "gpu_reasoner_4b.py",
        {"full": ["--repeats", "3"], "quick": ["--repeats", "1"], "smoke": ["--repeats", "1"]},
        580,
    ),
    Bench(
        "effnet", "Trained segmenter (effnet) vs SegFormer-b0; effnet KFC encoder vs the classical one",
        "bench_effnet.py",
        {"full": ["--reps", "3", "--step", "0.25"], "quick": ["--reps", "1", "--step", "0.5"],
         "smoke": ["--reps", "1", "--step", "1.0", "--skip-segmentation"]},
        480,
    ),
    Bench(
        "viewer", "Viewer: CPU and added bus latency with a Foxglove client", "bench_viewer.py",
        {"full": ["--seconds", "15"], "quick": ["--seconds", "6"], "smoke": ["--seconds", "2"]},
        180,
    ),
    Bench(
        "render", "Renderer frame rate", "bench_render.py",
        {"full": ["--seconds", "1.5", "--presets", "tiny,office"],
         "quick": ["--seconds", "0.7", "--presets", "tiny"],
         "smoke": ["--seconds", "0.2", "--presets", "tiny"]},
        120,
    ),
    Bench(
        "executor", "Executor: VP analysis, controller step, closed loop", "bench_executor.py",
        {"full": ["--frames", "30"], "quick": ["--frames", "10"], "smoke": ["--frames", "4"]},
        180,
    ),
)  # fmt: skip

# The machine is shared (other test suites, evals): a loaded one takes several times longer,
# and a cap that fires loses a section. IROS_BENCH_TIMEOUT_SCALE overrides it.
TIMEOUT_SCALE = float(os.environ.get("IROS_BENCH_TIMEOUT_SCALE", "3"))

NOISE = re.compile(r"^(Loading weights|\s*rep \d+/\d+ done|wall time|models built|  \w+/\w+: total)")


def machine_description() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 2**20:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    versions = []
    for module in ("torch", "transformers", "zenoh", "onnxruntime"):
        try:
            from importlib.metadata import version

            dist = {"zenoh": "eclipse-zenoh"}.get(module, module)
            versions.append(f"{module} {version(dist)}")
        except Exception:  # a missing package is just not listed
            pass
    return (
        f"{cpu}, {os.cpu_count()} cores{mem}, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}, " + ", ".join(versions)
    )


def clock(seconds: float) -> str:
    m, s = divmod(int(seconds), 60)
    return f"{m}:{s:02d}"


def clean_markdown(text: str) -> str:
    """A bench's stdout for the page: progress lines dropped, its headings one level down."""
    lines = []
    for line in text.splitlines():
        if NOISE.match(line):
            continue
        if line.startswith("#"):
            line = "#" + line
        lines.append(line)
    return re.sub(r"\n{3,}", "\n\n", "\n".join(lines)).strip()


def run_bench(bench: Bench, budget: str, out: Path, started: float) -> tuple[dict[str, Any] | None, str, str]:
    """(its JSON, its page section, 'ok' or why not)."""
    json_path = out / f"{bench.name}.json"
    json_path.unlink(missing_ok=True)
    cmd = [sys.executable, str(HERE / bench.script), *bench.args[budget], "--json", str(json_path)]
    if bench.plot:
        cmd += ["--plot", str(out / f"{bench.name}_cdf.png")]
    env = os.environ | {"HF_HUB_OFFLINE": "1", "PYTHONUNBUFFERED": "1"}
    t0 = time.perf_counter()
    cap = round(bench.timeout_s * TIMEOUT_SCALE)
    try:
        proc = subprocess.run(
            cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=cap, check=False
        )
        rc, stdout, stderr = proc.returncode, proc.stdout, proc.stderr
    except subprocess.TimeoutExpired as exc:
        rc, stdout = -1, (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        stderr = f"timed out after {cap} s"
    took = time.perf_counter() - t0
    (out / f"{bench.name}.md").write_text(stdout)
    data = json.loads(json_path.read_text()) if rc == 0 and json_path.is_file() else None
    if bench.name == "gpu_reasoner_4b" and rc == 2 and "no CUDA GPU" in (stderr or ""):
        status = "skipped: no CUDA GPU on this machine (runs where one is lent)"
    elif rc != 0:
        tail = (stderr or "").strip().splitlines()[-3:]
        status = f"FAILED (exit {rc}): " + " / ".join(tail)
    else:
        status = "ok"
    total = clock(time.perf_counter() - started)
    print(f"      {bench.name}: {status}, {took:.0f} s (total {total})", flush=True)
    if data is not None:
        data.setdefault("_wall_s", took)
    return data, section_body(bench, budget, stdout, status), status


def section_body(bench: Bench, budget: str, stdout: str, status: str) -> str:
    args = " ".join(bench.args[budget])
    printed_by = f"Printed by `python benchmarks/{bench.script} {args}` (JSON: `{bench.name}.json`)."
    body = printed_by + "\n\n" + (clean_markdown(stdout) if status == "ok" else f"_{status}_")
    if bench.plot and status == "ok":
        body += f"\n\n![{bench.name} latency CDF]({bench.name}_cdf.png)"
    return body


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", choices=["full", "quick", "smoke"], default="full")
    parser.add_argument("--only", help="comma-separated names: " + ",".join(b.name for b in BENCHES))
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench")
    parser.add_argument("--docs", type=Path, default=ROOT / "docs" / "benchmarks.md")
    parser.add_argument("--no-docs", action="store_true", help="do not write the docs page")
    parser.add_argument(
        "--render", action="store_true", help="write the page again from OUT's files; runs no benchmark"
    )
    args = parser.parse_args(argv)
    if args.render:
        return render(args)
    selected = [b for b in BENCHES if not args.only or b.name in args.only.split(",")]
    if args.only and len(selected) != len(args.only.split(",")):
        parser.error(f"--only: unknown name in {args.only!r}")
    args.out.mkdir(parents=True, exist_ok=True)
    machine = machine_description()
    load_start = os.getloadavg()
    date = dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"benchmarks ({args.budget}): {len(selected)} to run on {machine}", flush=True)
    started = time.perf_counter()
    results: dict[str, dict[str, Any] | None] = {}
    statuses: dict[str, str] = {}
    sections: list[tuple[str, str]] = []
    for i, bench in enumerate(selected, 1):
        elapsed = clock(time.perf_counter() - started)
        print(f"[{i}/{len(selected)}] {bench.name}: {bench.title} (elapsed {elapsed})", flush=True)
        data, body, statuses[bench.name] = run_bench(bench, args.budget, args.out, started)
        results[bench.name] = data
        sections.append((bench.title, body))
    wall = time.perf_counter() - started
    load_end = os.getloadavg()
    machine_line = (
        f"{machine}; load average (1 min) {load_start[0]:.1f} at the start, {load_end[0]:.1f} at the end "
        "(the machine is shared)"
    )
    items = report.targets(results)
    command = (
        "make bench"
        if args.budget == "full" and not args.only
        else ("python benchmarks/run_all.py " + " ".join(argv if argv is not None else sys.argv[1:]))
    )
    page = report.docs_page(
        command=command,
        date=date,
        machine=machine_line,
        wall_s=wall,
        items=items,
        system_one=report.system_one_table(results.get("perception"), results.get("matcher")),
        sections=sections,
        notes=report.notes(items, results),
    )
    combined = {
        "command": command,
        "date": date,
        "machine": machine_line,
        "budget": args.budget,
        "wall_s": wall,
        "targets": [t.as_dict() for t in items],
        "statuses": statuses,
        "results": {k: _without_samples(v) for k, v in results.items()},
    }
    (args.out / "bench.json").write_text(json.dumps(combined, indent=2))
    write_page(page, args)
    print("\n" + page)
    print(f"\nall benchmarks in {clock(wall)}; JSON {args.out / 'bench.json'}"
          + ("" if args.no_docs else f"; page {args.docs}"))  # fmt: skip
    failed = [b for b, r in results.items() if r is None and b != "gpu_reasoner_4b"]
    return 1 if failed else 0


def write_page(page: str, args: argparse.Namespace) -> None:
    (args.out / "report.md").write_text(page)
    if not args.no_docs:
        args.docs.parent.mkdir(parents=True, exist_ok=True)
        if (args.out / "bus_cdf.png").is_file():
            (args.docs.parent / "benchmarks_bus_cdf.png").write_bytes((args.out / "bus_cdf.png").read_bytes())
            page = page.replace("](bus_cdf.png)", "](benchmarks_bus_cdf.png)")
        args.docs.write_text(page)


def render(args: argparse.Namespace) -> int:
    """The page again from a finished run's files in OUT (its bench.json, each NAME.json and
    NAME.md), no benchmark rerun: for a change to the page's prose or layout."""
    combined = json.loads((args.out / "bench.json").read_text())
    budget = combined["budget"]
    results: dict[str, dict[str, Any] | None] = {}
    sections: list[tuple[str, str]] = []
    for bench in BENCHES:
        if bench.name not in combined["results"]:
            continue
        path = args.out / f"{bench.name}.json"
        results[bench.name] = json.loads(path.read_text()) if path.is_file() else None
        status = combined.get("statuses", {}).get(bench.name) or ("ok" if path.is_file() else "not run")
        stdout = (args.out / f"{bench.name}.md").read_text() if status == "ok" else ""
        sections.append((bench.title, section_body(bench, budget, stdout, status)))
    items = report.targets(results)
    page = report.docs_page(
        command=combined["command"],
        date=combined["date"],
        machine=combined["machine"],
        wall_s=combined["wall_s"],
        items=items,
        system_one=report.system_one_table(results.get("perception"), results.get("matcher")),
        sections=sections,
        notes=report.notes(items, results),
    )
    write_page(page, args)
    print(f"page rendered from {args.out / 'bench.json'}" + ("" if args.no_docs else f" into {args.docs}"))
    return 0


def _without_samples(data: Any) -> Any:
    """bench.json keeps the summaries; raw latency samples stay in the per-bench JSON."""
    if isinstance(data, dict):
        return {k: _without_samples(v) for k, v in data.items() if k not in ("samples_ms",)}
    return data


if __name__ == "__main__":
    sys.exit(main())
