"""The request queue policy: arrival order, newest think wins, deadlines."""

from __future__ import annotations

import pytest

from iros.reasoner.scheduling import Job, Scheduler

pytestmark = pytest.mark.unit


def _job(kind: str, rid: str, at: float, deadline: float = 10.0) -> Job:
    return Job(kind, rid, None, at, at + deadline)  # type: ignore[arg-type]


def test_newer_think_supersedes_queued_thinks_not_tables() -> None:
    s = Scheduler()
    assert s.submit(_job("think", "a", 0.0)) == []
    assert s.submit(_job("table", "t", 0.1)) == []
    superseded = s.submit(_job("think", "b", 0.2))
    assert [j.request_id for j in superseded] == ["a"]
    assert [s.next().request_id, s.next().request_id] == ["t", "b"]  # type: ignore[union-attr]
    assert s.next() is None


def test_expired_jobs_leave_the_queue() -> None:
    s = Scheduler()
    s.submit(_job("table", "t", 0.0, deadline=1.0))
    s.submit(_job("think", "b", 0.0, deadline=5.0))
    assert s.expired(0.5) == []
    assert [j.request_id for j in s.expired(1.0)] == ["t"]
    assert len(s) == 1
