"""One episode: the services' pure cores in one process, in lockstep with the simulator.

The same classes the services wrap — :class:`~iros.perception.pipeline.Perception`,
:class:`~iros.matcher.trip.Trip`, the reasoner backend and
:class:`~iros.executor.core.ExecutorCore` — are driven on simulated time:

- the control loop steps the executor at ``executor.control_hz``; the camera ticks at
  ``camera_hz`` and the executor analyses the newest front image at its own rate;
- perception takes the newest frame set whenever it is free; its output (scene, decision)
  reaches the matcher and executor after the System One latency;
- System Two is one server: a table or think request waits for it, then takes the System
  Two latency; meanwhile the robot does what the executor does on a turnover (stops);
- the VLM-only baselines send the newest frame set to System Two whenever it is free; as
  the paper's baseline robot, it keeps executing the last action between inferences (the
  executor's safety stops still apply: obstacle, deadman, liveliness); the stop-and-wait
  variant (``vlm_only_stop``) holds for every answer instead. Frame sets System Two cannot
  take go nowhere, so they are not described: perception's heartbeat still reaches the
  executor at System One's rate, and each such frame is recorded with the action in force;
- everything is seeded, so an episode is a pure function of its inputs.

While the robot stands still the simulator's last rendering is reused (the view is the
same; only the sensor noise pattern would change), and a frame that perception already
found to be no key frame is not processed again until perception's refresh interval is
due (``perception.kfc_max_interval_s``); the executor's analysis (5 Hz) renders only the
front camera, and the side cameras of that pose are rendered, as the same noise frame, only
when perception takes the frame set (a VLM-only run perceives once per System Two answer, so
two thirds of its rendering went to images nobody looked at). All three only save time: the
episode is the same, image for image.
"""

from __future__ import annotations

import heapq
import itertools
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from iros.camera.sim.building import Building
from iros.camera.sim.geometry import Pose
from iros.camera.sim.truth import Label, PoseOutsideError, label
from iros.camera.sim.world import CameraRig, SimWorld, View, frame_set_from_views
from iros.eval.corridors import building_segments, corridor_walks, most_walked
from iros.eval.records import DecisionRecord, EpisodeRecord, FrameRecord
from iros.eval.settings import EvalSettings, LatencyModel, Variant
from iros.executor.controller import FrontObservation
from iros.executor.core import ExecutorCore, pinhole
from iros.matcher.embedding import TextEmbedder
from iros.matcher.trip import (
    TURN_STATES,
    Effect,
    PublishDecision,
    Rejected,
    RequestTable,
    SendThink,
    Trip,
    answer_for_held,
)
from iros.perception.pipeline import Perception, Result
from iros.perception.segmentation import Segmenter, SimLabelSegmenter
from iros.reasoner.backends import Backend, RuleBackend
from iros.shared.config import Config
from iros.shared.messages import (
    Action,
    ActionKind,
    CameraName,
    Decision,
    FrameSet,
    Goal,
    Pose2D,
    SceneDescription,
    ThinkRequest,
)

HOLD = Action(kind=ActionKind.HOLD)
CameraViews = dict[CameraName, View]


@dataclass
class Cores:
    """What a worker loads once and every episode reuses (models are the expensive part)."""

    config: Config
    perception: Perception  # its backends; each episode builds its own Perception around them
    embedder: TextEmbedder
    backend: Backend
    oracle: Segmenter = field(default_factory=SimLabelSegmenter)

    def segmenter_for(self, variant: Variant) -> Segmenter:
        """The config's segmenter, or the simulator's label images for the oracle variant
        (``Variant.segmentation = "sim_labels"``; no other variant ever gets them)."""
        return self.oracle if variant.segmentation == "sim_labels" else self.perception.segmenter


@dataclass(frozen=True)
class EpisodeSpec:
    preset: str
    goal: str
    seed: int
    variant: Variant


def stable_seed(*parts: object) -> int:
    """A seed from the episode's identity, the same in every process (``hash`` of a str is
    randomised per interpreter)."""
    return zlib.crc32("|".join(str(p) for p in parts).encode())


def strip_augmentation(request: ThinkRequest, backend: Backend) -> ThinkRequest:
    """A think without System One's sentences (the ablation of the paper's augmentation).

    The VLM backend honours ``augment`` itself (it leaves the sentences out of the prompt and
    still sees the image). The rule backend reads only text, so here it keeps what a VLM
    reads off the image by itself — the signs and plates OCR found — and loses the
    segmentation's spatial facts, the part that is augmentation.
    """
    request = request.model_copy(update={"augment": False})
    if isinstance(backend, RuleBackend):
        scene = request.scene.model_copy(update={"spatial": []})
        request = request.model_copy(update={"scene": scene})
    return request


def offer_front(
    core: ExecutorCore, seq: int, rgb: Any, camera: Any, now: float, cache: tuple[Any, Any] | None
) -> tuple[Any, Any]:
    """``core.offer_front_rgb``, without analysing the very same image twice.

    A robot standing still (a turnover) shows the executor the identical rendering for
    seconds; its VP candidates are the same, so they are handed over again as the core
    itself would have computed them. Returns the cache: (image, observation).
    """
    if cache is not None and cache[0] is rgb:
        core._front = FrontObservation(seq, cache[1].candidates)
        core._frame_seq = seq
        core._last_analysis = now
        core.frames_analysed += 1
        return cache
    core.offer_front_rgb(seq, rgb, camera, now)
    assert core._front is not None
    return (rgb, core._front)


class _VlmOnlyTrip:
    """The VLM-only baselines' matcher: every scene goes to System Two (no table, no System
    One matching, no arrival check); one request in flight and the newest scene waiting, as
    the Trip does. ``hold``: publish the Trip's Hold-while-thinking turnover decision (the
    stop-and-wait variant); without it the executor keeps the last action."""

    def __init__(self, goal: Goal, drop_held: bool = True, hold: bool = True) -> None:
        self.goal = goal
        self.hold = hold
        self.drop_held = drop_held and hold  # a moving robot's pending scene is another place
        self.inflight: str | None = None
        self.pending: ThinkRequest | None = None
        self.count = 0
        self.last_final_seq = -1

    def on_scene(self, scene: SceneDescription, frames: FrameSet | None) -> list[Effect]:
        self.count += 1
        request = ThinkRequest(
            request_id=f"v{self.count}-{self.goal.id}"[:64], goal=self.goal, scene=scene, frames=frames
        )
        hold = Decision(
            seq=scene.seq,
            stamp=scene.stamp,
            action=HOLD,
            source="system1",
            reason="VLM-only: waiting for System Two",
            turnover=True,
            request_id=request.request_id,
        )
        effects: list[Effect] = [PublishDecision(hold, final=False)] if self.hold else []
        if self.inflight is None:
            self.inflight = request.request_id
            effects.append(SendThink(request))
        else:
            self.pending = request
        return effects

    def on_think_reply(self, request_id: str, decision: Decision | None) -> list[Effect]:
        if request_id != self.inflight:
            return [Rejected("stale_think_reply", request_id)]
        self.inflight = None
        effects: list[Effect] = []
        if decision is not None and decision.seq > self.last_final_seq:
            self.last_final_seq = decision.seq
            effects.append(PublishDecision(decision))
            if self.pending is not None and self.drop_held:
                # As the Trip (matcher.drop_held_turnovers): a scene seen while the robot held
                # for this reply is the same place, answered by it.
                held, self.pending = self.pending, None
                self.last_final_seq = held.scene.seq
                effects.append(PublishDecision(answer_for_held(decision, held.scene)))
        if self.pending is not None:
            request, self.pending = self.pending, None
            self.inflight = request.request_id
            effects.append(SendThink(request))
        return effects


def _label(building: Building, pose: Pose, goal: str) -> Label | None:
    try:
        return label(building, pose, goal)
    except PoseOutsideError:
        return None


def run_episode(
    spec: EpisodeSpec,
    cores: Cores,
    settings: EvalSettings,
    building: Building,
    *,
    wall_clock: Callable[[], float] = time.perf_counter,
) -> EpisodeRecord:
    variant = spec.variant
    config = cores.config
    started_wall = wall_clock()
    rig = CameraRig.default(
        settings.width,
        settings.height,
        config.camera.hfov_deg,
        config.camera.side_yaw_deg,
        config.camera.camera_height_m,
    )
    world = SimWorld(building, pose=building.start_pose, rig=rig, noise_seed=spec.seed)
    front = rig.camera("front")
    front_pinhole = pinhole(front.intrinsics(), front.width, front.height)
    p_update: dict[str, Any] = {"kfc_threshold": variant.kfc_threshold}
    if variant.segmentation is not None:
        p_update["segmentation"] = variant.segmentation
    p_settings = config.perception.model_copy(update=p_update)
    base = cores.perception
    segmenter = cores.segmenter_for(variant)
    perception = Perception(base.encoder, segmenter, base.ocr, p_settings, base.clock, names=base.names)
    executor = ExecutorCore(config.executor)
    alive = frozenset(config.executor.required_services)
    # Seeded by the building's name, not the path it was loaded from: the same floor file in
    # another checkout (CI's clone) must draw the same latencies and so be the same episode.
    latency = LatencyModel(settings, seed=stable_seed(building.name, spec.goal, spec.seed, variant.name))
    start_label = label(building, building.start_pose, spec.goal)
    route_length = start_label.distance_to_goal
    limit = settings.time_limit_s + settings.time_limit_s_per_m * route_length

    goal = Goal(id=f"{spec.preset}-{spec.goal}-{spec.seed}"[:64], text=f"go to room {spec.goal}")
    trip: Trip | None = None
    vlm_trip: _VlmOnlyTrip | None = None

    # event queue on simulated time: (time, order, kind, payload)
    events: list[tuple[float, int, str, Any]] = []
    order = itertools.count()

    def schedule(when: float, kind: str, payload: Any) -> None:
        heapq.heappush(events, (when, next(order), kind, payload))

    reasoner_free_at = 0.0
    vlm_calls = 0
    system_two_wait = 0.0
    frames_by_seq: dict[int, dict[str, Any]] = {}
    finals: dict[int, tuple[str, str]] = {}
    turnovers: set[int] = set()
    decisions: list[DecisionRecord] = []
    stage_ms: dict[str, list[float]] = {}
    think_started: dict[str, float] = {}  # request id -> capture time of its scene
    in_force: tuple[str, str] | None = None
    arrived = False
    end_reason = "time_limit"

    def send_to_system_two(now: float, effect: RequestTable | SendThink) -> None:
        nonlocal reasoner_free_at, vlm_calls, system_two_wait
        start = max(now, reasoner_free_at)
        t0 = wall_clock()
        if isinstance(effect, RequestTable):
            reply: Any = cores.backend.make_table(effect.request)
            took = latency.table(wall_clock() - t0)
            schedule(start + took, "table", (effect.request.request_id, reply))
        else:
            request = effect.request
            if not variant.augment:
                request = strip_augmentation(request, cores.backend)
            reply = cores.backend.think(request)
            took = latency.system_two(wall_clock() - t0)
            schedule(start + took, "think", (request.request_id, reply))
        vlm_calls += 1
        reasoner_free_at = start + took

    def handle(now: float, effects: list[Effect], capture_t: float) -> None:
        for effect in effects:
            if isinstance(effect, RequestTable | SendThink):
                if isinstance(effect, SendThink):
                    think_started[effect.request.request_id] = capture_t
                    turnovers.add(effect.request.scene.seq)
                send_to_system_two(now, effect)
            elif isinstance(effect, PublishDecision):
                deliver(now, effect, capture_t)

    def deliver(now: float, effect: PublishDecision, capture_t: float) -> None:
        nonlocal in_force, arrived, end_reason
        decision = effect.decision
        if not effect.final:
            turnovers.add(decision.seq)
            executor.offer_decision(decision)
            return
        if decision.source == "system2":
            turnovers.add(decision.seq)  # System One passed this scene up (answered now or before)
        took = max(0.0, now - capture_t)
        decision = decision.model_copy(update={"latency_ms": took * 1000.0})
        executor.offer_decision(decision)
        pose = world.pose
        assert pose is not None
        decisions.append(
            DecisionRecord(
                decision.seq,
                now,
                str(decision.action),
                decision.source,
                took,
                pose.x,
                pose.y,
                pose.yaw,
                decision.reason[:300],
            )
        )
        finals[decision.seq] = (str(decision.action), decision.source)
        in_force = finals[decision.seq]
        if decision.action.kind is ActionKind.IDLE:
            arrived = True
            end_reason = f"idle ({decision.source})"

    if variant.mode == "iros":
        trip = Trip(config.matcher, cores.embedder)
        handle(0.0, trip.on_goal(goal, 0.0), 0.0)
    else:
        vlm_trip = _VlmOnlyTrip(
            goal,
            config.matcher.hold_on_turnover and config.matcher.drop_held_turnovers,
            hold=variant.stop_and_wait,
        )

    dt = 1.0 / config.executor.control_hz
    camera_period = 1.0 / settings.camera_hz
    camera_seq = 0
    next_camera_t = 0.0
    views: CameraViews | None = None
    views_pose: Pose | None = None
    views_frame = 0
    perception_free_at = 0.0
    last_nonkey_views: CameraViews | None = None
    path: list[tuple[float, float, float]] = []
    next_path_t = 0.0
    collisions = 0
    was_collided = False
    front_cache: tuple[Any, Any] | None = None
    executor_pose: Pose2D | None = None  # the executor's odometry (executor/state)

    def current_views(names: tuple[CameraName, ...] | None = None) -> CameraViews:
        """The views at this pose (all cameras, or ``names``): the executor's analysis needs
        only the front one, perception the three; the rest of a frame set is rendered when
        perception asks, as the same noise frame, so the views are those of one rendering."""
        nonlocal views, views_pose, views_frame
        if views is None or world.pose != views_pose:
            views, views_pose, views_frame = {}, world.pose, world.rendered
            views.update(world.render(names))
            return views
        missing = [c.name for c in rig.cameras if c.name not in views and (names is None or c.name in names)]
        if missing:
            views.update(world.render(missing, frame=views_frame))
            views = {c.name: views[c.name] for c in rig.cameras if c.name in views}  # the rig's order
        return views

    def perceive(now: float, seq: int) -> None:
        nonlocal perception_free_at, last_nonkey_views
        shown = current_views()
        pose = world.pose
        assert pose is not None
        t0 = wall_clock()
        odometry = executor_pose  # what perception hears on executor/state, never the truth
        if shown is last_nonkey_views and not perception.refresh_due(now, odometry):
            result = Result(gate=None)  # same image, same non-key verdict: skip the work
            frames = None
        else:
            frames = frame_set_from_views(shown, seq, now, config.camera.jpeg_quality)
            result = perception.process(frames, goal.text, pose=odometry)
            last_nonkey_views = shown if result.scene is None else None
        measured = wall_clock() - t0
        truth = _label(building, pose, spec.goal)
        frames_by_seq[seq] = {
            "t": now,
            "pose": pose,
            "key": result.scene is not None,
            "truth": truth,
        }
        s1 = latency.system_one(measured)
        perception_free_at = now + s1
        schedule(now + s1, "scene", (seq, now, result, frames))

    def heartbeat(now: float, seq: int) -> None:
        """A VLM-only frame set System Two cannot take: System One's heartbeat, no description."""
        nonlocal perception_free_at
        pose = world.pose
        assert pose is not None
        truth = _label(building, pose, spec.goal)
        frames_by_seq[seq] = {"t": now, "pose": pose, "key": False, "truth": truth}
        s1 = latency.system_one(0.0)
        perception_free_at = now + s1
        schedule(now + s1, "scene", (seq, now, Result(gate=None), None))

    def on_scene(now: float, seq: int, capture_t: float, result: Result, frames: FrameSet | None) -> None:
        executor.offer_scene()
        frames_by_seq[seq]["in_force"] = in_force
        scene = result.scene
        if scene is None:
            return
        for stage, ms in scene.latency_ms.items():
            stage_ms.setdefault(stage, []).append(ms)
        t0 = wall_clock()
        if trip is not None:
            if frames is not None:
                trip.on_frames(frames)
            effects = trip.on_scene(scene)
        else:
            assert vlm_trip is not None
            effects = vlm_trip.on_scene(scene, frames)
        stage_ms.setdefault("matching", []).append((wall_clock() - t0) * 1000.0)
        handle(now, effects, capture_t)

    k = 0
    now = 0.0
    while True:
        now = k * dt
        if now > limit:
            break
        while events and events[0][0] <= now + 1e-9:
            when, _, kind, payload = heapq.heappop(events)
            if kind == "scene":
                seq, capture_t, result, frames = payload
                on_scene(when, seq, capture_t, result, frames)
            elif kind == "table":
                request_id, table = payload
                assert trip is not None
                handle(when, trip.on_table_reply(request_id, table, None, when), when)
            elif kind == "think":
                request_id, decision = payload
                capture_t = think_started.pop(request_id, when)
                if trip is not None:
                    effects = trip.on_think_reply(request_id, decision, None, None)
                else:
                    assert vlm_trip is not None
                    effects = vlm_trip.on_think_reply(request_id, decision)
                handle(when, effects, capture_t)
        if arrived:
            break
        if now + 1e-9 >= next_camera_t:
            camera_seq += 1
            next_camera_t += camera_period
            if executor.analysis_due(now):
                # All three cameras at once, as this release's eval and tests ran; the front-only
                # path (current_views(("front",))) renders the same images and is faster.
                shown = current_views()
                front_cache = offer_front(
                    executor, camera_seq, shown["front"].rgb, front_pinhole, now, front_cache
                )
                executor.offer_range(world.ranges(now))
            free = now + 1e-9 >= perception_free_at
            # VLM-only sends each frame to System Two: perception (the VLM's text cues for the
            # offline reasoner) runs when System Two can take the frame, not before.
            if free and (
                variant.mode != "vlm_only"
                or (vlm_trip is not None and vlm_trip.inflight is None and now + 1e-9 >= reasoner_free_at)
            ):
                perceive(now, camera_seq)
            elif free and variant.mode == "vlm_only":
                heartbeat(now, camera_seq)
        executor.set_alive(alive)
        step = executor.step(now)
        executor_pose = step.status.pose
        if trip is not None:
            trip.on_executor_state(step.status)  # what the matcher hears on executor/state
        if (
            in_force is not None
            and in_force[0].startswith(tuple(TURN_STATES))
            and step.status.state == "Forward"
        ):
            in_force = ("Forward", in_force[1])  # the turn is done and walks on (executor.after_turn)
        if step.command.is_stop() and reasoner_free_at > now:
            system_two_wait += dt  # standing still while System Two thinks
        world.apply(step.command)
        world.advance(dt, now + dt)
        if world.collided and not was_collided:
            collisions += 1
        was_collided = world.collided
        if now >= next_path_t:
            pose = world.pose
            assert pose is not None
            path.append((pose.x, pose.y, pose.yaw))
            next_path_t += settings.path_every_s
        k += 1
    perception.close()

    pose = world.pose
    assert pose is not None
    path.append((pose.x, pose.y, pose.yaw))
    final = _label(building, pose, spec.goal)
    final_distance = final.distance_to_goal if final is not None else None
    success = arrived and final_distance is not None and final_distance <= settings.success_radius_m
    frames: list[FrameRecord] = []
    for seq in sorted(frames_by_seq):
        info = frames_by_seq[seq]
        if "in_force" not in info:
            continue  # its perception output never arrived before the end
        truth: Label | None = info["truth"]
        decided = finals.get(seq) or info["in_force"]
        p: Pose = info["pose"]
        frames.append(
            FrameRecord(
                seq=seq,
                t=info["t"],
                x=p.x,
                y=p.y,
                yaw=p.yaw,
                is_key=info["key"],
                label_action=str(truth.action) if truth is not None else None,
                label_turnover=truth.turnover if truth is not None else False,
                junction=truth.junction if truth is not None else None,
                distance_to_goal=truth.distance_to_goal if truth is not None else None,
                turnover_taken=seq in turnovers,
                decided=decided[0] if decided else None,
                decided_source=decided[1] if decided else None,
            )
        )
    walked, walks = most_walked(corridor_walks(path, building_segments(building.spec)))
    return EpisodeRecord(
        variant=variant.name,
        preset=spec.preset,
        goal=spec.goal,
        seed=spec.seed,
        success=success,
        arrived=arrived,
        sim_time_s=now,
        distance_m=world.travelled_m,
        route_length_m=route_length,
        final_distance_to_goal_m=final_distance,
        vlm_calls=vlm_calls,
        collisions=collisions,
        wall_s=wall_clock() - started_wall,
        end_reason=end_reason,
        frames=frames,
        decisions=decisions,
        stage_ms=stage_ms,
        system_two_wait_s=system_two_wait,
        path=path,
        corridor_walks_max=walks,
        corridor_most_walked=walked,
    )
