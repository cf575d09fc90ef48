"""How often a board's room ranges alone pick the right branch when two of them span the goal.

The simulator's junction boards list, per branch, the lowest and highest room best reached
through it (``branch_rooms``), so two lines often both span a room. For every junction approach
of the generated presets (seeds 0..N-1) and every room two or more of the board's lines span,
each rule picks one line; it is right when the room is best reached through that line's branch
(the generator's own assignment: ground truth scores here, it never reaches a decision):

- ``narrowest``: the rule reasoner's (``rules.Sign.specificity``: the narrowest range; straight
  on when straight on's vote is within ``rules.SIGN_TIE`` of the best),
- ``start_below``: the range whose lowest room is the highest one not above the goal,
- ``end_above``: the range whose highest room is the lowest one not below it,
- ``ahead``: always the straight-on line (where there is one).

The same counts for the first junction of the trip alone (``first_*``): there nothing was read
before and no corridor was walked, so the board is all a traveller has.

    .venv/bin/python benchmarks/bench_overlapping_ranges.py [--seeds 30] [--json out.json]
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine, markdown_table, write_json

PRESETS = ("tiny", "glass", "textureless_a", "textureless_b", "office", "residential")


def count(seeds: int) -> Counter:
    from iros.camera.sim.building import branch_rooms, make_building, relative_turn, room_range
    from iros.reasoner.rules import SIGN_SPAN_SCALE, SIGN_TIE
    from iros.shared import text as grammar

    c: Counter = Counter()
    for preset in PRESETS:
        for seed in range(seeds):
            b = make_building(preset, seed)
            g = b.graph
            for node in g.nodes:
                if g.degree(node) < 3:
                    continue
                branches = branch_rooms(g, b.rooms, node, b.spec.exit)
                for came in g.adjacent[node]:
                    incoming = g.direction(came, node)
                    lines = []  # (its range or None for one room, arrow, rooms of that branch)
                    for nb in g.adjacent[node]:
                        labels = branches[nb][0]
                        if nb == came or not labels:
                            continue
                        ranges = grammar.read(room_range(labels)).ranges
                        turn = relative_turn(incoming, g.direction(node, nb))
                        lines.append((ranges[0] if ranges else None, turn, labels))
                    for _, turn, labels in lines:
                        for label in labels:
                            room = grammar.parse_room(label)
                            spanning = [(r, a) for r, a, _ in lines if r is not None and r.holds(room)]
                            if len(spanning) < 2:
                                continue
                            # the junction the trip starts at: nothing read before it, no way back
                            first = came == b.spec.start.node
                            right = {"cases": True}
                            score = {
                                a: SIGN_SPAN_SCALE / (SIGN_SPAN_SCALE + r.high.number - r.low.number)
                                for r, a in spanning
                            }
                            best = max(score, key=lambda a: (score[a], a == "ahead"))
                            if "ahead" in score and score["ahead"] >= (1 - SIGN_TIE) * score[best]:
                                best = "ahead"
                            right["narrowest"] = best == turn
                            right["start_below"] = max(spanning, key=lambda x: x[0].low.number)[1] == turn
                            right["end_above"] = min(spanning, key=lambda x: x[0].high.number)[1] == turn
                            right["ahead"] = turn == "ahead"
                            for key, ok in right.items():
                                c[key] += ok
                                c[f"first_{key}"] += ok and first
    return c


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30, help="seeds 0..N-1 of every preset")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    c = count(args.seeds)
    rules = ("narrowest", "start_below", "end_above", "ahead")
    print(f"{c['cases']} room x approach cases with two or more lines spanning the room")
    print(markdown_table(["rule", "right", "share"], [[r, c[r], c[r] / max(1, c["cases"])] for r in rules]))
    print(f"\nof which {c['first_cases']} at the first junction of the trip (approached from the start)")
    first = [[r, c[f"first_{r}"], c[f"first_{r}"] / max(1, c["first_cases"])] for r in rules]
    print(markdown_table(["rule", "right", "share"], first))
    if args.json:
        write_json(args.json, {"machine": machine(), "seeds": args.seeds, **c})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
