"""A stand-in for the matcher and perception: Forward decisions and scene heartbeats at 5 Hz.

Run as its own process (``python tests/executor/decision_source.py``, config from
$IROS_CONFIG) so a test can SIGKILL it mid-motion. It holds the ``matcher`` liveliness
token, as the real matcher does.
"""

from __future__ import annotations

import time

from iros.shared.config import load_config
from iros.shared.messages import Action, Decision, GateScore
from iros.shared.runtime import Node


def main() -> None:
    config = load_config()
    with Node.open("matcher", config) as node:
        decisions = node.publisher(node.keys.decision, Decision)
        gates = node.publisher(node.keys.gate, GateScore)  # perception's heartbeat
        node.ready()  # declare the "matcher" health token: this loop never waits for events
        seq = 0
        while node.running:
            seq += 1
            now = time.time()
            gates.put(
                GateScore(seq=seq, stamp=now, per_camera={}, combined=1.0, threshold=0.45, is_key=False)
            )
            decisions.put(Decision(seq=seq, stamp=now, action=Action.parse("Forward"), source="system1"))
            time.sleep(0.2)


if __name__ == "__main__":
    main()
