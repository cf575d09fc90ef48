"""JPEG in and out of CameraImage, the only image encoding on the bus."""

from __future__ import annotations

import cv2
import numpy as np

from iros.shared.messages import CameraImage, CameraName, Intrinsics


class ImageDecodeError(ValueError):
    """Bytes that are not a decodable JPEG, or decode to the wrong size."""


def encode_jpeg(rgb: np.ndarray, quality: int = 85) -> bytes:
    """Encode an HxWx3 uint8 RGB image as JPEG."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected HxWx3 uint8 RGB, got {rgb.dtype} {rgb.shape}")
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return buf.tobytes()


def decode_jpeg(data: bytes) -> np.ndarray:
    """Decode JPEG bytes to HxWx3 uint8 RGB, or raise ImageDecodeError."""
    array = np.frombuffer(data, dtype=np.uint8)
    bgr = cv2.imdecode(array, cv2.IMREAD_COLOR) if array.size else None
    if bgr is None:
        raise ImageDecodeError(f"{len(data)} bytes do not decode as JPEG")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def camera_image(
    camera: CameraName,
    rgb: np.ndarray,
    *,
    hfov_deg: float = 90.0,
    yaw_deg: float = 0.0,
    quality: int = 85,
) -> CameraImage:
    """Build a CameraImage from an RGB array with pinhole intrinsics from the field of view."""
    height, width = rgb.shape[:2]
    fx = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
    return CameraImage(
        camera=camera,
        width=width,
        height=height,
        data=encode_jpeg(rgb, quality),
        intrinsics=Intrinsics(fx=float(fx), fy=float(fx), cx=width / 2.0, cy=height / 2.0),
        yaw_deg=yaw_deg,
    )


def decode_camera(image: CameraImage) -> np.ndarray:
    """Decode a CameraImage and check that it has the size its metadata claims."""
    rgb = decode_jpeg(image.data)
    if rgb.shape[:2] != (image.height, image.width):
        raise ImageDecodeError(
            f"{image.camera} camera: JPEG is {rgb.shape[1]}x{rgb.shape[0]}, "
            f"metadata says {image.width}x{image.height}"
        )
    return rgb
