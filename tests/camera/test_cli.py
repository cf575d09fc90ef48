"""`iros sim export` and the contact sheet, as a user runs them."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

from iros.camera.sim.building import make_building
from iros.camera.sim.contact_sheet import sheet
from iros.shared.messages import Action, ActionKind

pytestmark = pytest.mark.integration


def _iros(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "iros.shared.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_sim_export_writes_a_paper_style_dataset(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    done = _iros("sim", "export", "--preset", "tiny", "--out", str(out), "--goals", "306", "--width", "64",
                 "--height", "48")  # fmt: skip
    assert done.returncode == 0, done.stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["format"] == "iros-sim-dataset/1" and meta["spacing_m"] == 0.5
    rows = list(csv.DictReader((out / "labels.csv").open()))
    assert len(rows) == meta["frames"] == meta["routes"][0]["frames"]
    # every 50 cm along the route: consecutive rows are half a metre apart
    first, second = rows[0], rows[1]
    assert abs(float(second["x"]) - float(first["x"])) == pytest.approx(0.5)
    actions = [Action.parse(r["action"]).kind for r in rows]
    assert actions[0] == ActionKind.FORWARD and actions[-1] == ActionKind.IDLE
    assert ActionKind.CCW in actions and any(r["turnover"] == "1" for r in rows)
    for cam in ("left", "front", "right"):
        assert (out / rows[0][cam]).is_file() and (out / rows[0][f"{cam}_labels"]).is_file()


def test_sim_export_rejects_an_unknown_room(tmp_path: Path) -> None:
    done = _iros("sim", "export", "--preset", "tiny", "--out", str(tmp_path / "x"), "--goals", "306,999")
    assert done.returncode == 2
    assert "room '999' is not in building 'tiny'" in done.stderr
    assert not (tmp_path / "x" / "labels.csv").exists()


def test_contact_sheet_shows_three_cameras_and_their_labels() -> None:
    image = sheet(make_building("tiny"), 160, 120)
    assert image.shape == (28 + 2 * 120, 3 * 160, 3)
