"""Signs seen at a slant read again level (iros.perception.rectify): the warp levels the line,
and on the simulator's side sign seen by the passing right camera, real OCR reads more of the
sign's lines with their arrows, and no arrow it did not read right before."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from iros.perception import rectify
from iros.perception.ocr import TextDetection

pytestmark = pytest.mark.unit


def test_the_warp_levels_a_leaning_line_and_keeps_its_board_around_it() -> None:
    # a line leaning 20 degrees, 100 px long and 20 px high
    a = np.radians(20.0)
    u, v = np.array([np.cos(a), -np.sin(a)]), np.array([np.sin(a), np.cos(a)])
    tl = np.array([100.0, 200.0])
    quad = np.array([tl, tl + 100 * u, tl + 100 * u + 20 * v, tl + 20 * v])
    assert rectify.slant_deg(quad) == pytest.approx(20.0, abs=0.01)
    hood = rectify.neighbourhood(quad)
    assert hood is not None
    level = cv2.perspectiveTransform(quad.reshape(-1, 1, 2).astype(np.float32), hood.warp).reshape(-1, 2)
    assert level[0, 1] == pytest.approx(level[1, 1], abs=1e-3)  # the top edge is level
    assert level[2, 1] - level[1, 1] == pytest.approx(rectify.LINE_PX, abs=1e-3)
    # the neighbourhood holds the line with room for the lines above and below and the arrow after it
    w, h = hood.size
    assert 0 < level[0, 0] < level[1, 0] < w and 0 < level[0, 1] < level[3, 1] < h
    assert w - level[1, 0] > level[0, 0]  # more room after the line (arrows) than before it


def test_level_lines_and_door_plates_are_not_read_again() -> None:
    level = TextDetection(
        "304-306", (0.1, 0.1, 0.3, 0.15), 0.9, ((0.1, 0.1), (0.3, 0.1), (0.3, 0.15), (0.1, 0.15))
    )
    leaning = TextDetection(
        "304-306", (0.1, 0.1, 0.3, 0.2), 0.9, ((0.1, 0.2), (0.3, 0.1), (0.31, 0.13), (0.11, 0.23))
    )
    read = TextDetection("304-306 <-", leaning.box, 0.9, leaning.quad)
    words = TextDetection("WELCOME", leaning.box, 0.9, leaning.quad)
    plate = TextDetection("303", leaning.box, 0.9, leaning.quad)  # a leaning door plate

    class NoReader:
        name = "none"

        def read(self, images):  # pragma: no cover - must not be called
            raise AssertionError("read again")

    image = np.zeros((480, 640, 3), np.uint8)
    assert rectify.reread_slanted(image, [level, read, words, plate], NoReader()) == [
        level,
        read,
        words,
        plate,
    ]
    with pytest.raises(AssertionError, match="read again"):
        rectify.reread_slanted(image, [leaning], NoReader())


def test_real_ocr_reads_more_of_a_side_signs_arrows_when_the_sign_is_levelled() -> None:
    """The tiny building's junction sign ('304-306 <-', '305-307' and a drawn up-arrow) hangs
    on the right-hand wall before the junction: the front camera sees it at a slant from
    afar, the right camera as the robot passes. Over the approach, real OCR reads '304-306'
    with its arrow in more frames when the sign is levelled, and never a wrong arrow."""
    pytest.importorskip("rapidocr_onnxruntime")
    pytest.importorskip("iros.camera.sim.world")
    from iros.camera.sim.building import make_building
    from iros.camera.sim.world import CameraRig, Pose, SimWorld
    from iros.perception.ocr import RapidOcrReader
    from iros.reasoner.rules import parse_sign
    from iros.shared.config import load_config
    from iros.shared.messages import OcrText

    # the shipped reader (PP-OCRv6-tiny, text kept upright): 7 frames plain, 9 levelled; the
    # wheel's PP-OCRv4 reads 7 either way once text is kept upright
    config = Path(__file__).resolve().parents[2] / "configs" / "offline.yaml"
    settings = load_config(config, env={}).perception
    reader = RapidOcrReader(
        settings.ocr_min_confidence, settings.rapidocr_models, upright=settings.ocr_upright_text
    )
    building = make_building("tiny", 0)
    world = SimWorld(building, building.start_pose, CameraRig.default(640, 480), noise_seed=0)

    def reads(detections: list[TextDetection], camera: str) -> tuple[bool, int]:
        found, wrong = False, 0
        for d in detections:
            sign = parse_sign(OcrText(text=d.text, camera=camera, box=d.box, confidence=d.confidence))
            if sign is not None and (sign.low.number, sign.high.number) == (304, 306):
                found |= sign.direction == "left"
                wrong += sign.direction != "left"
        return found, wrong

    plain_frames = level_frames = wrong = 0
    for x in np.arange(8.5, 12.01, 0.5):
        for y in (-0.3, 0.3):
            world.teleport(Pose(float(x), y, 0.0))
            views = world.render(("front", "right"))
            for camera, view in views.items():
                (plain,) = reader.read([view.rgb])
                a, wa = reads(plain, camera)
                b, wb = reads(rectify.reread_slanted(view.rgb, plain, reader), camera)
                plain_frames, level_frames, wrong = plain_frames + a, level_frames + b, wrong + wa + wb
    assert level_frames > plain_frames, (plain_frames, level_frames)
    assert wrong == 0
