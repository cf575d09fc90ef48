"""Real OCR on simulator-rendered junction signs: text and arrows read as directions, per model set."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rapidocr_onnxruntime")
pytest.importorskip("iros.camera.sim.world")
pytest.importorskip("iros.reasoner.rules")

from iros.camera.sim.building import build
from iros.camera.sim.spec import BuildingSpec
from iros.camera.sim.world import CameraRig, CameraSpec, Pose, SimWorld
from iros.perception.ocr import (
    RAPIDOCR_MODELS,
    RapidOcrReader,
    rapidocr_model_kwargs,
    read_in_regions,
    text_regions,
)
from iros.reasoner.rules import parse_sign
from iros.shared.config.perception import PerceptionSettings
from iros.shared.messages import OcrText
from iros.shared.models import ModelNotFound

pytestmark = pytest.mark.unit


def _sign_view(
    kind: str, distance: float, width: int = 640, height: int = 480, camera: str = "front", yaw: float = 0.0
):
    """One camera of the robot ``distance`` m before the junction sign of a 30 m corridor."""
    nodes = {"S": [0, 0], "J": [30, 0], "N": [30, 10]}
    far = {"side": ("E", [40, 0]), "facing": ("D", [30, -10])}[kind]
    nodes[far[0]] = far[1]
    spec = BuildingSpec.model_validate(
        {
            "name": f"sign_{kind}",
            "nodes": nodes,
            "corridors": [["S", "J"], ["J", "N"], ["J", far[0]]],
            "rooms": [
                {"label": "A303", "corridor": ["J", "N"], "at": 4.0, "side": "left"},
                {"label": "A304", "corridor": ["J", "N"], "at": 7.0, "side": "right"},
                {"label": "A301", "corridor": ["J", far[0]], "at": 4.0, "side": "left"},
                {"label": "A302", "corridor": ["J", far[0]], "at": 7.0, "side": "right"},
            ],
            "start": {"node": "S", "towards": "J"},
        }
    )
    building = build(spec, seed=0)
    (sign,) = [d for d in building.decals if d.kind == "sign" and d.lines == ("A303-A304", "A301-A302")]
    rig = CameraRig((CameraSpec(camera, yaw, 90.0, width, height),))  # type: ignore[arg-type]
    world = SimWorld(building, building.start_pose, rig)
    world.teleport(Pose(sign.x - distance, 0.0, 0.0))
    return world.render()[camera], sign


def _directions(reader: RapidOcrReader, view) -> set[tuple[int, int, str]]:
    (found,) = read_in_regions(reader, [view.rgb], [text_regions(view.labels)])
    out = set()
    for d in found:
        sign = parse_sign(OcrText(text=d.text, camera=view.camera.name, box=d.box, confidence=d.confidence))
        if sign is not None:
            out.add((sign.low.number, sign.high.number, sign.direction))
    return out


@pytest.fixture(scope="module")
def default_reader() -> RapidOcrReader:
    settings = PerceptionSettings()
    return RapidOcrReader(settings.ocr_min_confidence, settings.rapidocr_models)


def test_the_default_model_reads_a_facing_signs_rooms_and_arrows_at_five_metres(default_reader) -> None:
    # docs/ocr_read_distance.md: every model reads this sign to 6 m at 640x480, none at 7 m
    view, _ = _sign_view("facing", 5.0)
    assert {(303, 304, "left"), (301, 302, "right")} <= _directions(default_reader, view)
    far, _ = _sign_view("facing", 9.0)
    assert not {(303, 304, "left"), (301, 302, "right")} <= _directions(default_reader, far)


def test_a_drawn_up_arrow_glyph_reads_as_forward(default_reader) -> None:
    # the side sign's "A301-A302" line carries a drawn arrow (no ASCII): only the glyph says
    # "ahead"; the right camera (yawed -60 degrees) sees the right-hand wall's sign 3 m ahead
    view, sign = _sign_view("side", 3.0, 1280, 720, camera="right", yaw=-60.0)
    assert sign.arrows == ("left", "ahead")
    assert (301, 302, "forward") in _directions(default_reader, view)


@pytest.mark.parametrize("models", sorted(RAPIDOCR_MODELS))
def test_every_registry_model_set_loads_and_reads_a_near_sign(models: str) -> None:
    try:
        reader = RapidOcrReader(0.5, models)
    except ModelNotFound as exc:
        pytest.skip(str(exc))
    view, _ = _sign_view("facing", 3.0)
    assert {(303, 304, "left"), (301, 302, "right")} <= _directions(reader, view)


def test_an_unknown_model_set_is_a_one_line_error_naming_the_setting() -> None:
    with pytest.raises(ModelNotFound, match=r"perception.rapidocr_models 'ppocrv9'.*use one of default"):
        rapidocr_model_kwargs("ppocrv9")


def _shipped_reader(upright: bool):
    from iros.perception.loading import ocr_from_settings
    from iros.shared.config import load_config

    p = load_config(Path(__file__).resolve().parents[2] / "configs" / "offline.yaml", env={}).perception
    return ocr_from_settings(p.model_copy(update={"ocr_upright_text": upright}))


def test_a_slanted_board_line_is_read_upright_not_turned_over() -> None:
    # The demo's board (tiny, seed 0) on the right-hand wall, seen by the right camera 2.2-2.7 m
    # before it: rapidocr's text-direction classifier turned the '304-306 <-' line by 180
    # degrees ('-290E-08'), the robot read only '305-307 ↑' and went straight on past room 306's
    # branch (route ratio 1.8 in two of five demo runs). The shipped reader keeps text upright.
    from iros.camera.sim.building import make_building
    from iros.shared import text as grammar

    building = make_building("tiny", 0)
    (board,) = [d for d in building.decals if d.kind == "sign" and d.lines == ("304-306", "305-307")]
    world = SimWorld(building, building.start_pose, CameraRig.default(640, 480), noise_seed=0)
    upright, turned = _shipped_reader(True), _shipped_reader(False)

    def reads_left(reader, rgb) -> bool:
        (found,) = reader.read([rgb])
        for d in found:
            r = grammar.read(d.text)
            if r.ranges and (r.ranges[0].low.number, r.ranges[0].high.number) == (304, 306):
                return r.arrow == "left"
        return False

    views = []
    for d in (3.0, 2.75, 2.5, 2.25, 2.0):
        world.teleport(Pose(board.x - d, 0.0, 0.0))
        views.append(world.render(("front", "right"))["right"].rgb)
    read = [reads_left(upright, rgb) for rgb in views]
    assert sum(read) >= 4, read
    # what the classifier did to the line, on the same images
    assert sum(reads_left(turned, rgb) for rgb in views) <= sum(read) - 3
