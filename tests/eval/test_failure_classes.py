"""One closed-loop episode per navigation failure class, on the floors in
services/camera/examples/ (each file's header says which class it exercises).

The robot must arrive at the goal's door (stop within 1 m of it along the corridor), by a
route no longer than twice the shortest, without a collision, walking no corridor more than
twice. These floors are tests, not
the measure: the measure is `iros eval` on floors the rules were not written against.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from iros.camera.sim.building import load_building
from iros.eval.episode import EpisodeSpec, run_episode
from iros.eval.settings import VARIANTS, EvalSettings

pytestmark = [pytest.mark.integration, pytest.mark.slow]

EXAMPLES = Path(__file__).resolve().parents[2] / "services" / "camera" / "examples"
# Short waits (same decisions); the shipped cameras (configs/offline.yaml: 640x480).
SETTINGS = EvalSettings(system_two_s=(2.0, 2.0), table_s=(2.0, 2.0), width=640, height=480)

CASES = [
    ("late_sign_t", "205"),  # (1) the junction's sign is out of view when the branches open
    ("signless_crossing", "122"),  # (2) no signs: the first plate of each arm
    ("dead_end_behind", "301"),  # (3) a dead end ahead, the goal behind: turn round early
    ("long_corridor_plate", "410"),  # (4) the plate beside the door: stop at the door
    ("decoy_text", "304"),  # other rooms' numbers on plates, posters and a sign
    # (1) two lines span the goal; the narrower one's arrow is drawn, OCR drops it
    # (before perception.read_drawn_arrows: 47.4 m for 16.5 m, a corridor walked 4 times)
    ("overlapping_ranges", "108"),
    # (3) the arm a board sent the robot into numbers each side on its own: no turning back on
    # one side's plates (before the trip memory's entered-by note: 45.2 m for 17.0 m, 3 walks)
    ("sides_numbered_apart", "102"),
]


@pytest.mark.timeout(900)  # an episode is a minute or two of CPU; more on a loaded machine
@pytest.mark.parametrize(
    ("floor", "room"), CASES, ids=[c.values[0] if hasattr(c, "values") else c[0] for c in CASES]
)
def test_arrives_at_the_door(cores, floor: str, room: str) -> None:  # type: ignore[no-untyped-def]
    path = EXAMPLES / f"{floor}.yaml"
    record = run_episode(
        EpisodeSpec(str(path), room, 0, VARIANTS["iros"]), cores, SETTINGS, load_building(path)
    )
    summary = (
        f"{floor}:{room} {record.end_reason}, {record.distance_m:.1f} m for {record.route_length_m:.1f} m, "
        f"corridor {record.corridor_most_walked} walked {record.corridor_walks_max}x"
    )
    assert record.arrived and record.final_distance_to_goal_m is not None, summary
    assert record.final_distance_to_goal_m <= 1.0, summary
    assert record.distance_m <= 2.0 * record.route_length_m + 2.0, summary
    assert record.collisions == 0, summary
    # issue 16: never the same corridor more than twice (a dead end and back is two walks)
    assert record.corridor_walks_max is not None and record.corridor_walks_max <= 2, summary
