"""The demo stack end to end: every service its own process, a real router, the simulator."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.integration, pytest.mark.slow]


def _demo(run: Path, goal: str, time_limit: float, *extra: str) -> None:
    """`iros demo` as a user runs it; it must exit 0 (arrival). Its reports are under `run`."""
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "iros.shared.cli",
            "--config",
            str(REPO / "configs" / "offline.yaml"),
            "demo",
            "--preset",
            "tiny",
            "--goal",
            goal,
            "--time-limit",
            str(time_limit),
            "--out",
            str(run),
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=time_limit + 600,
    )
    tail = (
        proc.stdout[-3000:] + (run / "services.log").read_text()[-4000:]
        if (run / "services.log").exists()
        else proc.stdout[-3000:] + proc.stderr[-3000:]
    )
    assert proc.returncode == 0, tail


# Generous limits: the trip is bounded by events (arrival), and a loaded machine (CI beside
# other jobs, or the Jetson running every model) is slower, not wrong.
@pytest.mark.timeout(1800)
def test_demo_arrives_at_room_306_through_the_junction(tmp_path: Path) -> None:
    """306 is in the left branch: the junction is a turnover System Two answers, and the turn
    into the branch is the executor's (on the 303 route System One alone decides)."""
    run = tmp_path / "run"
    _demo(run, "306", 900)
    report = json.loads((run / "report.json").read_text())
    assert report["arrived"] is True
    assert report["distance_to_goal_m"] <= 2.5
    assert report["decisions"].get("system1", 0) >= 1, report["decisions"]
    assert report["decisions"].get("system2", 0) >= 1, report["decisions"]  # a turnover the reasoner answered
    assert report["collisions"] == 0
    assert report["estop_latches"] == 0
    assert (run / "route.png").stat().st_size > 10_000
    assert (run / "trip.mcap").stat().st_size > 10_000
    assert all(code == 0 for code in report["service_exit_codes"].values()), report["service_exit_codes"]


@pytest.mark.timeout(1800)
def test_demo_arrives_beside_a_cpu_load_without_latches_or_escalation_storms(tmp_path: Path) -> None:
    """The same stack with two thirds of every core taken by a load (iros.shared.load): it is
    slower, and it still arrives, with no e-stop latch, no collision, and System Two asked at
    most once per stop episode and scene."""
    run = tmp_path / "summary"
    _demo(run, "303", 900, "--runs", "1", "--load", "0.66")
    summary = json.loads((run / "summary.json").read_text())
    assert summary["arrived"] == 1, summary
    report = json.loads((run / "run-1" / "report.json").read_text())
    assert report["load_share"] == 0.66
    assert report["collisions"] == 0 and report["estop_latches"] == 0, report
    matcher = report["counters"]["matcher"]
    # asked again during one standstill only for a changed view, never the same scene twice
    again = matcher.get("escalation.asked_again_while_stopped", 0)
    assert again <= matcher.get("escalation.scene_changes", 0), matcher
    assert report["system2_beyond_bound"] == 0, matcher
