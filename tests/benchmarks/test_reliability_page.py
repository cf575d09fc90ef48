"""docs/reliability.md from FIGURE lines: ranges over runs, run count and dates, commands."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import reliability_page

pytestmark = pytest.mark.unit


def _write(folder: Path, run: str, lines: list[dict[str, object]]) -> None:
    (folder / f"{run}.jsonl").write_text("".join(json.dumps(d | {"t": 0.0}) + "\n" for d in lines))


def _line(fault: str, figure: str, value: float, bound: float, unit: str = "s") -> dict[str, object]:
    return {"fault": fault, "figure": figure, "value": value, "bound": bound, "unit": unit}


def test_page_gives_range_over_runs_run_count_dates_and_command(tmp_path: Path) -> None:
    # figures.py writes exactly these lines: the page reads them back as they are
    _write(tmp_path, "run-20261217T205000Z", [
        _line("SIGKILL perception", "stop latency", 0.01, 2.1),
        _line("frame burst", "perception lag behind the newest frame (1815 of 10000 processed)", 0.02, 2.0),
        _line("frame burst", "base/cmd rate (control_hz 20)", 19.2, 20.0, "Hz"),
    ])  # fmt: skip
    _write(tmp_path, "run-20261218T010203Z", [
        _line("SIGKILL perception", "stop latency", 0.05, 2.1),
        _line("frame burst", "perception lag behind the newest frame (2450 of 10000 processed)", 0.16, 2.0),
        _line("frame burst", "base/cmd rate (control_hz 20)", 15.0, 20.0, "Hz"),
    ])  # fmt: skip
    figures = reliability_page.read_runs(tmp_path)
    text = reliability_page.page(
        figures, "python benchmarks/reliability_page.py --runs 2", "a machine", "## Notes\n"
    )
    assert "- runs: 2 (2026-12-17 20:50 UTC, 2026-12-18 01:02 UTC)" in text
    assert "python benchmarks/reliability_page.py --runs 2" in text and "a machine" in text
    rows = {
        r.split(" | ")[2]: r
        for r in text.splitlines()
        if r.startswith("| SIGKILL") or r.startswith("| frame")
    }
    assert "0.010-0.050 s" in rows["stop latency"] and "2 of 2" in rows["stop latency"]
    assert "`pytest -s tests/reliability/test_kill.py -k perception`" in rows["stop latency"]
    # a figure whose name carries the run's count is one row, not one per run
    lag = rows["perception lag behind the newest frame"]
    assert "0.020-0.160 s" in lag and "2/2" in lag
    # rates are lower bounds: 15 Hz of 20 misses the 80 % the test asks for
    rate = rows["base/cmd rate (control_hz 20)"]
    assert ">= 80 % of 20 Hz" in rate and "1/2" in rate
    assert text.rstrip().endswith("## Notes")


def test_a_bad_line_names_its_file(tmp_path: Path) -> None:
    (tmp_path / "run-x.jsonl").write_text('{"fault": "a"}\n')
    with pytest.raises(SystemExit, match=r"run-x\.jsonl:1"):
        reliability_page.read_runs(tmp_path)


def test_the_command_renders_a_folder_of_runs(tmp_path: Path) -> None:
    _write(tmp_path, "run-20261217T205000Z", [_line("router down", "base stop latency", 0.2, 0.9)])
    docs = tmp_path / "reliability.md"
    notes = tmp_path / "notes.md"
    notes.write_text("## What the tests exposed\n\n- something\n")
    rc = reliability_page.main(["--from", str(tmp_path), "--docs", str(docs), "--notes", str(notes)])
    assert rc == 0
    text = docs.read_text()
    assert f"python benchmarks/reliability_page.py --from {tmp_path}" in text
    assert "| router down |" in text and "## What the tests exposed" in text
    assert reliability_page.main(["--from", str(tmp_path / "empty"), "--docs", str(docs)]) == 2


def test_each_run_says_how_it_ended_passed_failed_or_timed_out(tmp_path: Path) -> None:
    # a real pytest run of a tiny suite: its summary line lands in run-*.outcome and the page
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "test_tiny.py").write_text(
        "import time\n"
        "def test_ok():\n    pass\n"
        "def test_bad():\n    assert False\n"
        "def test_also_ok():\n    time.sleep(0.1)\n"
    )
    out = tmp_path / "out"
    out.mkdir()
    path, rc = reliability_page.run_suite(out, [str(suite)], 120)
    assert rc == 1
    outcome = path.with_suffix(".outcome").read_text()
    assert outcome.startswith("1 failed, 2 passed in "), outcome
    _write(out, path.stem, [_line("SIGKILL perception", "stop latency", 0.01, 2.1)])
    text = reliability_page.page(
        reliability_page.read_runs(out), "cmd", "a machine", "", reliability_page.read_outcomes(out)
    )
    assert f"- runs: 1 ({reliability_page.run_date(path.stem)}: 1 failed, 2 passed in " in text


def test_a_run_past_its_time_is_stopped_and_says_so(tmp_path: Path) -> None:
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "test_slow.py").write_text("import time\ndef test_slow():\n    time.sleep(60)\n")
    path, rc = reliability_page.run_suite(tmp_path, [str(suite)], 5)
    assert rc == -1
    assert path.with_suffix(".outcome").read_text().strip() == "timed out after 5 s"


def test_demo_summaries_become_the_n_trip_table_idle_and_loaded(tmp_path: Path) -> None:
    pytest.importorskip("iros.eval.demo")
    from iros.eval.demo import summarise

    report = {
        "arrived": True, "wall_time_s": 80.0, "route_ratio": 1.05, "collisions": 0, "protective_stops": 1,
        "estop_latches": 0, "system2_requests": 6, "system2_beyond_bound": 0,
        "preset": "tiny", "goal_room": "306",
    }  # fmt: skip
    summaries = []
    for load in (0.0, 0.66):
        s = summarise([report, report | {"arrived": False}], 2, load)
        command = "iros --config configs/offline.yaml demo --runs 2" + (" --load 0.66" if load else "")
        summaries.append(s | {"command": command, "started_utc": "2026-12-18 05:00 UTC"})
    paths = []
    for i, s in enumerate(summaries):
        paths.append(tmp_path / f"summary-{i}.json")
        paths[-1].write_text(json.dumps(s))
    _write(tmp_path, "run-20261217T205000Z", [_line("router down", "base stop latency", 0.2, 0.9)])
    docs = tmp_path / "reliability.md"
    argv = ["--from", str(tmp_path), "--docs", str(docs), "--notes", str(tmp_path / "none.md")]
    assert reliability_page.main(argv + [a for p in paths for a in ("--demo", str(p))]) == 0
    text = docs.read_text()
    assert "## The closed loop over N trips" in text
    assert (
        "`iros --config configs/offline.yaml demo --runs 2 --load 0.66` "
        "(tiny, room 306; 2026-12-18 05:00 UTC)" in text
    )
    rows = [r for r in text.splitlines() if r.startswith("| 0%") or r.startswith("| 66%")]
    assert len(rows) == 2 and all("| 1/2 |" in r for r in rows), rows
    assert f"--demo {paths[1]}" in text  # the page's command regenerates it
