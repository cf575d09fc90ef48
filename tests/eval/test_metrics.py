"""The §6 metrics on hand-made episode records."""

from __future__ import annotations

import json

import pytest

from iros.eval.metrics import confusion, junction_encounters, occupancy, summarise
from iros.eval.records import DecisionRecord, EpisodeRecord, FrameRecord

pytestmark = pytest.mark.unit


def frame(
    seq: int,
    *,
    key: bool = True,
    need: bool = False,
    took: bool = False,
    label: str = "Forward",
    decided: str | None = "Forward",
    junction: str | None = None,
) -> FrameRecord:
    return FrameRecord(
        seq=seq,
        t=float(seq),
        x=0.0,
        y=0.0,
        yaw=0.0,
        is_key=key,
        label_action=label,
        label_turnover=need,
        junction=junction if need else None,
        distance_to_goal=5.0,
        turnover_taken=took,
        decided=decided,
        decided_source="system1",
    )


def decision(seq: int, source: str, latency: float) -> DecisionRecord:
    return DecisionRecord(
        seq=seq, t=float(seq), action="Forward", source=source, latency_s=latency, x=0.0, y=0.0, yaw=0.0
    )


def episode(
    frames: list[FrameRecord],
    decisions: list[DecisionRecord],
    *,
    success: bool = True,
    time_s: float = 100.0,
    dist: float = 20.0,
    calls: int = 4,
) -> EpisodeRecord:
    return EpisodeRecord(
        variant="iros",
        preset="tiny",
        goal="306",
        seed=0,
        success=success,
        arrived=success,
        sim_time_s=time_s,
        distance_m=dist,
        route_length_m=21.0,
        final_distance_to_goal_m=1.0,
        vlm_calls=calls,
        collisions=0,
        wall_s=1.0,
        end_reason="idle (arrival)",
        frames=frames,
        decisions=decisions,
    )


def test_confusion_counts_key_frames_only_and_gives_recall() -> None:
    frames = [
        frame(1, need=True, took=True),
        frame(2, need=True, took=False),
        frame(3, need=False, took=True),
        frame(4, need=False, took=False),
        frame(5, need=False, took=False),
        frame(6, key=False, need=True, took=False),  # not a scene: never reached the matcher
    ]
    c = confusion(frames)
    assert c.matrix() == [[1, 1], [1, 2]]
    assert c.recall == pytest.approx(0.5)
    assert c.accuracy == pytest.approx(3 / 5)
    assert c.false_positive_rate == pytest.approx(1 / 3)


def test_a_junction_seen_over_several_frames_is_one_needed_turnover() -> None:
    frames = [
        frame(1),
        frame(2, need=True, junction="j1", took=False),
        frame(3, key=False, need=True, junction="j1"),
        frame(4, need=True, junction="j1", took=True),
        frame(5),
        frame(6, need=True, junction="j2", took=False),
        frame(7, need=True, junction="j3", took=True),
    ]
    assert junction_encounters(frames) == [("j1", True), ("j2", False), ("j3", True)]


def test_summary_accuracy_occupancy_time_and_calls_per_metre() -> None:
    a = episode(
        [frame(1), frame(2, label="CW(90)", decided="Forward"), frame(3, decided=None)],
        [decision(1, "system1", 0.8), decision(2, "system2", 18.0), decision(3, "arrival", 0.8)],
        time_s=100.0,
        dist=20.0,
        calls=3,
    )
    b = episode([frame(1)], [decision(1, "system1", 0.7)], success=False, time_s=50.0, dist=5.0, calls=2)
    s = summarise("iros", [a, b])
    assert s.accuracy == pytest.approx(2 / 4)  # a wrong turn and an undecided frame count against it
    assert s.system_one_share == pytest.approx(3 / 4)
    assert occupancy([a, b]) == {"arrival": 0.25, "system1": 0.5, "system2": 0.25}
    assert s.success_rate == pytest.approx(0.5)
    assert s.time_per_m == pytest.approx(150.0 / 25.0)
    assert s.time_per_m_success == pytest.approx(100.0 / 20.0)
    assert s.vlm_calls_per_m == pytest.approx(5 / 25.0)
    assert s.decision_latency_s["system2"]["p50"] == pytest.approx(18.0)
    assert s.decision_latency_s["system1"]["n"] == 2


def test_records_round_trip_through_json() -> None:
    a = episode([frame(1, need=True, junction="j", took=True)], [decision(1, "system2", 18.0)])
    a.path = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.1)]
    back = EpisodeRecord.from_json(json.loads(json.dumps(a.to_json())))
    assert back == a


def test_wilson_interval_matches_the_textbook_values() -> None:
    from iros.eval.metrics import Rate, wilson

    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)  # k = 0 still has an upper bound
    assert wilson(5, 10) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    assert wilson(3, 0) is None
    with pytest.raises(ValueError):
        wilson(4, 3)
    r = Rate(3, 6).to_json()
    assert r["k"] == 3 and r["n"] == 6 and r["value"] == pytest.approx(0.5)
    lo, hi = r["ci95"]
    assert lo < 0.5 < hi and hi - lo > 0.6  # k of 6 is not a percentage to two digits


def test_recall_per_frame_is_the_headline_and_per_encounter_is_beside_it() -> None:
    # one junction seen on four key frames, a turnover taken on one of them: the encounter is
    # recalled (100 %), but three of four needing frames went without (25 % per frame)
    frames = [
        frame(1),
        frame(2, need=True, junction="j1", took=False),
        frame(3, need=True, junction="j1", took=True),
        frame(4, need=True, junction="j1", took=False),
        frame(5, need=True, junction="j1", took=False),
        frame(6, took=True),
    ]
    s = summarise("iros", [episode(frames, [decision(1, "system1", 0.8)])])
    assert s.recall_frames["k"] == 1 and s.recall_frames["n"] == 4
    assert s.turnover_recall_frames == pytest.approx(0.25)
    assert s.recall_encounters["k"] == 1 and s.recall_encounters["n"] == 1
    assert s.false_positive_rate["k"] == 1 and s.false_positive_rate["n"] == 2
    assert s.confusion == [[1, 3], [1, 1]]


def test_times_are_medians_with_quartiles_and_the_reduction_is_paired_per_route() -> None:
    from dataclasses import replace

    from iros.eval.metrics import paired_reduction, quartiles

    assert quartiles([1.0, 2.0, 3.0, 4.0, 100.0]) == {"n": 5, "q1": 2.0, "median": 3.0, "q3": 4.0}
    assert quartiles([])["median"] is None
    base = episode([frame(1)], [decision(1, "system1", 0.8)])
    runs = [
        replace(base, variant="iros", goal="a", sim_time_s=40.0, distance_m=10.0),  # 4 s/m
        replace(base, variant="vlm_only", goal="a", sim_time_s=200.0, distance_m=20.0),  # 10 s/m
        replace(base, variant="iros", goal="b", sim_time_s=50.0, distance_m=10.0),  # 5 s/m
        replace(base, variant="vlm_only", goal="b", sim_time_s=100.0, distance_m=10.0),  # 10 s/m
        replace(base, variant="iros", goal="c", sim_time_s=50.0, distance_m=10.0),  # no VLM-only pair
        replace(base, variant="vlm_only", goal="d", sim_time_s=100.0, distance_m=0.0),  # never moved
    ]
    # time to arrive, paired per route: a 1 - 40/200 = 0.8, b 1 - 50/100 = 0.5
    reduction = paired_reduction(runs)
    assert reduction["n"] == 2 and reduction["censored"] == 0
    assert reduction["median"] == pytest.approx((0.8 + 0.5) / 2)
    # a baseline that never arrives counts at its time limit (here 400 s): a lower bound
    runs[3] = replace(runs[3], success=False)
    censored = paired_reduction(runs, limit_s=lambda r: 400.0)
    assert censored["censored"] == 1
    assert censored["median"] == pytest.approx((0.8 + (1 - 50 / 400)) / 2)
    s = summarise("iros", [r for r in runs if r.variant == "iros"])
    assert s.time_per_m_episodes["median"] == pytest.approx(5.0)
    assert s.success["k"] == 3 and s.success["n"] == 3


def test_the_paper_table_compares_the_same_definitions() -> None:
    from dataclasses import replace

    from iros.eval.report import budget_line, main_table, paper_table, summaries
    from iros.eval.settings import EvalSettings

    frames = [
        frame(1, need=True, junction="j1", took=True),
        frame(2, need=True, junction="j1", took=False),
        frame(3, took=False),
    ]
    iros = episode(frames, [decision(1, "system1", 0.8), decision(2, "system2", 18.0)], time_s=40.0)
    vlm = replace(iros, variant="vlm_only", success=False, sim_time_s=200.0, frames=[], decisions=[])
    s = summaries([iros, vlm])
    text = "\n".join(paper_table(s, EvalSettings(), [iros, vlm]))
    per_frame = next(r for r in text.splitlines() if "per frame (the paper's definition)" in r)
    assert "| 100 % |" in per_frame and "1/2 (50.0 %, CI" in per_frame  # paper 100 %, ours 1 of 2 frames
    per_encounter = next(r for r in text.splitlines() if "per junction encounter" in r)
    assert "1/1 (100.0 %" in per_encounter and "not reported" in per_encounter
    reduction = next(r for r in text.splitlines() if r.startswith("| travel-time reduction"))
    # VLM-only did not arrive: counted at its limit, 120 s + 10 s/m x 21 m = 330 s, vs 40 s
    assert "87.9 % [87.9 %-87.9 %] (median [Q1-Q3] of 1 routes; VLM-only never arrived on 1" in reduction
    assert "keeps the last action between inferences" in reduction
    assert "0/1 (0.0 %, CI 0.0-79.3 %)" in text  # VLM-only success: k/n with its interval
    table = "\n".join(main_table(s))
    assert "needed-turnover recall per frame (paper's definition)" in table
    assert "Budget: 2 episodes = 1 routes" in budget_line([iros, vlm], 600.0, 2)


def test_the_oracle_row_is_named_and_sits_next_to_the_headline() -> None:
    from dataclasses import replace

    from iros.eval.report import main_table, paper_table, summaries
    from iros.eval.settings import EvalSettings

    iros = episode([frame(1)], [decision(1, "system1", 0.8)], success=False)
    oracle = replace(iros, variant="iros_gt_masks", success=True)
    vlm = replace(iros, variant="vlm_only", frames=[], decisions=[])
    s = summaries([oracle, vlm, iros])  # the order runs were merged in does not matter
    assert list(s) == ["vlm_only", "iros", "iros_gt_masks"]
    rows = main_table(s)[2:]
    assert rows[1].startswith("| IROS full")
    assert rows[2].startswith("| IROS with ground-truth masks (oracle) |")
    text = "\n".join(paper_table(s, EvalSettings(), [oracle, vlm, iros]))
    row = next(r for r in text.splitlines() if "IROS with ground-truth masks (oracle)" in r)
    assert "1/1 (100.0 %" in row and "--variants iros_gt_masks" in row
    headline = next(r for r in text.splitlines() if r.startswith("| episode success, IROS |"))
    assert "0/1 (0.0 %" in headline  # the headline is the trained segmenter's run, not the oracle's
