"""SIGKILL each service in turn mid-trip: the base stops, and the trip resumes after a restart.

One stack for the module (starting five services costs ~15 s of a 2-core machine): each
test waits for the base to move, kills one service, reads the stop from the simulated
base's own log, checks that no other service went down, restarts the killed one and waits
for decisions and motion again, with no operator action.
"""

from __future__ import annotations

import time
from collections.abc import Iterator

import pytest

from iros.shared.messages import ActionKind
from tests.reliability.figures import report
from tests.reliability.harness import (
    SERVICES,
    FaultStack,
    fault_stack,
    keep_trip_going,
    trip_state,
    trip_underway,
    wait_for,
)

pytestmark = [pytest.mark.integration, pytest.mark.slow]

DEADMAN_S = 1.5
CMD_TTL_S = 0.3
MARGIN_S = 0.6  # control period + the simulator's 10 Hz integration tick + a loaded 2-core CPU
OVERRIDES = {
    # The camera is required too (docs/reliability.md): without it the robot is blind, and the
    # deadman alone would let it drive on for perception's latency + deadman_s (3.6 s measured
    # on a loaded 2-core machine) on the last frame's scene.
    "executor": {
        "deadman_s": DEADMAN_S,
        "cmd_ttl_s": CMD_TTL_S,
        "required_services": ["camera", "perception", "matcher"],
    },
    "matcher": {"think_deadline_s": 8.0},
}


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FaultStack]:
    with fault_stack(tmp_path_factory.mktemp("kill"), OVERRIDES) as running:
        trip_underway(running)
        yield running


def _stop_bound(service: str) -> float:
    # The executor's own death is caught by the base: its last command's TTL runs out.
    if service == "executor":
        return CMD_TTL_S + MARGIN_S
    # Without System Two the robot may go on under System One; it must stop at the first
    # turnover after the kill (measured from that turnover, see below): the matcher publishes
    # its Hold at once and no answer ever comes.
    if service == "reasoner":
        return CMD_TTL_S + MARGIN_S
    return DEADMAN_S + MARGIN_S


def _arrived(stack: FaultStack) -> bool:
    state = trip_state(stack)
    return state is not None and state.phase == "arrived"


STILL = frozenset({ActionKind.HOLD, ActionKind.IDLE, ActionKind.ESTOP})  # decisions that keep it stopped


def _first_unanswered_turnover_after(stack: FaultStack, since: float, window: float) -> float:
    """The first turnover after ``since`` that no final motion decision followed within ``window``.
    A turnover System One moves on from at the next key frame (it matches one action again, or
    the trip's memory answers: a junction System Two settled, a turn it planned) needs no System
    Two, and the robot rightly drives on; the one that waits for System Two must stop it."""

    def first() -> float | None:
        with stack.observed.lock:
            seen = [
                (t, d.turnover, d.action.kind in STILL) for t, d in stack.observed.decisions if t >= since
            ]
        for t, turnover, _ in seen:
            if not turnover:
                continue
            finals = [u for u, held, still in seen if u > t and not held and not still]
            if finals and min(finals) <= t + window:
                continue  # moved on from: no System Two needed
            return t if finals or time.time() > t + window else None
        return None

    wait_for(first, 90.0, "a turnover left waiting for System Two after the reasoner died")
    found = first()
    assert found is not None
    return found


@pytest.mark.timeout(150)
@pytest.mark.parametrize("service", ["perception", "matcher", "reasoner", "executor", "camera"])
def test_sigkill_stops_the_base_and_a_restart_resumes_the_trip(stack: FaultStack, service: str) -> None:
    others = [s for s in SERVICES if s != service]
    keep_trip_going(stack)  # the robot may have reached the last goal during an earlier test
    killed_at = stack.kill(service)
    bound = _stop_bound(service)

    if service == "camera":
        # The simulated base dies with the camera process; what must stop is the executor's
        # output: the deadman (no scenes, no decisions) turns every command into a stop.
        wait_for(
            lambda: stack.observed.since("commands", killed_at + bound),
            bound + 3.0,
            "executor commands after the camera died",
        )
        late = stack.observed.since("commands", killed_at + bound)
        moving = [c for c in late if not c.is_stop()]
        assert not moving, f"executor still commands motion {bound:g} s after the camera died: {moving[:3]}"
        with stack.observed.lock:
            motion = [t for t, c in stack.observed.commands if t >= killed_at and not c.is_stop()]
        latency = (max(motion) - killed_at) if motion else 0.0  # the last motion command
    else:
        since = (
            _first_unanswered_turnover_after(stack, killed_at, bound + 3.0)
            if service == "reasoner"
            else killed_at
        )
        wait_for(
            lambda: stack.stopped_at(since) is not None, bound + 3.0, f"base stopped after {service} died"
        )
        stopped = stack.stopped_at(since)
        assert stopped is not None
        latency = max(0.0, stopped - since)
        time.sleep(0.5)
        assert not stack.is_moving(), f"base moved again with {service} dead:\n{stack.motion(killed_at)}"
    report(f"SIGKILL {service}", "stop latency", latency, bound)
    assert latency <= bound, f"base stopped {latency:.2f} s after {service} died (bound {bound:g} s)"
    assert not {s: c for s, c in stack.exited().items() if s in others}, stack.log_tail()

    stack.start(service)
    stack.wait_alive([service], timeout=90.0)
    back = time.time()
    # Decisions again, or the trip ended meanwhile (an arrival publishes no more decisions).
    wait_for(
        lambda: stack.observed.count("decisions", back) > 0 or _arrived(stack),
        60.0,
        f"decisions after {service} restart",
    )
    keep_trip_going(stack)
    wait_for(
        lambda: any(e["event"] == "moving" for e in stack.motion(back)),
        90.0,
        f"the base moving again after {service} restart\n{stack.log_tail()}",
    )
    resumed = min(e["t"] for e in stack.motion(back) if e["event"] == "moving") - back
    report(f"SIGKILL {service}", "resume after restart", resumed, 90.0)
    assert not {s: c for s, c in stack.exited().items()}, stack.log_tail()
