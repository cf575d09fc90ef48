"""Live fuzzing: hostile payloads on every subscribed key and queryable of the running services.

Zero crashes (every process alive, every health token present at the end) and every
reject counted: each service's Diagnostics (``diag/{service}``) must show one reject per
payload it was sent (best-effort keys may lose a few on the way: 95 %).
"""

from __future__ import annotations

import collections
import time
from collections.abc import Iterator
from typing import get_args

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from iros.shared.codec import DecodeError, RejectReason, decode
from iros.shared.messages import ErrorReply
from tests.reliability.figures import report
from tests.reliability.fuzzing import Target, bad_payloads, targets
from tests.reliability.harness import SERVICES, FaultStack, fault_stack, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]

CASES = 400
DECODE_REASONS = set(get_args(RejectReason))


def rejects_by_key(stack: FaultStack) -> dict[tuple[str, str], int]:
    """(service, key) -> rejects so far, from each service's diagnostics queryable."""
    totals: dict[tuple[str, str], int] = collections.Counter()
    for service in SERVICES:
        for name, count in stack.diagnostics(service).rejects.items():
            key, _, reason = name.partition("|")
            if reason in DECODE_REASONS:  # not e.g. the matcher's no_goal for real scenes
                totals[(service, key)] += count
    return totals


def throw(stack: FaultStack, target: Target, payload: bytes) -> str | None:
    """Put or query; for a query, the error code of the reply."""
    assert stack.session is not None
    if not target.query:
        stack.session.put(target.key, payload)
        return None
    for reply in stack.session.get(target.key, payload=payload, timeout=5.0):
        if reply.ok is not None:
            return "ok"
        try:
            return decode(reply.err.payload.to_bytes(), ErrorReply).code
        except DecodeError:
            return "undecodable_error"
    return "no_reply"


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[FaultStack]:
    # A slow camera: the fuzzer, not the frames, is the load under test.
    with fault_stack(tmp_path_factory.mktemp("fuzz"), {"camera": {"rate_hz": 2}}) as running:
        running.wait_alive(SERVICES)
        # A live service has declared its inputs once its diagnostics answer with its loop up.
        wait_for(lambda: _all_ready(running), 60.0, "every service serving diagnostics")
        yield running


def _all_ready(stack: FaultStack) -> bool:
    try:
        return all(stack.diagnostics(s, timeout=1.0) is not None for s in SERVICES)
    except AssertionError:
        return False


def fuzz(stack: FaultStack, cases: int, seed: int | None = None) -> dict[str, object]:
    """Throw ``cases`` hostile payloads; the tallies the assertions and the soak use."""
    all_targets = targets(stack.keys)
    sent: collections.Counter[str] = collections.Counter()
    kinds: collections.Counter[str] = collections.Counter()
    replies: collections.Counter[str] = collections.Counter()
    strategy = st.sampled_from(all_targets).flatmap(lambda t: st.tuples(st.just(t), bad_payloads(t.kind)))

    @settings(
        max_examples=cases,
        deadline=None,
        database=None,
        derandomize=seed is None,
        suppress_health_check=list(HealthCheck),
    )
    @given(case=strategy)
    def one(case: tuple[Target, tuple[str, bytes]]) -> None:
        target, (what, payload) = case
        code = throw(stack, target, payload)
        sent[target.key] += 1
        kinds[what] += 1
        if code is not None:
            replies[code] += 1
        if not target.query:
            time.sleep(0.002)  # a steady stream, not a congestion test (test_load does that)

    one()
    return {"sent": sent, "kinds": kinds, "replies": replies, "targets": all_targets}


@pytest.mark.timeout(240)
def test_hostile_payloads_crash_nothing_and_every_reject_is_counted(stack: FaultStack) -> None:
    before = rejects_by_key(stack)
    started = time.monotonic()
    tally = fuzz(stack, CASES)
    sent: collections.Counter[str] = tally["sent"]  # type: ignore[assignment]
    replies: collections.Counter[str] = tally["replies"]  # type: ignore[assignment]
    kinds: collections.Counter[str] = tally["kinds"]  # type: ignore[assignment]
    elapsed = time.monotonic() - started
    assert sum(sent.values()) == CASES
    assert len(kinds) == 7, f"every kind of hostile payload was tried: {dict(kinds)}"
    all_targets: list[Target] = tally["targets"]  # type: ignore[assignment]
    assert {t.key for t in all_targets} <= set(sent), "every key and queryable got some"
    assert set(replies) <= {"bad_request"}, f"queries got {dict(replies)}"

    time.sleep(1.0)  # let the last best-effort samples land
    assert stack.exited() == {}, stack.log_tail()
    assert stack.alive() >= set(SERVICES)
    after = rejects_by_key(stack)
    missing = []
    for target in all_targets:
        for service in target.readers:
            counted = after.get((service, target.key), 0) - before.get((service, target.key), 0)
            need = sent[target.key] if not target.best_effort else int(0.95 * sent[target.key])
            if not need <= counted <= sent[target.key]:
                missing.append(f"{service} counted {counted} of {sent[target.key]} on {target.key}")
    assert not missing, missing
    report("live fuzzing", f"{CASES} hostile payloads, 0 crashes, every reject counted", elapsed, 240.0)
