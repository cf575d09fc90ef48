"""Procedural buildings and building files: deterministic, connected, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from iros.camera.sim.building import (
    PRESETS,
    BuildingError,
    UnknownRoomError,
    load_building,
    make_building,
)
from iros.camera.sim.graph import UnreachableGoalError
from iros.camera.sim.truth import label
from iros.camera.sim.world import CameraRig, SimWorld

pytestmark = pytest.mark.unit


def test_presets_include_the_papers_environments() -> None:
    for name in ("tiny", "glass", "textureless_a", "textureless_b", "office", "residential"):
        assert name in PRESETS


@pytest.mark.parametrize("preset", ["office", "glass"])
def test_same_seed_same_building_and_pixels(preset: str) -> None:
    a = make_building(preset, 3)
    b = make_building(preset, 3)
    assert a.to_dict() == b.to_dict()
    rig = CameraRig.default(96, 72)
    va = SimWorld(a, rig=rig).render()
    vb = SimWorld(b, rig=rig).render()
    for name in ("left", "front", "right"):
        assert np.array_equal(va[name].rgb, vb[name].rgb)
        assert np.array_equal(va[name].labels, vb[name].labels)


def test_different_seeds_give_different_floors() -> None:
    specs = {
        json.dumps(make_building("textureless_a", s).to_dict()["nodes"], sort_keys=True) for s in range(4)
    }
    assert len(specs) > 1


@pytest.mark.parametrize("preset", PRESETS)
def test_every_preset_routes_from_start_to_three_goals(preset: str) -> None:
    building = make_building(preset)
    assert "306" in building.rooms or preset != "tiny"
    reachable = []
    for room in building.rooms:
        truth = label(building, building.start_pose, room)
        assert truth.distance_to_goal >= 0.0
        assert truth.route[0] == (building.start_pose.x, building.start_pose.y)
        reachable.append(room)
    assert len(reachable) >= 3
    # lattice presets have junctions: some routes must bend
    if preset != "tiny":
        bends = [r for r in reachable if len(label(building, building.start_pose, r).route) > 3]
        assert bends


def test_glass_preset_has_glass_walls_and_office_has_posters() -> None:
    assert make_building("glass").walls.glass.any()
    assert sum(d.kind == "poster" for d in make_building("office").decals) >= 10


def test_hand_written_building_file_round_trips(tmp_path: Path) -> None:
    tiny = make_building("tiny")
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(tiny.to_dict()))
    loaded = load_building(path)
    assert sorted(loaded.rooms) == sorted(tiny.rooms)
    assert loaded.rooms["306"].door == tiny.rooms["306"].door
    json_path = tmp_path / "tiny.json"
    json_path.write_text(json.dumps(tiny.to_dict()))
    assert sorted(load_building(json_path).rooms) == sorted(tiny.rooms)


def _write(tmp_path: Path, doc: object, name: str = "b.yaml") -> Path:
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


MINIMAL = {
    "nodes": {"A": [0, 0], "B": [10, 0]},
    "corridors": [["A", "B"]],
    "rooms": [{"label": "101", "corridor": ["A", "B"], "at": 5.0, "side": "left"}],
    "start": {"node": "A", "towards": "B"},
}


def test_malformed_building_files_name_the_problem(tmp_path: Path) -> None:
    with pytest.raises(BuildingError, match="not valid YAML"):
        load_building(_write(tmp_path, "nodes: [unclosed"))
    with pytest.raises(BuildingError, match="diagonal"):
        load_building(_write(tmp_path, {**MINIMAL, "nodes": {"A": [0, 0], "B": [10, 3]}}))
    with pytest.raises(BuildingError, match="unknown node 'C'"):
        load_building(_write(tmp_path, {**MINIMAL, "corridors": [["A", "C"]]}))
    with pytest.raises(BuildingError, match=r"rooms\[0\] at=12 m is past"):
        bad_room = [{"label": "101", "corridor": ["A", "B"], "at": 12.0, "side": "left"}]
        load_building(_write(tmp_path, {**MINIMAL, "rooms": bad_room}))
    with pytest.raises(BuildingError, match="cannot read"):
        load_building(tmp_path / "missing.yaml")
    with pytest.raises(BuildingError, match="top level must be a mapping"):
        load_building(_write(tmp_path, "- just\n- a list\n"))
    with pytest.raises(BuildingError, match="does not fit on a wall"):
        # a door in the mouth of a side corridor
        tee = {
            **MINIMAL,
            "nodes": {"A": [0, 0], "B": [10, 0], "C": [10, 8]},
            "corridors": [["A", "B"], ["B", "C"]],
        }
        tee["rooms"] = [{"label": "101", "corridor": ["A", "B"], "at": 10.0, "side": "left"}]
        load_building(_write(tmp_path, tee))


def test_unknown_room_lists_the_rooms() -> None:
    with pytest.raises(UnknownRoomError, match=r"room '999' is not in building 'tiny'; rooms: 301, 302"):
        label(make_building("tiny"), make_building("tiny").start_pose, "999")


def test_unreachable_goal_is_an_error(tmp_path: Path) -> None:
    doc = {
        "nodes": {"A": [0, 0], "B": [10, 0], "C": [0, 20], "D": [10, 20]},
        "corridors": [["A", "B"], ["C", "D"]],
        "rooms": [{"label": "201", "corridor": ["C", "D"], "at": 5.0, "side": "left"}],
        "start": {"node": "A", "towards": "B"},
    }
    building = load_building(_write(tmp_path, doc))
    with pytest.raises(UnreachableGoalError, match="no corridor connects"):
        label(building, building.start_pose, "201")


def test_unknown_preset_is_an_error() -> None:
    with pytest.raises(BuildingError, match="unknown building preset 'castle'; presets: tiny"):
        make_building("castle")


def test_the_example_building_file_loads_and_routes() -> None:
    path = Path(__file__).parents[2] / "services" / "camera" / "examples" / "two_junctions.yaml"
    building = load_building(path)
    assert building.graph.degree("X") == 4 and building.graph.degree("T") == 3
    assert building.walls.glass.any()
    truth = label(building, building.start_pose, "A307")
    assert [tuple(round(c) for c in p) for p in truth.route[2:-1]] == [(12, 0), (12, 12)]
    assert sum(d.kind == "sign" for d in building.decals) >= 5  # approaches to T and X, plus EXIT
