"""Small frame sets for the matcher tests."""

from __future__ import annotations

import numpy as np

from iros.shared.images import camera_image
from iros.shared.messages import FrameSet


def frame_set(seq: int, width: int = 32, height: int = 24) -> FrameSet:
    rng = np.random.default_rng(seq)
    cams = [
        camera_image(name, rng.integers(0, 255, (height, width, 3), dtype=np.uint8), yaw_deg=yaw)
        for name, yaw in (("left", 60.0), ("front", 0.0), ("right", -60.0))
    ]
    return FrameSet(seq=seq, stamp=1000.0 + seq, source="test", cameras=cams)
