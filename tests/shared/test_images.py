"""JPEG on the bus: reduced-scale decodes, the header-only size, the scale the gate picks."""

from __future__ import annotations

import io

import numpy as np
import pytest

from iros.shared.images import (
    JPEG_SCALES,
    ImageDecodeError,
    decode_jpeg,
    encode_jpeg,
    jpeg_size,
    largest_scale,
    scaled_size,
)

pytestmark = pytest.mark.unit


def _picture(width: int, height: int) -> np.ndarray:
    """A smooth colour picture (JPEG-friendly), left half red-ish, right half blue-ish."""
    x = np.linspace(0, 255, width, dtype=np.float32)[None, :, None]
    y = np.linspace(0, 255, height, dtype=np.float32)[:, None, None]
    rgb = np.concatenate([255 - x + 0 * y, y + 0 * x, x + 0 * y], axis=2)
    return rgb.astype(np.uint8)


@pytest.mark.parametrize("size", [(640, 480), (641, 481), (320, 240), (17, 9)])
def test_reduced_decodes_have_the_rounded_up_size_and_the_same_picture(size: tuple[int, int]) -> None:
    width, height = size
    rgb = _picture(width, height)
    data = encode_jpeg(rgb, quality=95)
    full = decode_jpeg(data)
    assert full.shape == (height, width, 3)
    assert np.abs(full.astype(int) - rgb).mean() < 3.0  # RGB order kept (red left, blue right)
    for scale in JPEG_SCALES:
        small = decode_jpeg(data, scale)
        w, h = scaled_size(width, height, scale)
        assert small.shape == (h, w, 3)
        # The 1/scale picture is the full one averaged: compare against a block mean.
        ref = full[: (height // scale) * scale, : (width // scale) * scale].astype(np.float32)
        ref = ref.reshape(height // scale, scale, width // scale, scale, 3).mean(axis=(1, 3))
        assert np.abs(small[: height // scale, : width // scale] - ref).mean() < 4.0


def test_an_unknown_scale_names_the_choices() -> None:
    with pytest.raises(ValueError, match=r"scale 3: use one of \(1, 2, 4, 8\)"):
        decode_jpeg(encode_jpeg(_picture(32, 32)), 3)


def test_the_header_size_is_exact_for_baseline_and_progressive_jpegs() -> None:
    from PIL import Image

    for width, height in [(640, 480), (637, 480), (1, 1), (1920, 1080)]:
        assert jpeg_size(encode_jpeg(_picture(width, height))) == (width, height)
    buffer = io.BytesIO()  # progressive (SOF2), with an EXIF segment before the frame header
    Image.fromarray(_picture(130, 100)).save(
        buffer, "JPEG", progressive=True, exif=b"Exif\x00\x00" + b"x" * 64
    )
    assert jpeg_size(buffer.getvalue()) == (130, 100)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "not a JPEG"),
        (b"\x89PNG\r\n\x1a\n", "not a JPEG"),
        (b"\xff\xd8\xff\xe0\x00\x10JFIF", "no JPEG frame header"),
        (b"\xff\xd8garbage", "no JPEG marker at byte 2"),
    ],
)
def test_a_header_without_a_frame_is_a_decode_error(data: bytes, message: str) -> None:
    with pytest.raises(ImageDecodeError, match=message):
        jpeg_size(data)


def test_the_largest_scale_keeps_the_short_side() -> None:
    assert largest_scale(640, 480, 112) == 4  # 160x120
    assert largest_scale(320, 240, 112) == 2  # 160x120 again: the gate costs the same
    assert largest_scale(640, 480, 224) == 2  # SigLIP-224: 320x240
    assert largest_scale(1920, 1080, 112) == 8
    assert largest_scale(160, 120, 112) == 1
    assert largest_scale(96, 72, 112) == 1  # smaller than wanted: decoded whole
