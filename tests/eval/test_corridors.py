"""Walks per corridor, scored on the true path: what "the same corridor more than twice" counts."""

from __future__ import annotations

import numpy as np

from iros.camera.sim.building import make_building
from iros.eval.corridors import building_segments, corridor_walks, most_walked
from iros.eval.metrics import summarise
from iros.eval.records import EpisodeRecord

# An L: S (-8, 0) to the corner C (0, 0), then north to N (0, 12); a branch C to E (10, 0).
SEGMENTS = {("S", "C"): ((-8.0, 0.0), (0.0, 0.0)), ("C", "N"): ((0.0, 0.0), (0.0, 12.0)),
            ("C", "E"): ((0.0, 0.0), (10.0, 0.0))}  # fmt: skip


def line(a: tuple[float, float], b: tuple[float, float], step: float = 0.1) -> list[tuple[float, float]]:
    n = max(1, int(np.hypot(b[0] - a[0], b[1] - a[1]) / step))
    return [(a[0] + (b[0] - a[0]) * i / n, a[1] + (b[1] - a[1]) * i / n) for i in range(n + 1)]


def test_a_straight_route_through_a_corner_walks_each_corridor_once() -> None:
    path = line((-8, 0), (0, 0)) + line((0, 0), (0, 10))
    assert corridor_walks(path, SEGMENTS) == {("S", "C"): 1, ("C", "N"): 1}


def test_turning_back_short_of_the_corner_and_coming_again_is_three_walks() -> None:
    # the robot took the corner for a dead end 2 m before it, went back to the start's end,
    # and came again: the glass 304 seed 1 episode of session 7's headline run
    path = line((-8, 0), (-2, 0)) + line((-2, 0), (-6, 0)) + line((-6, 0), (0, 0)) + line((0, 0), (0, 8))
    walks = corridor_walks(path, SEGMENTS)
    assert walks[("S", "C")] == 3
    assert most_walked(walks) == ("S-C", 3)


def test_a_dead_end_and_back_is_two_walks_and_a_turn_at_the_junction_is_none() -> None:
    path = line((-8, 0), (0, 0)) + line((0, 0), (9, 0)) + line((9, 0), (0, 0)) + line((0, 0), (0, 6))
    walks = corridor_walks(path, SEGMENTS)
    assert walks == {("S", "C"): 1, ("C", "E"): 2, ("C", "N"): 1}
    # jitter under a metre (stopping, a protective stop's creep back) is no new walk
    wobble = line((-8, 0), (-4, 0)) + line((-4, 0), (-4.6, 0)) + line((-4.6, 0), (-1, 0))
    assert corridor_walks(wobble, SEGMENTS) == {("S", "C"): 1}


def test_leaving_a_corridor_and_entering_it_again_the_same_way_is_another_walk() -> None:
    out_and_back = line((-8, 0), (0, 0)) + line((0, 0), (0, 5)) + line((0, 5), (0, 0)) + line((0, 0), (0, 5))
    assert corridor_walks(out_and_back, SEGMENTS)[("C", "N")] == 3


def test_the_tiny_buildings_corridors_are_the_segments_scored() -> None:
    segments = building_segments(make_building("tiny", 0).spec)
    assert set(segments) == {("S", "J"), ("J", "E"), ("J", "N")}
    path = line(segments[("S", "J")][0], segments[("S", "J")][1]) + line((14, 0), (14, 11))
    assert corridor_walks(path, segments) == {("S", "J"): 1, ("J", "N"): 1}


def _record(walks: int | None) -> EpisodeRecord:
    return EpisodeRecord(
        variant="iros", preset="tiny", goal="306", seed=0, success=True, arrived=True, sim_time_s=60.0,
        distance_m=21.0, route_length_m=21.0, final_distance_to_goal_m=0.5, vlm_calls=1, collisions=0,
        wall_s=1.0, end_reason="idle (arrival)", corridor_walks_max=walks, corridor_most_walked="S-J",
    )  # fmt: skip


def test_the_summary_counts_episodes_that_walk_a_corridor_more_than_twice() -> None:
    s = summarise("iros", [_record(1), _record(3), _record(2), _record(None)])
    # records written before walks were scored are left out of n, not counted as clean
    assert (s.corridor_over_twice["k"], s.corridor_over_twice["n"]) == (1, 3)
    again = EpisodeRecord.from_json(_record(5).to_json())
    assert again.corridor_walks_max == 5 and again.corridor_most_walked == "S-J"
