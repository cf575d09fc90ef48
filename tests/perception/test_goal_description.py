"""Arrival compares the image with the table's Goal Description, not the instruction text."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from iros.perception.service import goal_description
from iros.shared.codec import encode
from iros.shared.messages import TripState
from iros.shared.testing import Router, spawn_service, stop_process
from tests.shared.samples import goal, table


@pytest.mark.unit
def test_the_goal_description_is_the_current_trips_tables() -> None:
    trip = TripState(phase="matching", goal=goal(), table=table())
    assert goal_description("g-1", trip) == "a door with the plate 306"
    assert goal_description("g-1", TripState(phase="awaiting_table", goal=goal())) is None
    assert goal_description("g-2", trip) is None  # the matcher is still on the old trip
    assert goal_description(None, trip) is None and goal_description("g-1", None) is None


@pytest.mark.integration
def test_perception_asks_the_matcher_for_the_trips_goal_description(router: Router, tmp_path: Path) -> None:
    config = router.write_config(
        tmp_path / "perception.yaml",
        {"perception": {"encoder": "patch_descriptor", "segmentation": "sim_labels", "ocr": "rapidocr"}},
    )
    asked: list[float] = []
    state = {"trip": TripState(phase="awaiting_table", goal=goal())}

    def on_trip(query) -> None:  # the matcher's trip queryable
        asked.append(time.monotonic())
        with query:
            query.reply(router.keys.trip, encode(state["trip"]))

    queryable = router.session.declare_queryable(router.keys.trip, on_trip)
    log = tmp_path / "perception.log"
    proc = spawn_service("perception", config, log_path=log)
    try:
        router.wait_alive("perception", timeout=60.0)
        router.session.put(router.keys.goal, encode(goal()))
        deadline = time.monotonic() + 20.0
        while len(asked) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(asked) >= 2  # no table yet: it keeps asking
        state["trip"] = TripState(phase="matching", goal=goal(), table=table())
        deadline = time.monotonic() + 20.0
        wanted = "arrival compares with the Goal Description 'a door with the plate 306'"
        while wanted not in log.read_text() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert wanted in log.read_text()
        n = len(asked)
        time.sleep(2.5)
        assert len(asked) == n  # has it: stops asking
    finally:
        queryable.undeclare()
        assert stop_process(proc) == 0
