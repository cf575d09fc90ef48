"""The two matcher fixes the fault tests exposed, on the pure trip machine.

- a restarted camera counts frames from 0 again: its scenes were all rejected as stale,
  so the trip never resumed after a camera restart;
- a restarted matcher forgot its goal and table: ``Trip.restore`` resumes a saved trip.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from iros.matcher.embedding import CachedEmbedder, load_text_embedder
from iros.matcher.trip import Phase, PublishDecision, RequestTable, Trip
from iros.shared.config import MatcherSettings
from iros.shared.messages import Goal
from tests.matcher.scenes import FORWARD, TURNS, corridor

pytestmark = pytest.mark.unit
GOAL = Goal(id="g-1", text="go to room 306", destination_text="306")


@pytest.fixture(scope="module")
def minilm() -> Iterator[CachedEmbedder]:
    import torch

    torch.set_num_threads(1)
    yield CachedEmbedder(load_text_embedder(MatcherSettings().text_model))


def _final(effects: list) -> list:
    return [e.decision for e in effects if isinstance(e, PublishDecision) and e.final]


def test_scenes_of_a_restarted_camera_are_decided_not_rejected_as_stale(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    (request,) = trip.on_goal(GOAL, now=0.0)
    assert isinstance(request, RequestTable)
    trip.on_table_reply(request.request.request_id, TURNS, None, now=1.0)
    assert _final(trip.on_scene(corridor(seq=270)))
    # Reordered (older stamp) is still stale; numbering from 0 again with time going on is a restart.
    assert trip.on_scene(corridor(seq=269))[0].reason == "stale_scene"
    restarted = corridor(seq=0).model_copy(update={"stamp": corridor(seq=270).stamp + 30.0})
    (decision,) = _final(trip.on_scene(restarted))
    assert decision.seq == 0 and decision.action == FORWARD
    assert _final(trip.on_scene(corridor(seq=1).model_copy(update={"stamp": restarted.stamp + 0.2})))


def test_a_restored_trip_matches_at_once_without_asking_for_a_table(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    assert trip.restore(GOAL, TURNS, now=0.0) == []  # no table request
    assert trip.phase is Phase.MATCHING and trip.goal == GOAL and trip.table == TURNS
    (decision,) = _final(trip.on_scene(corridor(seq=3)))
    assert decision.action == FORWARD and decision.source == "system1"


def test_a_restored_trip_without_its_table_asks_for_one(minilm: CachedEmbedder) -> None:
    trip = Trip(MatcherSettings(), minilm)
    (request,) = trip.restore(GOAL, None, now=0.0)
    assert isinstance(request, RequestTable) and request.request.goal == GOAL
    assert trip.phase is Phase.AWAITING_TABLE
    other = TURNS.model_copy(update={"goal_id": "another"})
    (request,) = Trip(MatcherSettings(), minilm).restore(GOAL, other, now=0.0)  # a table of another trip
    assert isinstance(request, RequestTable)
