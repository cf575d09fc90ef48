"""A burst of 1,000 frame sets/s for 10 s into a running trip: perception becomes a subscriber
hundreds of times slower than its input.

What must hold: frames are dropped oldest-first (perception always works on a frame set
offered moments ago, never on a backlog), no queue grows (every service's peak RSS stays
within start + 200 MiB and perception's median RSS does not drift; sampled from /proc),
and the control loop keeps its rate (base/cmd at control_hz, executor/state at state_hz)
with decisions still timely.

Bounds that depend on how much CPU the machine has to spare are ratios against the same
stack measured just before the burst, or against perception's own period, never a quiet
machine; the ``loaded`` variant runs the same burst beside a CPU load
(:class:`iros.shared.load.CpuLoad`, 66 % of every core).
"""

from __future__ import annotations

import itertools
import threading
import time
from pathlib import Path

import pytest
import zenoh

from iros.shared.codec import decode, encode
from iros.shared.load import CpuLoad
from iros.shared.messages import FrameSet, GateScore
from tests.reliability.figures import report
from tests.reliability.harness import SERVICES, fault_stack, rss_mb, trip_underway, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]

BURST_HZ = 1000.0
BURST_S = 10.0
RSS_BOUND_MB = 200.0  # peak over the start; perception's OCR passes alone swing ~100 MiB
FLAT_BOUND_MB = 30.0
CONTROL_HZ = 20.0
STATE_HZ = 5.0
LAG_BOUND_S = 2.0  # newest-first: the frame perception works on was offered at most this long ago
LAG_PERIODS = 3.0  # ... or within this many of its own processing periods (a loaded CPU)
MIN_OFFER_HZ = 250.0  # still 50x the camera rate when the test's own publisher shares a loaded CPU
RATE_KEPT = 0.8  # the control loop keeps this share of its rate before the burst
BASELINE_S = 5.0
MIN_PROCESSED = 3  # burst frame sets perception must have worked on before the burst ends
MAX_BURST_S = 60.0


def _one_frame_set(session: zenoh.Session, key: str, timeout: float = 10.0) -> FrameSet:
    got: list[FrameSet] = []
    sub = session.declare_subscriber(key, lambda s: got.append(decode(s.payload.to_bytes(), FrameSet)))
    try:
        wait_for(lambda: got, timeout, "a frame set from the simulator")
    finally:
        sub.undeclare()
    return got[0]


@pytest.mark.timeout(900)
@pytest.mark.parametrize("load", [0.0, 0.66], ids=["idle", "loaded"])
def test_a_frame_burst_drops_oldest_first_keeps_memory_flat_and_the_control_loop_on_time(
    tmp_path: Path, load: float
) -> None:
    overrides = {
        "camera": {"width": 160, "height": 120},
        "executor": {"control_hz": CONTROL_HZ, "state_hz": STATE_HZ},
        "matcher": {"think_deadline_s": 8.0},
    }
    with CpuLoad(load, 300.0), fault_stack(tmp_path, overrides) as stack:
        trip_underway(stack, timeout=300.0)  # start-up is event-bound; a loaded CPU loads models slower
        assert stack.session is not None
        template = _one_frame_set(stack.session, stack.keys.frames)
        # The same stack's rates on this machine right now, before the burst.
        before_wall = time.time()
        time.sleep(BASELINE_S)
        base_wall = time.time() - before_wall
        base_cmd = stack.observed.count("commands", before_wall) / base_wall
        base_state = stack.observed.count("states", before_wall) / base_wall
        base_decided = [
            d.latency_ms / 1000.0
            for d in stack.observed.since("decisions", 0.0)
            if d.source in ("system1", "arrival")
        ]
        start_rss = {s: rss_mb(stack.pid(s)) for s in SERVICES}
        peak = dict(start_rss)
        gates: list[tuple[float, GateScore]] = []
        gate_sub = stack.session.declare_subscriber(
            stack.keys.gate,
            lambda s: gates.append((time.monotonic(), decode(s.payload.to_bytes(), GateScore))),
        )
        offered_at: dict[int, float] = {}
        sampling = threading.Event()
        series: list[tuple[float, float]] = []

        def sample_rss() -> None:
            while not sampling.is_set():
                for s in SERVICES:
                    peak[s] = max(peak[s], rss_mb(stack.pid(s)))
                series.append((time.monotonic(), rss_mb(stack.pid("perception"))))
                time.sleep(0.1)

        sampler = threading.Thread(target=sample_rss, daemon=True)
        sampler.start()
        pub = stack.session.declare_publisher(
            stack.keys.frames,
            reliability=zenoh.Reliability.BEST_EFFORT,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        first_seq = 10_000_000  # far above the simulator's numbering
        burst_from, burst_wall = time.monotonic(), time.time()
        n = 0

        def processed() -> int:
            return sum(1 for _, g in list(gates) if g.seq >= first_seq)

        # BURST_S at least, and on until perception has worked on MIN_PROCESSED burst frame sets
        # (a loaded CPU takes seconds per key frame): the end is an event, bounded by MAX_BURST_S.
        def bursting(now: float) -> bool:
            if now < burst_from + BURST_S:
                return True
            return now < burst_from + MAX_BURST_S and processed() < MIN_PROCESSED

        while bursting(now := time.monotonic()):
            due = int((now - burst_from) * BURST_HZ)
            while n <= due:
                seq = first_seq + n
                offered_at[seq] = time.monotonic()
                pub.put(encode(template.model_copy(update={"seq": seq, "stamp": time.time()})))
                n += 1
            time.sleep(0.0005)
        burst_end, burst_end_wall = time.monotonic(), time.time()
        time.sleep(1.0)
        sampling.set()
        sampler.join(2.0)
        pub.undeclare()
        gate_sub.undeclare()

        offered_rate = n / (burst_end - burst_from)
        tag = "frame burst" + (f" (load {load:.0%})" if load else "")
        report(tag, "frame sets offered per second", offered_rate, BURST_HZ, "Hz")
        assert offered_rate >= MIN_OFFER_HZ, f"the test could only offer {offered_rate:.0f} frame sets/s"
        assert stack.exited() == {}, stack.log_tail()

        # Memory: nothing queued without bound.
        growth = {s: peak[s] - start_rss[s] for s in SERVICES}
        for s in SERVICES:
            report(tag, f"peak RSS growth of {s}", growth[s], RSS_BOUND_MB, "MiB")
        assert all(g < RSS_BOUND_MB for g in growth.values()), growth
        # Flat, not just bounded: perception's RSS breathes with each OCR pass (tens of MiB)
        # but its floor at the end of the burst is where it was at the start.
        # The floor (10th percentile) of the first and last quarter of the burst (3 s at least):
        # on a loaded CPU one OCR pass can fill a 3 s window, and its median is that pass's peak.
        window = max(3.0, (burst_end - burst_from) / 4.0)
        early = sorted(m for t, m in series if t < burst_from + window)
        late = sorted(m for t, m in series if burst_end - window <= t <= burst_end)
        drift = late[len(late) // 10] - early[len(early) // 10]
        report(tag, "perception RSS drift (floor, last - first quarter)", drift, FLAT_BOUND_MB, "MiB")
        assert drift < FLAT_BOUND_MB, f"perception's memory grew {drift:.0f} MiB during the burst"

        # Oldest-first drops: perception works on the newest frame set, not a backlog.
        burst_gates = [(t, g) for t, g in gates if g.seq >= first_seq]
        assert len(burst_gates) >= MIN_PROCESSED, f"perception processed {len(burst_gates)} burst frame sets"
        seqs = [g.seq for _, g in burst_gates]
        assert seqs == sorted(seqs), "perception processed frame sets out of order"
        # The burst outruns perception (its gate is a few ms, its key frames far more), so
        # latest-wins drops must show: fewer processed than offered, with gaps between them.
        # How many fewer is the CPU's: an idle fast 2-core machine processed 62 % (2026-12-24).
        assert len(seqs) < n, "perception kept up with 1,000 frame sets/s: no slow subscriber here"
        assert max(b - a for a, b in itertools.pairwise(seqs)) > 10, "no frame sets were dropped"
        lags = [t - offered_at[g.seq] for t, g in burst_gates]
        worst = max(lags)
        # A queue makes the lag grow through the burst (to seconds); latest-wins keeps it at a
        # period or two of perception's own processing, however slow a loaded CPU makes that.
        periods = sorted(b - a for (a, _), (b, _) in itertools.pairwise(burst_gates))
        bound = max(LAG_BOUND_S, LAG_PERIODS * periods[len(periods) // 2])
        report(tag, f"perception lag behind the newest frame ({len(seqs)} of {n} processed)", worst, bound)
        assert worst <= bound, f"perception worked on frames up to {worst:.2f} s old: a queue"

        # The control loop keeps its rate through the burst.
        cmd_rate = stack.observed.count("commands", burst_wall) - stack.observed.count(
            "commands", burst_end_wall
        )
        cmd_rate /= burst_end_wall - burst_wall
        state_rate = stack.observed.count("states", burst_wall) - stack.observed.count(
            "states", burst_end_wall
        )
        state_rate /= burst_end_wall - burst_wall
        report(tag, f"base/cmd rate (control_hz 20; {base_cmd:.1f} Hz before)", cmd_rate, CONTROL_HZ, "Hz")
        report(
            tag, f"executor/state rate (state_hz 5; {base_state:.1f} Hz before)", state_rate, STATE_HZ, "Hz"
        )
        assert cmd_rate >= RATE_KEPT * min(CONTROL_HZ, base_cmd), (
            f"control loop fell to {cmd_rate:.1f} Hz ({base_cmd:.1f} Hz before the burst)"
        )
        assert state_rate >= RATE_KEPT * min(STATE_HZ, base_state), (
            f"executor/state fell to {state_rate:.1f} Hz ({base_state:.1f} Hz before the burst)"
        )
        decided = [
            d for d in stack.observed.since("decisions", burst_wall) if d.source in ("system1", "arrival")
        ]
        if decided:
            slowest = max(d.latency_ms for d in decided) / 1000.0
            # 1 s on a quiet machine; on a loaded one, 3x the slowest System One decision before
            limit = max(1.0, 3.0 * max(base_decided, default=0.0))
            report(tag, "slowest System One decision (scene in -> decision out)", slowest, limit)
            assert slowest <= limit
