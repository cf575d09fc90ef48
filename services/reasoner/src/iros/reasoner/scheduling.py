"""Which request the model serves next: one at a time, newest think wins, deadlines hold.

A pure queue policy (no threads, no clock: callers pass ``now``). Tables and thinks are
served in arrival order; a new think supersedes every queued older think (the robot only
cares about the newest scene); a queued request past its deadline leaves the queue so that
the service can answer it (a think with Hold, a table with a timeout error).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

JobKind = Literal["table", "think"]


@dataclass(eq=False)
class Job:
    kind: JobKind
    request_id: str
    message: Any  # TableRequest | ThinkRequest
    received_at: float
    deadline_at: float
    handle: Any = field(default=None, repr=False)  # the runtime Request to answer
    answered: bool = False
    cancelled: bool = False  # read by the worker between tokens


@dataclass
class Scheduler:
    pending: list[Job] = field(default_factory=list)

    def submit(self, job: Job) -> list[Job]:
        """Queue ``job``; returns the queued thinks it supersedes (now out of the queue)."""
        superseded: list[Job] = []
        if job.kind == "think":
            superseded = [j for j in self.pending if j.kind == "think"]
            self.pending = [j for j in self.pending if j.kind != "think"]
        self.pending.append(job)
        return superseded

    def expired(self, now: float) -> list[Job]:
        """Remove and return the queued jobs whose deadline has passed."""
        late = [j for j in self.pending if now >= j.deadline_at]
        if late:
            self.pending = [j for j in self.pending if now < j.deadline_at]
        return late

    def next(self) -> Job | None:
        """The oldest queued job, removed from the queue."""
        return self.pending.pop(0) if self.pending else None

    def __len__(self) -> int:
        return len(self.pending)
