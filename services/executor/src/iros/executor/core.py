"""The executor's inputs gathered between control steps, around the pure controller.

:class:`ExecutorCore` is what both harnesses drive: the Zenoh service and the in-process
lockstep loop with the simulator. It keeps the newest of each sensor input, analyses the
front camera at ``vp.analysis_hz`` at most (the rest of the frames are skipped, not
queued), and hands everything to :meth:`Controller.step` once per control period. No
clock and no I/O: time is passed in.
"""

from __future__ import annotations

import numpy as np

from iros.executor.controller import Controller, ControllerState, FrontObservation, Inputs, StepResult
from iros.executor.fsm import ActionRegistry
from iros.executor.safety import nearest_range
from iros.executor.vp_tracker import Pinhole, analyse_front
from iros.shared.config.executor import ExecutorSettings
from iros.shared.images import ImageDecodeError, decode_camera
from iros.shared.messages import Decision, FrameSet, Intrinsics, RangeReading


def pinhole(intrinsics: Intrinsics, width: int, height: int) -> Pinhole:
    return Pinhole(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy, width, height)


class ExecutorCore:
    def __init__(self, settings: ExecutorSettings, registry: ActionRegistry | None = None) -> None:
        self.settings = settings
        self.controller = Controller(settings, registry)
        self.state: ControllerState = self.controller.initial()
        self._decisions: list[Decision] = []
        self._front: FrontObservation | None = None
        self._frame_seq: int | None = None
        self._range: RangeReading | None = None
        self._scene = False
        self._alive: frozenset[str] | None = None
        self._reset = False
        self._estop = False
        self._last_analysis: float | None = None
        self.frames_analysed = 0
        self.frames_skipped = 0
        self.rejected: list[str] = []  # input problems found before the step (bad frames)

    # -- inputs

    def offer_decision(self, decision: Decision) -> None:
        self._decisions.append(decision)

    def offer_range(self, reading: RangeReading) -> None:
        # Between two steps the closest reading counts: a short obstacle blip is not lost.
        sensors = self.settings.estop_sensors
        if self._range is None or nearest_range(reading, sensors) <= nearest_range(self._range, sensors):
            self._range = reading

    def offer_scene(self) -> None:
        self._scene = True

    def set_alive(self, services: frozenset[str]) -> None:
        self._alive = services

    def request_reset(self) -> None:
        self._reset = True

    def request_estop(self) -> None:
        """An operator or hardware e-stop input: latches until an operator reset."""
        self._estop = True

    def analysis_due(self, now: float) -> bool:
        period = 1.0 / self.settings.vp.analysis_hz
        return self._last_analysis is None or now - self._last_analysis >= period * 0.999

    def offer_frames(self, frames: FrameSet, now: float, age_s: float = 0.0) -> bool:
        """Note the frame seq; analyse the front JPEG if an analysis is due. True if analysed.
        ``age_s``: how long before ``now`` the frames were captured."""
        self._frame_seq = frames.seq
        if not self.analysis_due(now):
            self.frames_skipped += 1
            return False
        front = frames.camera("front")
        if front is None:
            self.rejected.append("no_front_camera")
            return False
        try:
            rgb = decode_camera(front)
        except ImageDecodeError:
            self.rejected.append("bad_jpeg")
            return False
        camera = pinhole(front.intrinsics, front.width, front.height)
        self.offer_front_rgb(frames.seq, rgb, camera, now, captured_at=now - max(0.0, age_s))
        return True

    def offer_front_rgb(
        self, seq: int, rgb: np.ndarray, camera: Pinhole, now: float, captured_at: float | None = None
    ) -> None:
        """Analyse one front image (the lockstep harness skips the JPEG round trip)."""
        candidates = analyse_front(rgb, camera, self.settings.vp)
        self._front = FrontObservation(seq, tuple(candidates), captured_at)
        self._frame_seq = seq
        self._last_analysis = now
        self.frames_analysed += 1

    # -- the step

    def step(self, now: float) -> StepResult:
        inputs = Inputs(
            decisions=tuple(self._decisions),
            front=self._front,
            frame_seq=self._frame_seq,
            ranges=self._range,
            scene=self._scene,
            alive=self._alive,
            reset=self._reset,
            estop=self._estop,
        )
        self._decisions = []
        self._front = None
        self._frame_seq = None
        self._range = None
        self._scene = False
        self._alive = None
        self._reset = False
        self._estop = False
        result = self.controller.step(self.state, inputs, now)
        self.state = result.state
        return result
