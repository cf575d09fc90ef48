"""Manual soak: live fuzzing of a running stack for a long time, with a summary at the end.

    HF_HUB_OFFLINE=1 .venv/bin/python -m tests.reliability.soak --minutes 60

Not part of CI. Rounds of hostile payloads (tests/reliability/fuzzing.py) go to every
subscribed key and queryable while the simulator streams frames and a trip runs; after each
round every process must be alive and every reject counted. Exit 0 when no service died.
"""

from __future__ import annotations

import argparse
import collections
import sys
import tempfile
import time
from pathlib import Path

from tests.reliability.harness import SERVICES, fault_stack, rss_mb, send_goal_until_taken, wait_for
from tests.reliability.test_fuzz_live import _all_ready, fuzz, rejects_by_key


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--minutes", type=float, default=60.0, help="how long to soak")
    parser.add_argument("--round", type=int, default=500, help="hostile payloads per round")
    args = parser.parse_args(argv)
    kinds: collections.Counter[str] = collections.Counter()
    sent = 0
    rounds = 0
    peak: dict[str, float] = {}
    died: dict[str, int] = {}
    with tempfile.TemporaryDirectory(prefix="iros-soak-") as tmp, fault_stack(Path(tmp)) as stack:
        stack.wait_alive(SERVICES)
        wait_for(lambda: _all_ready(stack), 60.0, "every service serving diagnostics")
        send_goal_until_taken(stack)
        start = {s: rss_mb(stack.pid(s)) for s in SERVICES}
        before = rejects_by_key(stack)
        deadline = time.monotonic() + args.minutes * 60.0
        while time.monotonic() < deadline:
            tally = fuzz(stack, args.round, seed=rounds + 1)
            rounds += 1
            sent += sum(tally["sent"].values())  # type: ignore[union-attr]
            kinds.update(tally["kinds"])  # type: ignore[arg-type]
            died = stack.exited()
            if died:
                break
            for s in SERVICES:
                peak[s] = max(peak.get(s, 0.0), rss_mb(stack.pid(s)))
            print(f"round {rounds}: {sent} payloads, all alive", flush=True)
        after = rejects_by_key(stack)
        counted = sum(after.values()) - sum(before.values())
    print("\n| service | RSS at start (MiB) | peak RSS (MiB) |\n|---|---|---|")
    for s in SERVICES:
        print(f"| {s} | {start[s]:.0f} | {peak.get(s, 0.0):.0f} |")
    print(f"\n{rounds} rounds, {sent} hostile payloads ({dict(kinds)}), {counted} rejects counted")
    print("services that died: " + (str(died) if died else "none"))
    return 1 if died else 0


if __name__ == "__main__":
    sys.exit(main())
