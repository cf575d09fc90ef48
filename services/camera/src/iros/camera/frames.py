"""Captured images to FrameSets: JPEG, pinhole intrinsics from the rig settings, labels."""

from __future__ import annotations

import numpy as np

from iros.camera.sources import CaptureSet
from iros.shared.config import CameraSettings
from iros.shared.images import encode_jpeg
from iros.shared.messages import Array, CameraImage, CameraName, FrameSet, Intrinsics


def mount_yaw(settings: CameraSettings, camera: CameraName) -> float:
    return {"left": settings.side_yaw_deg, "front": 0.0, "right": -settings.side_yaw_deg}[camera]


def intrinsics_for(width: int, height: int, hfov_deg: float) -> Intrinsics:
    fx = (width / 2.0) / float(np.tan(np.radians(hfov_deg) / 2.0))
    return Intrinsics(fx=fx, fy=fx, cx=width / 2.0, cy=height / 2.0)


def frame_set_from_captures(
    captures: CaptureSet, seq: int, stamp: float, settings: CameraSettings, source: str
) -> FrameSet | None:
    """A FrameSet of every capture (None when there is none)."""
    if captures.original is not None:
        return captures.original.model_copy(update={"seq": seq, "stamp": stamp, "source": source})
    images = []
    for cam in ("left", "front", "right"):
        cap = captures.captures.get(cam)
        if cap is None:
            continue
        h, w = cap.rgb.shape[:2]
        labels = None
        if cap.labels is not None and cap.labels.shape == (h, w):
            labels = Array.from_numpy(np.ascontiguousarray(cap.labels.astype(np.uint8, copy=False)))
        images.append(
            CameraImage(
                camera=cam,
                width=w,
                height=h,
                data=encode_jpeg(cap.rgb, settings.jpeg_quality),
                intrinsics=intrinsics_for(w, h, settings.hfov_deg),
                yaw_deg=mount_yaw(settings, cam),
                labels=labels,
            )
        )
    if not images:
        return None
    return FrameSet(seq=seq, stamp=stamp, source=source, cameras=images)
