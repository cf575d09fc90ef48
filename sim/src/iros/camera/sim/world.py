"""The simulated robot in its building: three cameras, a kinematic omnidirectional base,
ultrasonic ranges.

    world = SimWorld(make_building("tiny"), rig=CameraRig.default(320, 240))
    world.apply(VelocityCommand(seq=0, stamp=0.0, vx=0.5, ttl_s=0.3))
    world.advance(0.1, now=0.1)
    views = world.render()              # {"left": View, "front": View, "right": View}
    frames = world.frame_set(seq=0, stamp=0.1)
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from iros.camera.sim.building import Building
from iros.camera.sim.geometry import (
    Pose,
    WallSegments,
    box_walls,
    cast_rays,
    join_walls,
    point_segment_distance,
)
from iros.camera.sim.render import Pinhole, render_views, visible_vanishing_points
from iros.shared.images import encode_jpeg
from iros.shared.messages import (
    Array,
    CameraImage,
    CameraName,
    FrameSet,
    Intrinsics,
    RangeReading,
    VelocityCommand,
)

__all__ = ["BaseEvent", "CameraRig", "CameraSpec", "Pose", "SimWorld", "View"]

ROBOT_RADIUS_M = 0.25
MAX_STEP_S = 0.02  # integration sub-step: at 1 m/s the base moves 2 cm between collision checks
RANGE_MAX_M = 5.0
SENSORS: dict[str, float] = {  # ultrasonic sensor name -> bearing (degrees, left positive)
    "front": 0.0,
    "front_left": 30.0,
    "front_right": -30.0,
    "left": 90.0,
    "right": -90.0,
    "back": 180.0,
}


@dataclass(frozen=True)
class CameraSpec:
    name: CameraName
    yaw_deg: float = 0.0
    hfov_deg: float = 90.0
    width: int = 640
    height: int = 480
    height_m: float = 1.2

    def pinhole(self) -> Pinhole:
        return Pinhole(self.yaw_deg, self.hfov_deg, self.width, self.height, self.height_m)

    def intrinsics(self) -> Intrinsics:
        p = self.pinhole()
        return Intrinsics(fx=p.fx, fy=p.fx, cx=p.cx, cy=p.cy)


@dataclass(frozen=True)
class CameraRig:
    """The cameras on the robot; the default is the paper's left/front/right at ±60°."""

    cameras: tuple[CameraSpec, ...] = (
        CameraSpec("left", 60.0),
        CameraSpec("front", 0.0),
        CameraSpec("right", -60.0),
    )

    @classmethod
    def default(
        cls,
        width: int = 640,
        height: int = 480,
        hfov_deg: float = 90.0,
        side_yaw_deg: float = 60.0,
        height_m: float = 1.2,
    ) -> CameraRig:
        return cls(
            tuple(
                CameraSpec(name, yaw, hfov_deg, width, height, height_m)
                for name, yaw in (("left", side_yaw_deg), ("front", 0.0), ("right", -side_yaw_deg))
            )
        )

    def camera(self, name: CameraName) -> CameraSpec:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        raise KeyError(f"rig has no {name} camera; cameras: {[c.name for c in self.cameras]}")


@dataclass(frozen=True)
class View:
    """One camera's rendering with its ground truth."""

    camera: CameraSpec
    rgb: np.ndarray  # (H, W, 3) uint8
    labels: np.ndarray  # (H, W) uint8 ADE20K ids
    depth: np.ndarray  # (H, W) float32 metres along the optical axis
    vanishing_point: tuple[float, float] | None
    vanishing_points: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class BaseEvent:
    """Something the base did that a log (and a test) should see."""

    kind: Literal["moving", "stopped", "collision"]
    time: float
    pose: Pose
    reason: str = ""


@dataclass
class SimWorld:
    building: Building
    pose: Pose | None = None
    rig: CameraRig = field(default_factory=CameraRig)
    radius: float = ROBOT_RADIUS_M
    noise_seed: int | None = None
    collided: bool = False
    command: VelocityCommand | None = None
    time: float = 0.0
    moving: bool = False
    rendered: int = 0
    travelled_m: float = 0.0
    _noise: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)
    # Obstacles (id -> square box): the ultrasonics and the base's contact check see them; the
    # cameras do not draw them (a test condition for the safety layer, not for perception).
    obstacles: dict[int, tuple[float, float, float]] = field(default_factory=dict)
    _solid: WallSegments | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.pose is None:
            self.pose = self.building.start_pose
        if self.noise_seed is None:
            self.noise_seed = self.building.seed

    # -- base

    def apply(self, cmd: VelocityCommand) -> None:
        """Take a velocity command; it drives the base until its TTL runs out or another arrives."""
        self.command = cmd

    def advance(self, dt: float, now: float) -> list[BaseEvent]:
        """Integrate the latest command for ``dt`` seconds ending at ``now``; returns base events."""
        events: list[BaseEvent] = []
        assert self.pose is not None
        t = now - dt
        remaining = dt
        while remaining > 1e-9:
            step = min(MAX_STEP_S, remaining)
            t += step
            remaining -= step
            cmd = self.command
            active = cmd is not None and not cmd.expired(t) and not cmd.is_stop()
            if not active:
                if self.moving:
                    reason = "stop command" if cmd is not None and cmd.is_stop() else "command expired (ttl)"
                    if cmd is None:
                        reason = "no command"
                    events.append(BaseEvent("stopped", t, self.pose, reason))
                    self.moving = False
                continue
            assert cmd is not None
            new = self.pose.moved(cmd.vx * step, cmd.vy * step, cmd.wz * step)
            if self._clearance(new) < self.radius:
                self.collided = True
                self.command = None  # a bumper stops the base until the next command
                events.append(BaseEvent("collision", t, self.pose, "wall contact"))
                if self.moving:
                    events.append(BaseEvent("stopped", t, self.pose, "collision"))
                self.moving = False
                continue
            if not self.moving:
                events.append(BaseEvent("moving", t, self.pose, f"vx={cmd.vx:g} vy={cmd.vy:g} wz={cmd.wz:g}"))
                self.moving = True
            self.collided = False
            self.travelled_m += math.hypot(new.x - self.pose.x, new.y - self.pose.y)
            self.pose = new
        self.time = now
        return events

    def _clearance(self, pose: Pose) -> float:
        return float(np.min(point_segment_distance(self.solid_walls, (pose.x, pose.y))))

    # -- obstacles

    def place_obstacle(self, x: float, y: float, size_m: float = 0.4) -> int:
        """Put a square box of side ``size_m`` centred at (x, y); returns its id."""
        if not 0.0 < size_m <= 5.0:
            raise ValueError(f"obstacle size {size_m} m: give (0, 5]")
        key = max(self.obstacles, default=0) + 1
        self.obstacles[key] = (x, y, size_m / 2.0)
        self._solid = None
        return key

    def remove_obstacle(self, key: int) -> None:
        self.obstacles.pop(key, None)
        self._solid = None

    @property
    def solid_walls(self) -> WallSegments:
        """The building's walls plus the obstacles' faces (what ranges and contact see)."""
        if not self.obstacles:
            return self.building.walls
        if self._solid is None:
            self._solid = join_walls([self.building.walls, *(box_walls(*b) for b in self.obstacles.values())])
        return self._solid

    def teleport(self, pose: Pose) -> None:
        self.pose = pose
        self.collided = False

    def ranges(self, stamp: float) -> RangeReading:
        """Simulated ultrasonic ranges from the body's surface, capped at RANGE_MAX_M."""
        assert self.pose is not None
        bearings = np.radians(np.asarray(list(SENSORS.values()))) + self.pose.yaw
        dirs = np.stack([np.cos(bearings), np.sin(bearings)], axis=1)
        hits = cast_rays(self.solid_walls, (self.pose.x, self.pose.y), dirs)
        values = np.clip(hits.distance - self.radius, 0.0, RANGE_MAX_M)
        return RangeReading(
            stamp=stamp, ranges_m={n: float(v) for n, v in zip(SENSORS, values, strict=False)}
        )

    # -- cameras

    def vanishing_points(self, cam: CameraSpec) -> list[tuple[float, float]]:
        """Pixels of the vanishing points of the corridor directions open from here."""
        assert self.pose is not None
        return visible_vanishing_points(self.building.walls, self.pose, cam.pinhole())

    def render(
        self, names: Collection[CameraName] | None = None, frame: int | None = None
    ) -> dict[CameraName, View]:
        """Every camera's view, or only those in ``names``.

        ``frame``: the noise frame of an earlier ``render`` at this pose to complete (its
        other cameras), so the views are exactly those one full rendering would have given;
        None starts a new frame. A front-only rendering followed by the sides costs one.
        """
        assert self.pose is not None
        style = self.building.style
        indexed = [(k, c) for k, c in enumerate(self.rig.cameras) if names is None or c.name in names]
        images = render_views(
            self.building.walls,
            self.building.atlas,
            self.building.wall_height,
            self.pose,
            [c.pinhole() for _, c in indexed],
            (style.brightness, style.fog_m, style.ambient),
        )
        index = self.rendered if frame is None else frame
        views: dict[CameraName, View] = {}
        for (k, cam), img in zip(indexed, images, strict=True):
            rgb = self._add_noise(img.rgb, k, index)
            vps = self.vanishing_points(cam)
            views[cam.name] = View(cam, rgb, img.labels, img.depth, vps[0] if vps else None, tuple(vps))
        if frame is None:
            self.rendered += 1
        return views

    def _add_noise(self, rgb: np.ndarray, camera_index: int, frame: int) -> np.ndarray:
        sigma = self.building.style.noise_sigma
        if sigma <= 0:
            return rgb
        h, w = rgb.shape[:2]
        tiles = self._noise.get((h, w))
        if tiles is None:
            rng = np.random.default_rng(self.noise_seed)
            noise = rng.normal(0.0, sigma, (h + 64, w + 64, 3))
            tiles = (
                np.clip(noise, 0, 255).astype(np.uint8),
                np.clip(-noise, 0, 255).astype(np.uint8),
            )
            self._noise[(h, w)] = tiles
        # a different window of the noise tile per frame and camera: noise changes frame to frame
        k = frame * 3 + camera_index
        oy, ox = (k * 37) % 64, (k * 23 + k // 64) % 64
        pos, neg = tiles
        # saturating uint8 add/subtract: no wrap-around at black or white
        noisy = cv2.add(rgb, np.ascontiguousarray(pos[oy : oy + h, ox : ox + w]))
        return cv2.subtract(noisy, np.ascontiguousarray(neg[oy : oy + h, ox : ox + w]))

    def frame_set(self, seq: int, stamp: float, quality: int = 85, source: str = "sim") -> FrameSet:
        """Render and encode all cameras as a FrameSet (JPEG + intrinsics + label images)."""
        views = self.render()
        return frame_set_from_views(views, seq, stamp, quality, source)


def frame_set_from_views(
    views: dict[CameraName, View], seq: int, stamp: float, quality: int = 85, source: str = "sim"
) -> FrameSet:
    images = []
    for name, view in views.items():
        cam = view.camera
        images.append(
            CameraImage(
                camera=name,
                width=cam.width,
                height=cam.height,
                data=encode_jpeg(view.rgb, quality),
                intrinsics=cam.intrinsics(),
                yaw_deg=(cam.yaw_deg + 180.0) % 360.0 - 180.0,
                labels=Array.from_numpy(np.ascontiguousarray(view.labels)),
            )
        )
    return FrameSet(seq=seq, stamp=stamp, source=source, cameras=images)
