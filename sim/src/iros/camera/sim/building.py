"""Buildings: corridors, rooms with door plates, directional signs, posters, derived walls.

building = make_building("tiny")            # a procedural preset
building = load_building("floor.yaml")      # or a hand-written file (see spec.py)
building.rooms["306"].approach              # where to stand in front of its door
"""

from __future__ import annotations

import functools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np
import yaml
from pydantic import ValidationError

from iros.camera.sim.geometry import Pose, WallSegments
from iros.camera.sim.graph import CorridorGraph, Place
from iros.camera.sim.spec import BuildingSpec, PosterSpec, StyleSpec

if TYPE_CHECKING:
    from iros.camera.sim.textures import WallAtlas

GRID_M = 0.05  # free-space raster used to derive the walls
DOOR_WIDTH_M = 0.9
DOOR_HEIGHT_M = 2.1
PLATE_W_M, PLATE_H_M, PLATE_Z_M = 0.40, 0.20, 1.45
SIGN_W_M, SIGN_Z_TOP_M = 1.3, 2.35
SIGN_BACK_M = 0.35  # a side-wall sign starts this far before the junction's mouth


class BuildingError(ValueError):
    """A building description that cannot be built; the message names the field."""


class UnknownRoomError(KeyError):
    """A goal room the building does not have."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown room"


DecalKind = Literal["door", "plate", "sign", "poster", "exit_door"]


@dataclass(frozen=True)
class Decal:
    """A flat picture on a wall: centre ``(x, y)`` on the wall line, ``normal`` into the corridor."""

    kind: DecalKind
    x: float
    y: float
    normal: tuple[float, float]
    width: float
    z0: float
    z1: float
    lines: tuple[str, ...] = ()
    arrows: tuple[str, ...] = ()  # per line: "left", "right", "ahead" or ""


@dataclass(frozen=True)
class RoomDoor:
    label: str
    corridor: tuple[str, str]
    at: float
    side: Literal["left", "right"]
    door: tuple[float, float]  # door centre on the wall line
    normal: tuple[float, float]  # unit normal from the wall into the corridor
    approach: tuple[float, float]  # the corridor centre-line point in front of the door


@dataclass
class Building:
    spec: BuildingSpec
    graph: CorridorGraph
    rooms: dict[str, RoomDoor]
    decals: list[Decal]
    walls: WallSegments
    start_pose: Pose
    seed: int = 0
    _atlas: WallAtlas | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def style(self) -> StyleSpec:
        return self.spec.style

    @property
    def width(self) -> float:
        return self.spec.corridor_width

    @property
    def wall_height(self) -> float:
        return self.spec.wall_height

    @property
    def atlas(self) -> WallAtlas:
        """The wall textures (built on first use: truth and routing never need them)."""
        if self._atlas is None:
            from iros.camera.sim.textures import build_atlas

            self._atlas = build_atlas(self)
        return self._atlas

    def room(self, label: str) -> RoomDoor:
        door = self.rooms.get(label.strip())
        if door is None:
            known = ", ".join(sorted(self.rooms, key=natural_key)) or "none"
            raise UnknownRoomError(f"room {label!r} is not in building {self.name!r}; rooms: {known}")
        return door

    def place_of(self, room: RoomDoor) -> Place:
        a, b = room.corridor
        return Place(a, b, room.at, 0.0)

    def is_free(self, x: float, y: float) -> bool:
        return self.graph.locate((x, y)) is not None

    def to_dict(self) -> dict[str, object]:
        return self.spec.model_dump(mode="json", by_alias=True)


def natural_key(label: str) -> tuple[object, ...]:
    return tuple(int(p) if p.isdigit() else p for p in re.split(r"(\d+)", label))


# --------------------------------------------------------------------------- construction


def build(spec: BuildingSpec, seed: int = 0) -> Building:
    """Derive walls, doors, signs and the start pose from a validated spec."""
    graph = CorridorGraph(spec.nodes, [(c.a, c.b) for c in spec.corridors], spec.corridor_width)
    walls = _walls(spec)
    rooms: dict[str, RoomDoor] = {}
    decals: list[Decal] = []
    for i, room in enumerate(spec.rooms):
        (x, y), n = _wall_point(spec, graph, room.corridor, room.at, room.side)
        rooms[room.label] = RoomDoor(
            label=room.label,
            corridor=room.corridor,
            at=room.at,
            side=room.side,
            door=(x, y),
            normal=n,
            approach=graph.point_on(Place(room.corridor[0], room.corridor[1], room.at, 0.0)),
        )
        _check_on_wall(walls, (x, y), n, DOOR_WIDTH_M + 0.1, f"rooms[{i}] ({room.label})")
        decals.append(Decal("door", x, y, n, DOOR_WIDTH_M, 0.0, DOOR_HEIGHT_M))
        # The plate hangs beside the door, on the right as one faces the door.
        right = (-n[1], n[0])
        px = x + right[0] * (DOOR_WIDTH_M / 2 + 0.1 + PLATE_W_M / 2)
        py = y + right[1] * (DOOR_WIDTH_M / 2 + 0.1 + PLATE_W_M / 2)
        _check_on_wall(walls, (px, py), n, PLATE_W_M, f"rooms[{i}] ({room.label}) door plate")
        decals.append(
            Decal(
                "plate",
                px,
                py,
                n,
                PLATE_W_M,
                PLATE_Z_M - PLATE_H_M / 2,
                PLATE_Z_M + PLATE_H_M / 2,
                (room.label,),
            )
        )
    for i, poster in enumerate(spec.posters):
        (x, y), n = _item_point(spec, graph, poster)
        _check_on_wall(walls, (x, y), n, poster.width, f"posters[{i}]")
        z0 = 1.5 - poster.height / 2
        decals.append(Decal("poster", x, y, n, poster.width, z0, z0 + poster.height, (poster.text,)))
    for i, sign in enumerate(spec.placed_signs):
        (x, y), n = _item_point(spec, graph, sign)
        _check_on_wall(walls, (x, y), n, sign.width, f"placed_signs[{i}]")
        height = sign.height if sign.height is not None else 0.16 * len(sign.lines) + 0.08
        arrows = tuple(sign.arrows) if sign.arrows else ("",) * len(sign.lines)
        decals.append(
            Decal("sign", x, y, n, sign.width, sign.top - height, sign.top, tuple(sign.lines), arrows)
        )
    _check_overlaps(spec, decals)
    if spec.exit is not None:
        decals.extend(_exit_door(spec, graph, walls))
    if spec.signs:
        decals.extend(_signs(spec, graph, rooms, walls))
    return Building(
        spec=spec,
        graph=graph,
        rooms=rooms,
        decals=decals,
        walls=walls,
        start_pose=_start(spec, graph),
        seed=seed,
    )


def _start(spec: BuildingSpec, graph: CorridorGraph) -> Pose:
    start = spec.start
    if start.node is not None:
        x, y = spec.nodes[start.node]
        towards = start.towards or (sorted(graph.adjacent[start.node]) or [None])[0]
        yaw = math.radians(start.yaw_deg)
        if start.towards is not None or towards is not None:
            tx, ty = spec.nodes[towards]  # type: ignore[index]
            yaw = math.atan2(ty - y, tx - x)
        pose = Pose(x, y, yaw)
    else:
        assert start.x is not None and start.y is not None
        pose = Pose(start.x, start.y, math.radians(start.yaw_deg))
    if graph.locate((pose.x, pose.y)) is None:
        raise BuildingError(f"start ({pose.x:g}, {pose.y:g}) is not inside any corridor")
    return pose


def _wall_point(
    spec: BuildingSpec, graph: CorridorGraph, corridor: tuple[str, str], at: float, side: str
) -> tuple[tuple[float, float], tuple[float, float]]:
    a, b = corridor
    ax, ay = spec.nodes[a]
    dx, dy = graph.direction(a, b)
    left = (-dy, dx)
    sign = 1.0 if side == "left" else -1.0
    half = spec.corridor_width / 2.0
    x = ax + dx * at + sign * left[0] * half
    y = ay + dy * at + sign * left[1] * half
    return (x, y), (-sign * left[0], -sign * left[1])


def _item_point(
    spec: BuildingSpec, graph: CorridorGraph, item: PosterSpec
) -> tuple[tuple[float, float], tuple[float, float]]:
    """A poster's or placed sign's centre on its wall: a side wall at ``at``, or the end wall
    at the corridor's second node, ``offset`` metres left of the centre line."""
    if item.side != "end":
        return _wall_point(spec, graph, item.corridor, item.at, item.side)
    a, b = item.corridor
    bx, by = spec.nodes[b]
    dx, dy = graph.direction(a, b)
    half = spec.corridor_width / 2.0
    x = bx + dx * half - dy * item.offset
    y = by + dy * half + dx * item.offset
    return (x, y), (-dx, -dy)


def _check_overlaps(spec: BuildingSpec, decals: list[Decal]) -> None:
    """Doors, plates, posters and hand-placed signs may not overlap on a wall (generated signs
    and the exit are placed where they fit). One line names both and the field to change."""
    names: list[str] = []
    for i, room in enumerate(spec.rooms):
        names += [f"rooms[{i}] ({room.label}) door", f"rooms[{i}] ({room.label}) door plate"]
    names += [f"posters[{i}]" for i in range(len(spec.posters))]
    names += [f"placed_signs[{i}]" for i in range(len(spec.placed_signs))]
    items = decals[: len(names)]  # build() appends them first, in this order
    for i, a in enumerate(items):
        for j in range(i + 1, len(items)):
            b = items[j]
            if a.normal != b.normal:
                continue
            dx, dy = b.x - a.x, b.y - a.y
            if abs(dx * a.normal[0] + dy * a.normal[1]) > 0.05:
                continue  # parallel walls, not the same one
            along = abs(-dx * a.normal[1] + dy * a.normal[0])
            if along < (a.width + b.width) / 2 - 1e-6 and min(a.z1, b.z1) > max(a.z0, b.z0):
                raise BuildingError(
                    f"{names[i]} and {names[j]} overlap on the wall at ({a.x:.2f}, {a.y:.2f}); "
                    "move one along the corridor (field 'at') or shrink it"
                )


def _check_on_wall(
    walls: WallSegments, point: tuple[float, float], n: tuple[float, float], width: float, what: str
) -> None:
    if _segment_at(walls, point, n, width) is None:
        raise BuildingError(
            f"{what} at ({point[0]:.2f}, {point[1]:.2f}) does not fit on a wall: it overlaps a "
            "junction or corridor end; move it along the corridor (field 'at')"
        )


def _segment_at(
    walls: WallSegments, point: tuple[float, float], n: tuple[float, float], width: float
) -> int | None:
    p = np.asarray(point)
    same_n = (np.abs(walls.n[:, 0] - n[0]) < 1e-6) & (np.abs(walls.n[:, 1] - n[1]) < 1e-6)
    rel = p[None, :] - walls.p0
    off = np.abs(np.sum(rel * walls.n, axis=1))
    u = np.sum(rel * walls.t, axis=1)
    ok = same_n & (off < GRID_M) & (u - width / 2 >= -1e-6) & (u + width / 2 <= walls.length + 1e-6)
    hits = np.flatnonzero(ok)
    return int(hits[0]) if hits.size else None


def _walls(spec: BuildingSpec) -> WallSegments:
    """Rasterise corridors (each widened by half a width past its ends) and trace the boundary."""
    half = spec.corridor_width / 2.0
    xs = [p[0] for p in spec.nodes.values()]
    ys = [p[1] for p in spec.nodes.values()]
    x_min, y_min = min(xs) - half - 2 * GRID_M, min(ys) - half - 2 * GRID_M
    nx = math.ceil((max(xs) + half + 2 * GRID_M - x_min) / GRID_M) + 2
    ny = math.ceil((max(ys) + half + 2 * GRID_M - y_min) / GRID_M) + 2
    # material: 0 rock, 1 free (plain walls), 2 free (glass walls); plain wins where they overlap
    material = np.zeros((ny, nx), dtype=np.uint8)
    for glass in (True, False):
        for c in spec.corridors:
            if (c.glass is True) != glass:
                continue
            (ax, ay), (bx, by) = spec.nodes[c.a], spec.nodes[c.b]
            i0 = round((min(ax, bx) - half - x_min) / GRID_M)
            i1 = round((max(ax, bx) + half - x_min) / GRID_M)
            j0 = round((min(ay, by) - half - y_min) / GRID_M)
            j1 = round((max(ay, by) + half - y_min) / GRID_M)
            material[j0:j1, i0:i1] = 2 if glass else 1
    # glass on one side only: the free cells along that wall, between the corridor's nodes,
    # carry the glass (a wall's material is its free cell's), so only that wall is glass
    for c in spec.corridors:
        if c.glass not in ("left", "right"):
            continue
        (ax, ay), (bx, by) = spec.nodes[c.a], spec.nodes[c.b]
        dx, dy = np.sign(bx - ax), np.sign(by - ay)
        sx, sy = (-dy, dx) if c.glass == "left" else (dy, -dx)  # the side's outward normal
        i_lo, i_hi = round((min(ax, bx) - x_min) / GRID_M), round((max(ax, bx) - x_min) / GRID_M)
        j_lo, j_hi = round((min(ay, by) - y_min) / GRID_M), round((max(ay, by) - y_min) / GRID_M)
        if sy:  # along x: the row just inside the wall at y +- half
            j = round((ay + sy * half - y_min) / GRID_M) - (1 if sy > 0 else 0)
            strip = material[j, i_lo:i_hi]
            strip[strip == 1] = 2
        else:  # along y: the column just inside the wall at x +- half
            i = round((ax + sx * half - x_min) / GRID_M) - (1 if sx > 0 else 0)
            strip = material[j_lo:j_hi, i]
            strip[strip == 1] = 2
    p0s: list[tuple[float, float]] = []
    ts: list[tuple[float, float]] = []
    ns: list[tuple[float, float]] = []
    lengths: list[float] = []
    glass_flags: list[bool] = []

    def add_runs(line: np.ndarray, fixed: float, horizontal: bool, normal_sign: float) -> None:
        # line: material of the free cell along a boundary (0 where no wall), split by material
        change = np.flatnonzero(np.diff(np.concatenate(([0], line, [0]))) != 0)
        for k in range(len(change) - 1):
            lo, hi = change[k], change[k + 1]
            mat = line[lo] if lo < len(line) else 0
            if mat == 0:
                continue
            if horizontal:
                start, end = x_min + lo * GRID_M, x_min + hi * GRID_M
                n = (0.0, normal_sign)
            else:
                start, end = y_min + lo * GRID_M, y_min + hi * GRID_M
                n = (normal_sign, 0.0)
            t = (-n[1], n[0])
            if horizontal:
                p0 = (start, fixed) if t[0] > 0 else (end, fixed)
            else:
                p0 = (fixed, start) if t[1] > 0 else (fixed, end)
            p0s.append(p0)
            ts.append(t)
            ns.append(n)
            lengths.append(end - start)
            glass_flags.append(bool(mat == 2))

    free = material > 0
    for j in range(1, ny):
        below, above = free[j - 1], free[j]
        y = y_min + j * GRID_M
        add_runs(np.where(below & ~above, material[j - 1], 0), y, True, -1.0)
        add_runs(np.where(~below & above, material[j], 0), y, True, 1.0)
    for i in range(1, nx):
        lower, upper = free[:, i - 1], free[:, i]
        x = x_min + i * GRID_M
        add_runs(np.where(lower & ~upper, material[:, i - 1], 0), x, False, -1.0)
        add_runs(np.where(~lower & upper, material[:, i], 0), x, False, 1.0)
    return WallSegments(
        p0=np.asarray(p0s, dtype=np.float64),
        t=np.asarray(ts, dtype=np.float64),
        n=np.asarray(ns, dtype=np.float64),
        length=np.asarray(lengths, dtype=np.float64),
        glass=np.asarray(glass_flags, dtype=bool),
    )


def _exit_door(spec: BuildingSpec, graph: CorridorGraph, walls: WallSegments) -> list[Decal]:
    node = spec.exit
    assert node is not None
    if graph.degree(node) != 1:
        return []  # an exit needs a corridor end wall to sit on
    (x, y), (dx, dy) = spec.nodes[node], graph.direction(node, graph.adjacent[node][0])
    half = spec.corridor_width / 2.0
    wx, wy = x - dx * half, y - dy * half
    if _segment_at(walls, (wx, wy), (dx, dy), 1.2) is None:
        return []
    return [
        Decal("exit_door", wx, wy, (dx, dy), 1.2, 0.0, DOOR_HEIGHT_M),
        Decal("sign", wx, wy, (dx, dy), 0.7, 2.15, 2.45, ("EXIT",), ("",)),
    ]


def branch_rooms(
    graph: CorridorGraph, rooms: dict[str, RoomDoor], node: str, exit_node: str | None
) -> dict[str, tuple[list[str], bool]]:
    """For each neighbour of ``node``: the rooms (and whether the exit) best reached through it."""
    out: dict[str, tuple[list[str], bool]] = {n: ([], False) for n in graph.adjacent[node]}
    here = Place(node, graph.adjacent[node][0], 0.0, 0.0)
    for label, room in rooms.items():
        route = graph.route(here, Place(room.corridor[0], room.corridor[1], room.at, 0.0))
        first = _first_neighbour(graph, node, route.points)
        if first is not None:
            out[first][0].append(label)
    if exit_node is not None and exit_node != node:
        route = graph.route(here, Place(exit_node, graph.adjacent[exit_node][0], 0.0, 0.0))
        first = _first_neighbour(graph, node, route.points)
        if first is not None:
            labels, _ = out[first]
            out[first] = (labels, True)
    return out


def _first_neighbour(graph: CorridorGraph, node: str, points: list[tuple[float, float]]) -> str | None:
    nx_, ny_ = graph.nodes[node]
    for p in points:
        if math.dist(p, (nx_, ny_)) > 1e-6:
            direction = (p[0] - nx_, p[1] - ny_)
            for nb in graph.adjacent[node]:
                dx, dy = graph.direction(node, nb)
                if (
                    direction[0] * dx + direction[1] * dy > 1e-6
                    and abs(direction[0] * dy - direction[1] * dx) < 1e-6
                ):
                    return nb
            return None
    return None


def room_range(labels: list[str]) -> str:
    ordered = sorted(labels, key=natural_key)
    return ordered[0] if len(ordered) == 1 else f"{ordered[0]}-{ordered[-1]}"


def relative_turn(incoming: tuple[float, float], outgoing: tuple[float, float]) -> str:
    cross = incoming[0] * outgoing[1] - incoming[1] * outgoing[0]
    dot = incoming[0] * outgoing[0] + incoming[1] * outgoing[1]
    if dot > 0.5:
        return "ahead"
    return "left" if cross > 0 else "right"


def _signs(
    spec: BuildingSpec, graph: CorridorGraph, rooms: dict[str, RoomDoor], walls: WallSegments
) -> list[Decal]:
    """A directional sign for every approach to every junction (degree >= 3)."""
    decals: list[Decal] = []
    half = spec.corridor_width / 2.0
    for node in sorted(graph.nodes):
        if graph.degree(node) < 3:
            continue
        branches = branch_rooms(graph, rooms, node, spec.exit)
        nx_, ny_ = graph.nodes[node]
        for came_from in sorted(graph.adjacent[node]):
            incoming = graph.direction(came_from, node)
            lines: list[str] = []
            arrows: list[str] = []
            for nb in sorted(graph.adjacent[node]):
                if nb == came_from:
                    continue
                labels, has_exit = branches[nb]
                turn = relative_turn(incoming, graph.direction(node, nb))
                if labels:
                    lines.append(room_range(labels))
                    arrows.append(turn)
                if has_exit:
                    lines.append("Exit")
                    arrows.append(turn)
            if not lines:
                continue
            order = {"left": 0, "ahead": 1, "right": 2}
            paired = sorted(zip(lines, arrows, strict=False), key=lambda p: (order[p[1]], p[0] == "Exit"))
            lines = [p[0] for p in paired][:4]
            arrows = [p[1] for p in paired][:4]
            height = 0.16 * len(lines) + 0.08
            straight = any(graph.direction(node, nb) == incoming for nb in graph.adjacent[node])
            if not straight:
                # the wall one faces when arriving at the junction
                wx, wy = nx_ + incoming[0] * half, ny_ + incoming[1] * half
                normal = (-incoming[0], -incoming[1])
            else:
                # the right-hand wall just before the junction
                right = (incoming[1], -incoming[0])
                back = half + SIGN_BACK_M + SIGN_W_M / 2
                wx = nx_ - incoming[0] * back + right[0] * half
                wy = ny_ - incoming[1] * back + right[1] * half
                normal = (-right[0], -right[1])
            if _segment_at(walls, (wx, wy), normal, SIGN_W_M) is None:
                continue
            decals.append(
                Decal(
                    "sign",
                    wx,
                    wy,
                    normal,
                    SIGN_W_M,
                    SIGN_Z_TOP_M - height,
                    SIGN_Z_TOP_M,
                    tuple(lines),
                    tuple(arrows),
                )
            )
    return decals


# --------------------------------------------------------------------------- public API


def make_building(preset: str, seed: int = 0) -> Building:
    """A procedural building of one of :data:`PRESETS`, deterministic for ``seed``."""
    if preset not in PRESETS:
        raise BuildingError(f"unknown building preset {preset!r}; presets: {', '.join(PRESETS)}")
    return _cached_build(preset, seed)


@functools.lru_cache(maxsize=16)
def _cached_build(preset: str, seed: int) -> Building:
    from iros.camera.sim.layout import preset_spec

    return build(preset_spec(preset, seed), seed)


def load_building(path: str | Path, seed: int = 0) -> Building:
    """Load a hand-written building file (YAML or JSON, see :mod:`iros.camera.sim.spec`)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise BuildingError(f"building file {path}: cannot read ({exc.strerror})") from None
    try:
        data = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise BuildingError(
            f"building file {path}: not valid {'JSON' if path.suffix == '.json' else 'YAML'}: {exc}"
        ) from None
    if not isinstance(data, dict):
        raise BuildingError(
            f"building file {path}: top level must be a mapping (name, nodes, corridors, ...)"
        )
    try:
        spec = BuildingSpec.model_validate(data)
    except ValidationError as exc:
        error = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in error["loc"])
        message = str(error["msg"]).removeprefix("Value error, ")
        raise BuildingError(f"building file {path}: {where + ': ' if where else ''}{message}") from None
    try:
        return build(spec, seed)
    except BuildingError as exc:
        raise BuildingError(f"building file {path}: {exc}") from None


PRESETS: tuple[str, ...] = ("tiny", "glass", "textureless_a", "textureless_b", "office", "residential")
