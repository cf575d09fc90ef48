"""The demo stack end to end: every service its own process, a real router, the simulator."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.integration, pytest.mark.slow]


@pytest.mark.timeout(1200)
def test_demo_arrives_at_room_306_through_the_junction(tmp_path: Path) -> None:
    """306 is in the left branch: the junction is a turnover System Two answers, and the turn
    into the branch is the executor's (on the 303 route System One alone decides)."""
    run = tmp_path / "run"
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
            "306",
            "--time-limit",
            "600",
            "--out",
            str(run),
        ],
        capture_output=True,
        text=True,
        timeout=1100,
    )
    tail = (
        proc.stdout[-3000:] + (run / "services.log").read_text()[-4000:]
        if (run / "services.log").exists()
        else ""
    )
    assert proc.returncode == 0, tail
    report = json.loads((run / "report.json").read_text())
    assert report["arrived"] is True
    assert report["distance_to_goal_m"] <= 2.5
    assert report["decisions"].get("system1", 0) >= 1, report["decisions"]
    assert report["decisions"].get("system2", 0) >= 1, report["decisions"]  # a turnover the reasoner answered
    assert report["collisions"] == 0
    assert (run / "route.png").stat().st_size > 10_000
    assert (run / "trip.mcap").stat().st_size > 10_000
    assert all(code == 0 for code in report["service_exit_codes"].values()), report["service_exit_codes"]
