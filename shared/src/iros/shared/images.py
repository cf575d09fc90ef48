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


_REDUCED = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
            8: cv2.IMREAD_REDUCED_COLOR_8}  # fmt: skip
# Decode straight to RGB where OpenCV can (4.11+: no BGR->RGB pass, 0.2 ms a 640x480 image),
# and leave EXIF orientation alone: a robot camera's pixels are laid out as its mount says.
_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)
_FLAGS = {
    s: ((f & ~cv2.IMREAD_COLOR) | _RGB if _RGB is not None else f) | cv2.IMREAD_IGNORE_ORIENTATION
    for s, f in _REDUCED.items()
}
JPEG_SCALES = tuple(sorted(_REDUCED))


def decode_jpeg(data: bytes, scale: int = 1) -> np.ndarray:
    """Decode JPEG bytes to HxWx3 uint8 RGB, or raise ImageDecodeError.

    ``scale`` 2, 4 or 8 decodes at 1/scale size straight from the DCT coefficients (libjpeg's
    scaled IDCT): several times cheaper than a full decode and a resize. The result is
    ceil(W / scale) x ceil(H / scale), see :func:`scaled_size`.
    """
    flag = _FLAGS.get(scale)
    if flag is None:
        raise ValueError(f"JPEG decode scale {scale}: use one of {JPEG_SCALES}")
    array = np.frombuffer(data, dtype=np.uint8)
    image = cv2.imdecode(array, flag) if array.size else None
    if image is None:
        raise ImageDecodeError(f"{len(data)} bytes do not decode as JPEG")
    return image if _RGB is not None else cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


# Start-of-frame markers (baseline, extended, progressive, lossless; Huffman or arithmetic):
# the segment that holds the image size. DHT (C4), JPG (C8) and DAC (CC) are not frames.
_SOF = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF})
_NO_LENGTH = frozenset({0x01, *range(0xD0, 0xD8)})  # TEM and the restart markers


def jpeg_size(data: bytes) -> tuple[int, int]:
    """(width, height) from the JPEG frame header, without decoding (a few µs: the KFC gate
    decodes at 1/4 and still checks the exact size against the metadata)."""
    n = len(data)
    if n < 4 or data[0] != 0xFF or data[1] != 0xD8:
        raise ImageDecodeError(f"{n} bytes are not a JPEG (no start-of-image marker)")
    i = 2
    while i + 4 <= n:
        if data[i] != 0xFF:
            raise ImageDecodeError(f"no JPEG marker at byte {i}")
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte before a marker
            i += 1
            continue
        if marker in _NO_LENGTH:
            i += 2
            continue
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if marker in _SOF:
            if length < 7 or i + 9 > n:
                break
            height = int.from_bytes(data[i + 5 : i + 7], "big")
            width = int.from_bytes(data[i + 7 : i + 9], "big")
            return width, height
        if marker in (0xD9, 0xDA):  # end of image / start of scan before any frame header
            break
        i += 2 + length
    raise ImageDecodeError(f"{n} bytes have no JPEG frame header")


def scaled_size(width: int, height: int, scale: int) -> tuple[int, int]:
    """(width, height) of a JPEG of that size decoded at 1/scale."""
    return -(-width // scale), -(-height // scale)


def largest_scale(width: int, height: int, min_side: int) -> int:
    """The largest JPEG decode scale whose image still has a short side of ``min_side`` or more."""
    fits = [s for s in JPEG_SCALES if min(scaled_size(width, height, s)) >= min_side]
    return max(fits) if fits else 1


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
