"""Open-loop scoring of a tiny exported dataset, through the library and the CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from iros.camera.sim.building import make_building
from iros.camera.sim.export import export_dataset
from iros.camera.sim.world import CameraRig
from iros.eval.open_loop import DatasetError, read_dataset, score_dataset
from iros.eval.settings import VARIANTS, EvalSettings

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ds")
    export_dataset(make_building("tiny"), out, ["301"], CameraRig.default(160, 120), spacing_m=1.5)
    return out


def test_scores_every_labelled_frame_per_configuration(cores, dataset: Path) -> None:  # type: ignore[no-untyped-def]
    _, _, rows = read_dataset(dataset)
    variants = [VARIANTS["iros"], VARIANTS["vlm_only"]]
    meta, scores = score_dataset(dataset, cores, variants, EvalSettings(), progress=False)
    assert meta["building"] == "tiny"
    iros, vlm = scores
    assert iros.frames == vlm.frames == len(rows) >= 3
    for s in scores:
        assert s.accuracy is not None and 0.0 <= s.accuracy <= 1.0
    # VLM-only: every frame is a key frame and goes to System Two, so nothing is System One's
    assert vlm.system_one_share == 0.0
    assert vlm.vlm_calls == vlm.frames
    assert vlm.mean_latency_per_frame_s is not None and vlm.mean_latency_per_frame_s > 17.0
    # IROS: the trip starts with a table request
    assert iros.vlm_calls >= 1


def test_a_folder_that_is_not_a_dataset_is_named_with_the_fix(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="iros sim export"):
        read_dataset(tmp_path)
    (tmp_path / "metadata.json").write_text(json.dumps({"format": "other"}))
    (tmp_path / "labels.csv").write_text("index\n")
    with pytest.raises(DatasetError, match="field format"):
        read_dataset(tmp_path)


def test_cli_refuses_a_folder_that_is_not_a_dataset(tmp_path: Path) -> None:
    env = {**os.environ, "HF_HUB_OFFLINE": "1"}
    cmd = [
        sys.executable,
        "-m",
        "iros.shared.cli",
        "eval",
        "--dataset",
        str(tmp_path / "nope"),
        "--out",
        str(tmp_path),
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 2
    assert "--dataset" in done.stderr and "iros sim export" in done.stderr
