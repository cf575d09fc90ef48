"""A building described as data: the format of hand-written YAML/JSON building files.

The procedural presets produce the same :class:`BuildingSpec`, so a generated floor can
be dumped, edited by hand and loaded back.

    name: demo
    nodes: {S: [0, 0], J: [12, 0], N: [12, 12], E: [24, 0]}
    corridors: [[S, J], {from: J, to: E, glass: left}, {from: J, to: N, glass: true}]
    rooms:
      - {label: "306", corridor: [J, N], at: 6.0, side: left}
    start: {node: S, towards: J}
    exit: S
    placed_signs:
      - {corridor: [S, J], at: 9.5, side: right, lines: ["301-310"], arrows: [left]}
    posters:
      - {corridor: [J, E], side: end, text: LAB}

Geometry: a corridor is ``corridor_width`` wide and extends half its width past each end
node, so a dead end's wall stands ``corridor_width / 2`` beyond its node and a corner's walls
meet there; ``at`` runs from the first node along the centre line (0 to the corridor's
length). Doors (0.9 m), their plates (0.4 m, 0.1 m to the right of the door as one faces
it), posters and hand-placed signs must not overlap on a wall: a file where they do is
rejected with one line naming both. ``glass`` is per corridor (``true``: both side walls)
or per wall (``left`` / ``right`` as one walks from ``from`` to ``to``).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Rgb = tuple[int, int, int]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class CorridorSpec(_Strict):
    a: str = Field(alias="from")
    b: str = Field(alias="to")
    glass: bool | Literal["left", "right"] = Field(
        default=False,
        description="glass side walls (rooms behind glass): true = both; 'left' / 'right' = that wall "
        "only, as seen walking from `from` to `to`",
    )

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, data: Any) -> Any:
        if isinstance(data, (list, tuple)):
            if len(data) != 2:
                raise ValueError(f"a corridor is a pair of node names, got {list(data)}")
            return {"from": data[0], "to": data[1]}
        return data


class WallItemSpec(_Strict):
    """Something on a corridor's side wall, placed ``at`` metres from the corridor's first node."""

    corridor: tuple[str, str]
    at: float = Field(ge=0.0)
    side: Literal["left", "right"] = Field(description="side as seen walking from the first node")


class RoomSpec(WallItemSpec):
    label: str = Field(min_length=1, max_length=16, pattern=r"^[A-Za-z0-9][A-Za-z0-9 .-]*$")


class PosterSpec(WallItemSpec):
    """A poster on a side wall (``side: left|right``, ``at`` metres along), or on the end wall
    at the corridor's second node (``side: end``; ``offset`` metres left of the centre line as
    seen walking from the first node; ``at`` is ignored)."""

    side: Literal["left", "right", "end"] = Field(description="side as seen walking from the first node")
    at: float = Field(default=0.0, ge=0.0)
    offset: float = Field(default=0.0, description="end walls: metres left of the corridor's centre line")
    text: str = Field(default="", max_length=24)
    width: float = Field(default=0.6, gt=0.1, le=2.0)
    height: float = Field(default=0.8, gt=0.1, le=1.6)


SignArrow = Literal["left", "right", "ahead", ""]


class SignSpec(PosterSpec):
    """A hand-placed directional sign: up to four lines, each with an arrow (drawn as the
    generated signs draw theirs: ``<-``/``->`` after the text, a drawn up-arrow for ahead).
    Placed like a poster (side wall at ``at``, or ``side: end``), its top edge at ``top``."""

    text: str = Field(default="", max_length=0, description="unused: signs carry lines")
    lines: list[Annotated[str, Field(min_length=1, max_length=24)]] = Field(min_length=1, max_length=4)
    arrows: list[SignArrow] = Field(default_factory=list, description="one per line ('' for none)")
    width: float = Field(default=1.3, gt=0.1, le=3.0)
    height: float | None = Field(default=None, gt=0.05, le=1.2, description="default 0.16 m a line + 0.08")
    top: float = Field(default=2.35, gt=0.3, le=6.0, description="height of the sign's top edge (m)")

    @model_validator(mode="after")
    def _arrows_per_line(self) -> SignSpec:
        if self.arrows and len(self.arrows) != len(self.lines):
            raise ValueError(
                f"arrows has {len(self.arrows)} entries for {len(self.lines)} lines; give one a line"
            )
        return self


class StartSpec(_Strict):
    node: str | None = None
    towards: str | None = Field(default=None, description="face the neighbour node of this name")
    x: float | None = None
    y: float | None = None
    yaw_deg: float = 0.0

    @model_validator(mode="after")
    def _one_form(self) -> StartSpec:
        if self.node is None and (self.x is None or self.y is None):
            raise ValueError("start needs either node (and optionally towards) or x and y")
        return self


class StyleSpec(_Strict):
    """Look of a building: colours, texture kinds, lighting and sensor noise."""

    wall_rgb: Rgb = (214, 208, 196)
    wall_texture: Literal["plain", "noise", "panels", "bricks"] = "noise"
    wall_contrast: float = Field(default=1.0, ge=0.0, le=3.0, description="scale of texture variation")
    glass_rgb: Rgb = (150, 180, 190)
    floor_rgb: Rgb = (150, 140, 128)
    floor_alt_rgb: Rgb = (120, 112, 104)
    floor_tile_m: float = Field(default=0.6, gt=0.05, le=5.0)
    ceiling_rgb: Rgb = (236, 236, 232)
    light_rgb: Rgb = (255, 255, 245)
    door_rgb: Rgb = (126, 86, 52)
    frame_rgb: Rgb = (90, 90, 96)
    plate_bg_rgb: Rgb = (245, 245, 240)
    plate_fg_rgb: Rgb = (20, 20, 30)
    sign_bg_rgb: Rgb = (240, 240, 235)
    sign_fg_rgb: Rgb = (15, 40, 90)
    brightness: float = Field(default=1.0, gt=0.0, le=2.0)
    fog_m: float = Field(default=25.0, gt=0.0, description="distance at which light falls to ~37 %")
    ambient: float = Field(default=0.45, ge=0.0, le=1.0, description="light left at infinite distance")
    noise_sigma: float = Field(default=3.0, ge=0.0, le=40.0, description="sensor noise, grey levels")


class BuildingSpec(_Strict):
    name: str = Field(default="building", min_length=1, max_length=64)
    corridor_width: float = Field(default=2.0, ge=1.0, le=6.0)
    wall_height: float = Field(default=2.6, ge=2.0, le=6.0)
    nodes: dict[str, tuple[float, float]] = Field(min_length=2)
    corridors: list[CorridorSpec] = Field(min_length=1)
    rooms: list[RoomSpec] = Field(default_factory=list)
    posters: list[PosterSpec] = Field(default_factory=list)
    signs: bool = Field(default=True, description="generate directional signs at junctions")
    placed_signs: list[SignSpec] = Field(
        default_factory=list,
        description="hand-placed signs, beside (or, with signs: false, instead of) generated ones",
    )
    start: StartSpec
    exit: str | None = Field(default=None, description="node with the building's exit door")
    style: StyleSpec = StyleSpec()

    @field_validator("nodes")
    @classmethod
    def _names(cls, nodes: dict[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
        for name in nodes:
            if not name:
                raise ValueError("node names must be non-empty")
        return nodes

    @model_validator(mode="after")
    def _consistent(self) -> BuildingSpec:
        known = set(self.nodes)
        seen: set[frozenset[str]] = set()
        for i, c in enumerate(self.corridors):
            for end in (c.a, c.b):
                if end not in known:
                    raise ValueError(f"corridors[{i}] names unknown node {end!r}; nodes: {sorted(known)}")
            if c.a == c.b:
                raise ValueError(f"corridors[{i}] joins node {c.a!r} to itself")
            (ax, ay), (bx, by) = self.nodes[c.a], self.nodes[c.b]
            if abs(ax - bx) > 1e-9 and abs(ay - by) > 1e-9:
                raise ValueError(
                    f"corridors[{i}] {c.a}->{c.b} is diagonal; corridors must be axis-aligned "
                    "(same x or same y)"
                )
            length = abs(ax - bx) + abs(ay - by)
            if length < self.corridor_width:
                raise ValueError(f"corridors[{i}] {c.a}->{c.b} is {length:g} m, shorter than its width")
            pair = frozenset((c.a, c.b))
            if pair in seen:
                raise ValueError(f"corridors[{i}] {c.a}->{c.b} is listed twice")
            seen.add(pair)
        by_pair = {frozenset((c.a, c.b)): c for c in self.corridors}
        labels: set[str] = set()
        for kind, items in (
            ("rooms", self.rooms),
            ("posters", self.posters),
            ("placed_signs", self.placed_signs),
        ):
            for i, item in enumerate(items):
                corridor = by_pair.get(frozenset(item.corridor))
                if corridor is None:
                    raise ValueError(f"{kind}[{i}] is on corridor {list(item.corridor)}, which is not listed")
                (ax, ay), (bx, by) = self.nodes[item.corridor[0]], self.nodes[item.corridor[1]]
                length = abs(ax - bx) + abs(ay - by)
                if item.side != "end" and item.at > length:
                    raise ValueError(
                        f"{kind}[{i}] at={item.at:g} m is past the corridor's end ({length:g} m)"
                    )
        for i, room in enumerate(self.rooms):
            if room.label in labels:
                raise ValueError(f"rooms[{i}] label {room.label!r} is used twice")
            labels.add(room.label)
        if self.start.node is not None and self.start.node not in known:
            raise ValueError(f"start.node {self.start.node!r} is not a node; nodes: {sorted(known)}")
        if self.start.towards is not None and self.start.towards not in known:
            raise ValueError(f"start.towards {self.start.towards!r} is not a node")
        if self.exit is not None and self.exit not in known:
            raise ValueError(f"exit {self.exit!r} is not a node")
        return self
