"""Faults of the network itself: the router restarted mid-trip, and a cut link to a remote reasoner."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
import zenoh

from iros.shared.config import ZenohSettings
from iros.shared.runtime import RECONNECT_RETRY, zenoh_config
from iros.shared.testing import free_port
from tests.reliability.figures import report
from tests.reliability.harness import SERVICES, FaultStack, fault_stack, trip_underway, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]

RECONNECT_BOUND_S = 2.0  # the bound; the retry period (RECONNECT_RETRY) is at most 1 s
OUTAGE_S = 1.5
CMD_TTL_S = 0.3


@pytest.mark.timeout(200)
def test_every_client_reconnects_after_a_router_restart_and_the_trip_goes_on(tmp_path: Path) -> None:
    assert RECONNECT_RETRY["period_max_ms"] <= 1000
    with fault_stack(tmp_path, {"matcher": {"think_deadline_s": 8.0}}) as stack:
        trip_underway(stack)
        stack.wait_moving(60.0)
        down = time.time()
        stack.stop_router()
        # Commands cannot reach the base: its last command's TTL stops it.
        wait_for(lambda: stack.stopped_at(down) is not None, 3.0, "base stopped with the router down")
        stopped = stack.stopped_at(down)
        assert stopped is not None
        report("router down", "base stop latency", max(0.0, stopped - down), CMD_TTL_S + 0.6)
        assert stopped - down <= CMD_TTL_S + 0.6
        time.sleep(max(0.0, OUTAGE_S - (time.time() - down)))
        assert not stack.alive(), "a service still visible with the router down: no real outage"

        opening = time.monotonic()  # from the router's start: clients come back while it opens
        stack.start_router()
        back = time.time()
        wait_for(lambda: stack.alive() >= set(SERVICES), 10.0, "every service's token back", 0.05)
        reconnected = time.monotonic() - opening
        report("router restart", "every client reconnected", reconnected, RECONNECT_BOUND_S)
        assert reconnected <= RECONNECT_BOUND_S, f"clients took {reconnected:.2f} s to reconnect"
        assert stack.exited() == {}, stack.log_tail()

        wait_for(
            lambda: stack.observed.count("decisions", back) > 0, 60.0, "decisions after the router restart"
        )
        resumed = wait_for(
            lambda: any(e["event"] == "moving" for e in stack.motion(back)),
            90.0,
            f"the base moving after the router restart\n{stack.log_tail()}",
        )
        report("router restart", "base moving again", resumed, 90.0)
        assert stack.exited() == {}, stack.log_tail()


def _gpu_box_router(listen: str, robot_router: str) -> zenoh.Session:
    """The multi-machine layout: a second router (the GPU box) linked to the robot's."""
    settings = ZenohSettings(mode="peer", connect=[robot_router], listen=[listen])
    return zenoh.open(zenoh_config(settings, mode="router"))


@pytest.mark.timeout(280)
def test_a_cut_link_to_a_remote_reasoner_holds_the_robot_and_recovers(tmp_path: Path) -> None:
    gpu_endpoint = f"tcp/127.0.0.1:{free_port()}"
    overrides = {"matcher": {"think_deadline_s": 4.0, "table_retry_interval_s": 5.0}}
    with fault_stack(tmp_path, overrides, service_endpoints={"reasoner": gpu_endpoint}) as stack:
        gpu = _gpu_box_router(gpu_endpoint, stack.endpoint)
        try:
            trip_underway(stack)
            wait_for(lambda: _system2(stack, 0.0), 90.0, "a System Two decision over the link")

            cut = time.time()
            gpu.close()
            wait_for(
                lambda: "reasoner" not in stack.alive(), 5.0, "the reasoner gone from the robot's router"
            )
            # The next turnover (System One may drive a plain corridor meanwhile) ends in
            # Hold: the matcher's own at once, then the timeout's after think_deadline_s.
            wait_for(
                lambda: any(d.turnover for d in stack.observed.since("decisions", cut)),
                90.0,
                "a turnover with the reasoner cut off",
            )
            turned = min(t for t, d in stack.observed.decisions if t >= cut and d.turnover)
            held = wait_for(
                lambda: any(d.source == "timeout" for d in stack.observed.since("decisions", turned)),
                4.0 + 6.0,
                "a timeout Hold with the reasoner cut off",
            )
            report("reasoner link cut", "turnover to timeout Hold (think_deadline_s 4)", held, 10.0)
            time.sleep(3.0)
            window = (turned + 1.0, time.time())
            decisions = stack.observed.since("decisions", turned)
            assert not _system2(stack, cut + 0.5), "System Two answered through a cut link"
            assert all(
                d.action.kind.value == "hold" for d in decisions if d.turnover or d.source == "timeout"
            )
            driving = [d for d in decisions if d.source == "system1" and not d.turnover]
            moves = [e for e in stack.motion(window[0]) if e["event"] == "moving" and e["t"] <= window[1]]
            if not driving:  # System One alone may still drive a plain corridor
                assert not moves, f"the base moved with only Holds decided: {moves}"
            assert stack.exited() == {}, stack.log_tail()

            gpu = _gpu_box_router(gpu_endpoint, stack.endpoint)
            back = time.time()
            recovered = wait_for(
                lambda: _system2(stack, back), 60.0, "System Two decisions after the link returned"
            )
            report("reasoner link cut", "System Two back after the link returned", recovered, 60.0)
            wait_for(
                lambda: any(e["event"] == "moving" for e in stack.motion(back)),
                90.0,
                f"the base moving after the link returned\n{stack.log_tail()}",
            )
            assert stack.exited() == {}, stack.log_tail()
        finally:
            gpu.close()


def _system2(stack: FaultStack, since: float) -> bool:
    return any(d.source == "system2" for d in stack.observed.since("decisions", since))
