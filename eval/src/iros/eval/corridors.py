"""How often a run walks each corridor: issue 16's "never the same corridor more than twice".

Scored on the simulator's true path and the building's corridors, after the episode: no
decision reads it. A *walk* is a stretch along one corridor in one direction of at least
``min_walk_m``; turning round on it starts another walk, and so does entering it again.
Points within ``junction_m`` of a node are left out, so the few decimetres a turn at a
junction sweeps through the crossing corridor's end are not walks of it. Going down a dead
end and back is two walks; the third walk of a corridor is what a person would not do.

    walks = corridor_walks(path, segments)   # {(a, b): n}
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

Point = tuple[float, float]
Segment = tuple[Point, Point]


def _locate(
    x: float, y: float, segments: Mapping[tuple[str, str], Segment], junction_m: float, reach_m: float
) -> tuple[tuple[str, str], float] | None:
    """The corridor the point is on and how far along it (m), or None near a node or off
    every corridor."""
    best: tuple[float, tuple[str, str], float] | None = None
    for key, ((ax, ay), (bx, by)) in segments.items():
        dx, dy = bx - ax, by - ay
        length = math.hypot(dx, dy)
        if length == 0.0:
            continue
        t = max(0.0, min(length, ((x - ax) * dx + (y - ay) * dy) / length))
        off = math.hypot(x - (ax + dx * t / length), y - (ay + dy * t / length))
        if best is None or off < best[0]:
            best = (off, key, t)
    if best is None or best[0] > reach_m:
        return None
    _, key, t = best
    ((ax, ay), (bx, by)) = segments[key]
    if min(math.hypot(x - ax, y - ay), math.hypot(x - bx, y - by)) < junction_m:
        return None
    return key, t


def corridor_walks(
    path: Iterable[Sequence[float]],
    segments: Mapping[tuple[str, str], Segment],
    *,
    min_walk_m: float = 1.0,
    junction_m: float = 1.5,
    reach_m: float = 3.0,
) -> dict[tuple[str, str], int]:
    """Walks per corridor (only those walked at least once) along ``path`` ((x, y, ...)
    samples, in order); ``segments`` maps a corridor's node names to its end points."""
    walks: dict[tuple[str, str], int] = {}
    current: tuple[str, str] | None = None
    anchor = 0.0
    direction = 0
    for p in path:
        at = _locate(float(p[0]), float(p[1]), segments, junction_m, reach_m)
        if at is None:
            continue
        key, t = at
        if key != current:
            current, anchor, direction = key, t, 0
            continue
        step = t - anchor
        if abs(step) < min_walk_m:
            continue
        sign = 1 if step > 0 else -1
        if sign != direction:
            walks[key] = walks.get(key, 0) + 1
            direction = sign
        anchor = t
    return walks


def most_walked(walks: Mapping[tuple[str, str], int]) -> tuple[str, int]:
    """('a-b', n) for the corridor walked most often; ('', 0) when none was walked."""
    if not walks:
        return "", 0
    key = max(sorted(walks), key=lambda k: walks[k])
    return f"{key[0]}-{key[1]}", walks[key]


def building_segments(spec: object) -> dict[tuple[str, str], Segment]:
    """The corridors of a BuildingSpec as end points, for :func:`corridor_walks`."""
    nodes = spec.nodes  # type: ignore[attr-defined]
    return {(c.a, c.b): (tuple(nodes[c.a]), tuple(nodes[c.b])) for c in spec.corridors}  # type: ignore[attr-defined]
