"""Where the goal's door is, from real pixels: the simulator's rendering, the shipped perception
(trained segmenter, rapidocr), the executor's side walls and the matcher's door model."""

from __future__ import annotations

import pytest

sim_world = pytest.importorskip("iros.camera.sim.world")
sim_building = pytest.importorskip("iros.camera.sim.building")

from iros.executor.safety import openings_ahead, side_walls  # noqa: E402
from iros.perception.pipeline import Perception  # noqa: E402
from iros.shared.config import load_config  # noqa: E402
from iros.shared.config.executor import ExecutorSettings  # noqa: E402
from iros.shared.doors import door_geometry, door_offset_m  # noqa: E402

pytestmark = pytest.mark.integration


def test_the_side_wall_places_the_goals_door_where_the_plates_size_did_not(cores) -> None:  # type: ignore[no-untyped-def]
    """residential seed 1, room 510 on the left wall east of the last turn. Driving up to it
    (x = 1.4 .. 3.4, the door at x = 3.71), the door placed by the plate's bearing and the
    left wall's range is within 0.15 m at every key frame that reads the plate; by the OCR
    box's height it was up to 0.6 m short at 2.3 m (measured: the robot arrived 2.3 m before
    the door, with plans on)."""
    config = load_config("configs/offline.yaml")
    building = sim_building.make_building("residential", 1)
    door_x = building.rooms["510"].door[0]
    world = sim_world.SimWorld(building, pose=building.start_pose, rig=sim_world.CameraRig.default(
        640, 480, config.camera.hfov_deg, config.camera.side_yaw_deg, config.camera.camera_height_m
    ), noise_seed=1)  # fmt: skip
    geometry = door_geometry(config.matcher)
    assert geometry is not None
    by_wall, by_size = [], []
    for k, x in enumerate((1.4, 2.4, 3.4)):
        perception = Perception(
            cores.perception.encoder, cores.perception.segmenter, cores.perception.ocr, config.perception,
            cores.perception.clock, names=cores.perception.names,
        )  # fmt: skip
        world.teleport(sim_world.Pose(x, 10.8, 0.0))
        ranges = world.ranges(float(k)).ranges_m
        walls = side_walls(ranges, ExecutorSettings(), openings_ahead(ranges, ExecutorSettings()) or [])
        frames = sim_world.frame_set_from_views(world.render(None), k, float(k), config.camera.jpeg_quality)
        plates = [
            t for t in perception.process(frames, "510").scene.texts if t.text == "510" and t.camera == "left"
        ]
        assert plates, f"plate 510 unread at x = {x}"
        truth = door_x - x
        by_wall.append(door_offset_m(plates[0], geometry, walls.get("left")) - truth)
        by_size.append(door_offset_m(plates[0], geometry) - truth)
    assert max(abs(e) for e in by_wall) < 0.15, by_wall
    assert max(abs(e) for e in by_size) > 0.3, by_size  # what the size alone gave
