"""Drawn arrows beside sign lines, read as directions (iros.perception.arrows)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from iros.perception import arrows
from iros.perception.ocr import TextDetection


def _glyph(draw: str, size: int = 30, thickness: int = 3) -> np.ndarray:
    """A binary blob: a drawn arrow ('up', 'down', 'left', 'right') or a letter, cropped."""
    img = np.zeros((size * 2, size * 2), np.uint8)
    c, r = size, int(size * 0.45)
    ends = {"up": ((c, c + r), (c, c - r)), "down": ((c, c - r), (c, c + r)),
            "left": ((c + r, c), (c - r, c)), "right": ((c - r, c), (c + r, c))}  # fmt: skip
    if draw in ends:
        a, b = ends[draw]
        cv2.arrowedLine(img, a, b, 255, thickness, cv2.LINE_AA, tipLength=0.5)
    else:
        cv2.putText(img, draw, (size // 2, c + r), cv2.FONT_HERSHEY_SIMPLEX, size / 30.0, 255, thickness)
    ys, xs = np.nonzero(img > 127)
    return img[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1] > 127


@pytest.mark.parametrize(
    ("draw", "way"), [("up", "forward"), ("down", "forward"), ("left", "left"), ("right", "right")]
)
@pytest.mark.parametrize("size", [14, 22, 40])
def test_a_drawn_arrow_is_read_as_its_direction(draw: str, way: str, size: int) -> None:
    assert arrows.arrow_direction(_glyph(draw, size, max(2, size // 9))) == way


@pytest.mark.parametrize("letter", list("0123456789ATLVXY7<>-^"))
def test_letters_and_ascii_marks_are_no_drawn_arrow(letter: str) -> None:
    """'1' and '7' are one-sided, 'T' is widest at its tip, '0' has a hole, '<' is widest at its
    open end: none is taken for an arrow (ASCII arrows are OCR's to read)."""
    assert arrows.arrow_direction(_glyph(letter, 28, 3)) is None


def _board(lines: list[tuple[str, str]], width: int = 420, row: int = 60) -> np.ndarray:
    """A sign board as the simulator draws one: text, '<-'/'->' in ASCII, ahead as a drawn arrow."""
    from iros.camera.sim.textures import _text_panel

    view = np.zeros((row * len(lines), width, 3), np.uint8)
    _text_panel(view, [t for t, _ in lines], [a for _, a in lines], (235, 235, 225), (20, 40, 90))
    canvas = np.full((view.shape[0] + 80, width + 80, 3), 200, np.uint8)
    canvas[40:-40, 40:-40] = view
    return canvas


def _detection(image: np.ndarray, text: str, row: int, rows: int) -> TextDetection:
    """The detection OCR gives of the board's line ``row``: its text's ink only, no arrow."""
    h, w = image.shape[:2]
    top, bottom = 40 + row * (h - 80) // rows, 40 + (row + 1) * (h - 80) // rows
    ink = np.flatnonzero((image[top + 4 : bottom - 4, 44 : w - 44].min(axis=2) < 128).any(axis=0)) + 44
    gaps = np.flatnonzero(np.diff(ink) > 12)  # the text ends where a wide gap (before an arrow) begins
    x1 = ink[gaps[0]] if gaps.size else ink[-1]
    return TextDetection(text, ((ink[0] - 2) / w, (top + 6) / h, (x1 + 2) / w, (bottom - 6) / h), 0.9)


def test_the_line_with_a_drawn_up_arrow_gains_it_and_the_others_do_not() -> None:
    board = _board([("305-327", "left"), ("301-304", "ahead"), ("Exit", "right")])
    found = arrows.with_drawn_arrows(
        board, [_detection(board, "305-327", 0, 3), _detection(board, "301-304", 1, 3)]
    )
    assert [d.text for d in found] == ["305-327", "301-304 ↑"]


def test_door_plates_and_lines_with_an_arrow_are_left_as_read() -> None:
    board = _board([("302", "ahead")])  # a lone number never becomes a sign, whatever is beside it
    read = [_detection(board, "302", 0, 1), TextDetection("301-304 <-", (0.1, 0.1, 0.5, 0.3), 0.9)]
    assert arrows.with_drawn_arrows(board, read) == read


def test_real_ocr_reads_a_side_boards_ahead_line_with_its_drawn_arrow() -> None:
    """textureless_a seed 10: the board before the first junction says '202-228 <-' and '206-226'
    with a drawn up-arrow; OCR reads the second line as '20-226 1' or '206-226'. Over the
    approach, the arrow reader gives that line its arrow, and never a wrong one."""
    pytest.importorskip("rapidocr_onnxruntime")
    pytest.importorskip("iros.camera.sim.world")
    from iros.camera.sim.building import make_building
    from iros.camera.sim.world import CameraRig, Pose, SimWorld
    from iros.perception.ocr import RapidOcrReader
    from iros.perception.rectify import reread_slanted
    from iros.shared import text as grammar
    from iros.shared.config.perception import PerceptionSettings

    settings = PerceptionSettings()
    reader = RapidOcrReader(settings.ocr_min_confidence, settings.rapidocr_models)
    building = make_building("textureless_a", 10)
    world = SimWorld(building, building.start_pose, CameraRig.default(640, 480), noise_seed=10)
    ahead = wrong = 0
    for x in np.arange(-5.0, -2.99, 0.5):
        world.teleport(Pose(float(x), 0.0, 0.0))
        for view in world.render(("front", "right")).values():
            (plain,) = reader.read([view.rgb])
            for d in arrows.with_drawn_arrows(view.rgb, reread_slanted(view.rgb, plain, reader)):
                reading = grammar.read(d.text)
                if not reading.ranges or reading.ranges[0].high.number != 226:
                    continue
                ahead += reading.arrow == "forward"
                wrong += reading.arrow not in (None, "forward")
    assert ahead >= 2
    assert wrong == 0
