"""Closed-loop episodes on the tiny preset: deterministic, and the robot really drives."""

from __future__ import annotations

from pathlib import Path

import pytest

from iros.camera.sim.building import make_building
from iros.eval.episode import EpisodeSpec, run_episode
from iros.eval.report import write_report
from iros.eval.settings import VARIANTS, EvalSettings

pytestmark = pytest.mark.integration

# short System Two latencies and a short time limit keep the test quick; the logic is the same
FAST = EvalSettings(
    width=160,
    height=120,
    system_two_s=(1.0, 1.0),
    table_s=(1.0, 1.0),
    time_limit_s=8.0,
    time_limit_s_per_m=0.0,
)


def comparable(record):  # type: ignore[no-untyped-def]
    data = record.to_json()
    data.pop("wall_s")
    data.pop("stage_ms")  # measured wall time per stage: the only thing allowed to differ
    return data


def test_an_episode_is_a_pure_function_of_its_inputs(cores) -> None:  # type: ignore[no-untyped-def]
    spec = EpisodeSpec("tiny", "306", 0, VARIANTS["iros"])
    first = run_episode(spec, cores, FAST, make_building("tiny"))
    second = run_episode(spec, cores, FAST, make_building("tiny"))
    assert comparable(first) == comparable(second)
    # the trip got going: a table was asked for, scenes were decided, and System Two's
    # answer to the first turnover (same seq as its Hold) moved the base
    assert first.vlm_calls >= 1
    assert first.decisions, "no decision reached the executor"
    assert first.distance_m > 0.3
    assert first.frames and all(f.label_action is not None for f in first.frames)
    assert first.sim_time_s == pytest.approx(8.0, abs=0.1)


def test_vlm_only_sends_every_decision_to_system_two(cores, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    spec = EpisodeSpec("tiny", "306", 0, VARIANTS["vlm_only"])
    short = FAST.model_copy(update={"time_limit_s": 5.0})
    record = run_episode(spec, cores, short, make_building("tiny"))
    assert record.decisions and {d.source for d in record.decisions} == {"system2"}
    assert all(d.latency_s >= 1.0 for d in record.decisions)  # waited for the modelled System Two
    assert record.vlm_calls == len([f for f in record.frames if f.turnover_taken])
    data = write_report([record], short, tmp_path, command="iros eval --test", wall_s=1.0, workers=1)
    assert (tmp_path / "results.md").read_text().count("| VLM-only") >= 1
    assert data["summaries"]["vlm_only"]["system_one_share"] == 0.0
    for name in ("accuracy_latency", "occupancy", "latency_breakdown", "latency_histogram", "time_distance"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    assert len(list((tmp_path / "routes").glob("*.png"))) == 1


def test_vlm_only_keeps_the_last_action_between_inferences_and_stop_and_wait_does_not(cores) -> None:  # type: ignore[no-untyped-def]
    # System Two at 3 s: the paper's baseline robot drives on between its answers; the
    # stop-and-wait variant stands still for each one, so it covers much less ground
    slow = FAST.model_copy(update={"system_two_s": (3.0, 3.0), "time_limit_s": 14.0})
    moving = run_episode(
        EpisodeSpec("tiny", "306", 0, VARIANTS["vlm_only"]), cores, slow, make_building("tiny")
    )
    stop = run_episode(
        EpisodeSpec("tiny", "306", 0, VARIANTS["vlm_only_stop"]), cores, slow, make_building("tiny")
    )
    for record in (moving, stop):
        assert record.decisions and {d.source for d in record.decisions} == {"system2"}
        assert record.vlm_calls >= 3
    assert moving.distance_m > stop.distance_m + 1.0, (moving.distance_m, stop.distance_m)
    assert moving.system_two_wait_s < stop.system_two_wait_s
    # between inferences the frames System Two could not take are recorded with the action
    # in force (per-frame accuracy covers the whole drive), and none of them is a turnover
    between = [f for f in moving.frames if not f.is_key]
    assert len(between) > len(moving.frames) // 2
    assert all(not f.turnover_taken for f in between)
    assert any(f.decided == "Forward" for f in between)


def test_only_the_oracle_variant_reads_the_simulators_label_images(cores) -> None:  # type: ignore[no-untyped-def]
    import numpy as np

    from iros.camera.sim.world import CameraRig, SimWorld
    from iros.shared.images import decode_camera

    oracle = VARIANTS["iros_gt_masks"]
    assert [v.name for v in VARIANTS.values() if v.segmentation is not None] == ["iros_gt_masks"]
    assert cores.config.perception.segmentation == "effnet"  # the offline default: the trained segmenter
    assert cores.segmenter_for(oracle).name == "sim_labels"
    for variant in VARIANTS.values():
        if variant is not oracle:
            assert cores.segmenter_for(variant).name == "effnet", variant.name
    # the oracle's masks are the label images; the headline's are the segmenter's own
    building = make_building("tiny")
    world = SimWorld(building, pose=building.start_pose, rig=CameraRig.default(160, 120))
    frames = world.frame_set(1, 0.0)
    images = [decode_camera(c) for c in frames.cameras]
    views = world.render()
    truth = [views[c.camera].labels for c in frames.cameras]
    masks = cores.segmenter_for(oracle).segment(images, frames.cameras)
    assert all(np.array_equal(m, t) for m, t in zip(masks, truth, strict=True))
    learned = cores.segmenter_for(VARIANTS["iros"]).segment(images, frames.cameras)
    assert not all(np.array_equal(m, t) for m, t in zip(learned, truth, strict=True))
