"""The current trip (goal + condition-action table) survives a matcher SIGKILL and restart."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from tests.reliability.figures import report
from tests.reliability.harness import fault_stack, send_goal_until_taken, trip_state, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]


_trip = trip_state


@pytest.mark.timeout(120)
def test_a_restarted_matcher_resumes_the_trip_without_a_new_table(tmp_path: Path) -> None:
    with fault_stack(tmp_path, services=["reasoner", "matcher"]) as stack:
        stack.wait_alive(["reasoner", "matcher"])
        goal = send_goal_until_taken(stack)
        wait_for(lambda: (t := _trip(stack)) is not None and t.table is not None, 60.0, "the trip's table")
        before = _trip(stack)
        assert before is not None and before.table is not None and before.goal == goal
        assert stack.diagnostics("matcher").counters.get("table_requests") == 1

        stack.kill("matcher")
        stack.start("matcher")
        started = time.monotonic()
        # The health token comes up before the service has declared its queryable.
        wait_for(lambda: _trip(stack) is not None, 60.0, "the restarted matcher serving matcher/trip")
        ready = time.monotonic() - started
        after = _trip(stack)
        assert after is not None
        assert after.goal == goal, "the restarted matcher forgot the goal"
        assert after.phase == "matching"
        assert after.table == before.table, "the restarted matcher has another table"
        diag = stack.diagnostics("matcher")
        assert diag.counters.get("trips_restored") == 1
        assert diag.counters.get("table_requests", 0) == 0, "the restart asked System Two for a new table"
        report("matcher restart", "trip resumed (process start to trip served)", ready, 60.0)
        assert stack.exited() == {}
