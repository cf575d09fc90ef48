"""A small 2.5-D ray caster of corridors with known geometry, for perception tests.

Walls are vertical segments on a plan; each image column casts one horizontal ray, the
nearest wall gives the wall's rows and the rest is floor below / ceiling above. It writes
the RGB image, the ADE20K label image and the ground-truth vanishing point of the corridor
axis, so tests know exactly where a branch is and where the VP must be.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from iros.shared import ade20k
from iros.shared.images import camera_image
from iros.shared.messages import Array, CameraImage, CameraName, FrameSet

WALL_RGB = np.array([196, 186, 166], np.float32)
SIDE_WALL_RGB = np.array([176, 190, 200], np.float32)
FLOOR_RGB = np.array([112, 104, 96], np.float32)
CEILING_RGB = np.array([232, 232, 228], np.float32)
DOOR_RGB = np.array([104, 66, 38], np.float32)
CAMERA_YAWS: dict[CameraName, float] = {"left": 60.0, "front": 0.0, "right": -60.0}


@dataclass
class Wall:
    a: tuple[float, float]
    b: tuple[float, float]
    doors: list[tuple[float, float]] = field(default_factory=list)  # metres along a->b
    rgb: np.ndarray = field(default_factory=lambda: WALL_RGB)


@dataclass
class Plan:
    walls: list[Wall]
    axis_yaw: float = 0.0  # direction of the corridor the robot drives along


def corridor(
    length: float = 40.0,
    half_width: float = 1.0,
    left_branch_at: float | None = None,
    right_branch_at: float | None = None,
    branch_width: float = 2.0,
    branch_length: float = 12.0,
    door_spacing: float = 5.0,
) -> Plan:
    """A straight corridor along +x from x=-2, optionally with side branches starting at x=…_at.

    Doors sit at the same places with or without a branch (except inside the opening), so a
    corridor and a junction seen from one pose differ by the branch alone.
    """
    h = half_width
    walls: list[Wall] = [Wall((length, h), (length, -h)), Wall((-2.0, -h), (-2.0, h))]
    for sign, at, offset in ((1.0, left_branch_at, 1.0), (-1.0, right_branch_at, 3.5)):
        doors = [(d, d + 0.9) for d in np.arange(offset, length - 2.0, door_spacing)]
        pieces = [(-2.0, length)] if at is None else [(-2.0, at), (at + branch_width, length)]
        for x0, x1 in pieces:
            inside = [(d0 - x0, d1 - x0) for d0, d1 in doors if d0 >= x0 + 0.2 and d1 <= x1 - 0.2]
            if sign > 0:  # keep every wall's a->b direction consistent for door offsets
                walls.append(Wall((x0, h), (x1, h), doors=inside))
            else:
                walls.append(Wall((x0, -h), (x1, -h), doors=inside))
        if at is not None:
            far = sign * (h + branch_length)
            walls += [
                Wall((at, sign * h), (at, far), rgb=SIDE_WALL_RGB),
                Wall((at + branch_width, far), (at + branch_width, sign * h), rgb=SIDE_WALL_RGB),
                Wall((at, far), (at + branch_width, far)),
            ]
    return Plan(walls)


def straight_corridor(**kwargs: float) -> Plan:
    return corridor(**kwargs)


def junction(at: float = 10.0, left: bool = True, right: bool = False, **kwargs: float) -> Plan:
    return corridor(left_branch_at=at if left else None, right_branch_at=at if right else None, **kwargs)


@dataclass(frozen=True)
class View:
    rgb: np.ndarray
    labels: np.ndarray
    vanishing_point: tuple[float, float] | None


def render(
    plan: Plan,
    x: float,
    y: float,
    yaw_deg: float,
    *,
    width: int = 320,
    height: int = 240,
    hfov_deg: float = 90.0,
    camera_height: float = 1.2,
    ceiling: float = 2.6,
    noise: float = 2.0,
    seed: int = 0,
) -> View:
    yaw = math.radians(yaw_deg)
    f = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    cx, cy = width / 2.0, height / 2.0
    cols = np.arange(width) + 0.5
    rel = np.arctan((cx - cols) / f)  # left of the optical axis is positive (CCW)
    ang = yaw + rel
    dx, dy = np.cos(ang), np.sin(ang)
    best_t = np.full(width, np.inf)
    best_wall = np.full(width, -1)
    best_s = np.zeros(width)
    for i, wall in enumerate(plan.walls):
        ax, ay = wall.a
        ex, ey = wall.b[0] - ax, wall.b[1] - ay
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((ax - x) * ey - (ay - y) * ex) / denom
            s = ((ax - x) * dy - (ay - y) * dx) / denom
        hit = (np.abs(denom) > 1e-9) & (t > 1e-6) & (s >= 0) & (s <= 1) & (t < best_t)
        best_t = np.where(hit, t, best_t)
        best_wall = np.where(hit, i, best_wall)
        best_s = np.where(hit, s * math.hypot(ex, ey), best_s)
    depth = best_t * np.cos(rel)  # along the optical axis
    rows = (np.arange(height) + 0.5)[:, None]
    top = cy - f * (ceiling - camera_height) / depth
    bottom = cy + f * camera_height / depth
    is_wall = (rows >= top[None, :]) & (rows < bottom[None, :])
    is_floor = rows >= bottom[None, :]
    rgb = np.zeros((height, width, 3), np.float32)
    labels = np.full((height, width), ade20k.UNLABELED, np.uint8)

    # Floor and ceiling: shade by distance and draw 1 m tiles on the floor.
    with np.errstate(divide="ignore"):
        floor_depth = f * camera_height / np.maximum(rows - cy, 1e-6)
        ceil_depth = f * (ceiling - camera_height) / np.maximum(cy - rows, 1e-6)
    dist = floor_depth / np.cos(rel)[None, :]
    fx_world = x + dist * dx[None, :]
    fy_world = y + dist * dy[None, :]
    tile = (np.abs(fx_world - np.round(fx_world)) < 0.03) | (np.abs(fy_world - np.round(fy_world)) < 0.03)
    floor_rgb = FLOOR_RGB[None, None, :] * (1.0 / (1.0 + 0.03 * floor_depth))[..., None]
    floor_rgb = np.where(tile[..., None], floor_rgb * 0.7, floor_rgb)
    rgb = np.where(is_floor[..., None], floor_rgb, rgb)
    labels[is_floor] = ade20k.FLOOR
    is_ceiling = (rows < top[None, :]) & (rows < cy)
    ceil_rgb = CEILING_RGB[None, None, :] * (1.0 / (1.0 + 0.02 * ceil_depth))[..., None]
    rgb = np.where(is_ceiling[..., None], ceil_rgb, rgb)
    labels[is_ceiling] = ade20k.CEILING

    # Walls with doors; the height of a wall pixel tells door (below 2.05 m) from wall.
    z = camera_height - (rows - cy) * depth[None, :] / f
    wall_rgb = np.zeros((height, width, 3), np.float32)
    wall_label = np.zeros((height, width), np.uint8)
    for i, wall in enumerate(plan.walls):
        col = best_wall == i
        if not col.any():
            continue
        in_door = np.zeros(width, bool)
        for s0, s1 in wall.doors:
            in_door |= (best_s >= s0) & (best_s <= s1)
        door = col[None, :] & in_door[None, :] & (z < 2.05)
        base = np.where(door[..., None], DOOR_RGB, wall.rgb)
        wall_rgb = np.where(col[None, :, None], base, wall_rgb)
        wall_label = np.where(col[None, :], np.where(door, ade20k.DOOR, ade20k.WALL), wall_label)
    shade = (1.0 / (1.0 + 0.04 * best_t))[None, :, None]
    rgb = np.where(is_wall[..., None], wall_rgb * shade, rgb)
    labels = np.where(is_wall, wall_label, labels).astype(np.uint8)
    if noise > 0:
        rgb += np.random.default_rng(seed).normal(0.0, noise, rgb.shape)
    rgb8 = np.clip(rgb, 0, 255).astype(np.uint8)

    rel_axis = (plan.axis_yaw - yaw + math.pi) % (2 * math.pi) - math.pi
    vp = None
    if math.cos(rel_axis) > 0.05:
        vp = (cx - f * math.tan(rel_axis), cy)
    return View(rgb=rgb8, labels=labels, vanishing_point=vp)


def frame_set(
    plan: Plan,
    x: float,
    y: float = 0.0,
    yaw_deg: float = 0.0,
    *,
    seq: int = 0,
    width: int = 320,
    height: int = 240,
    cameras: tuple[CameraName, ...] = ("left", "front", "right"),
    with_labels: bool = True,
) -> FrameSet:
    images: list[CameraImage] = []
    for name in cameras:
        view = render(plan, x, y, yaw_deg + CAMERA_YAWS[name], width=width, height=height, seed=seq)
        image = camera_image(name, view.rgb, yaw_deg=CAMERA_YAWS[name], quality=90)
        if with_labels:
            image = image.model_copy(update={"labels": Array.from_numpy(view.labels)})
        images.append(image)
    return FrameSet(seq=seq, stamp=float(seq) * 0.1, source="synthetic", cameras=images)
