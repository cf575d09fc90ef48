"""The message contracts of DESIGN.md §3, as pydantic models.

Every message is a frozen pydantic model with a ``KIND`` (its name on the wire) and the
shared ``SCHEMA_VERSION``; :mod:`iros.shared.codec` wraps each in a versioned envelope.
Models forbid unknown fields and NaN/inf, so a message that validates is one a service
can act on without further checks.
"""

from __future__ import annotations

import enum
import math
import re
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

# Bump on any incompatible change to a model below; decoders reject other versions.
SCHEMA_VERSION = 1

CameraName = Literal["left", "front", "right"]
CAMERA_NAMES: tuple[CameraName, ...] = ("left", "front", "right")

Side = Literal["front", "left", "right", "down"]
Region = Literal["immediate", "distant"]

Seq = Annotated[int, Field(ge=0, description="frame-set sequence number, monotonic per source")]
Stamp = Annotated[float, Field(ge=0.0, description="seconds since the Unix epoch (or sim time)")]
Unit = Annotated[float, Field(ge=0.0, le=1.0)]


class Message(BaseModel):
    """Base of every wire message: strict, immutable, finite numbers only."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    KIND: ClassVar[str] = "message"


# --------------------------------------------------------------------------- arrays


_ARRAY_DTYPES = ("uint8", "int16", "int32", "int64", "float16", "float32", "float64", "bool")


class Array(BaseModel):
    """A numpy array as typed binary: dtype, shape and the raw little-endian bytes."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    dtype: Literal["uint8", "int16", "int32", "int64", "float16", "float32", "float64", "bool"]
    shape: tuple[Annotated[int, Field(ge=0)], ...] = Field(max_length=8)
    data: bytes

    @model_validator(mode="after")
    def _size_matches(self) -> Array:
        expected = int(np.prod(self.shape, dtype=np.int64)) * np.dtype(self.dtype).itemsize
        if expected != len(self.data):
            raise ValueError(
                f"data has {len(self.data)} bytes but dtype {self.dtype} x shape "
                f"{list(self.shape)} needs {expected}"
            )
        return self

    @classmethod
    def from_numpy(cls, array: np.ndarray) -> Array:
        name = array.dtype.name
        if name not in _ARRAY_DTYPES:
            raise ValueError(f"dtype {name} is not one of {_ARRAY_DTYPES}")
        little = array.astype(array.dtype.newbyteorder("<"), copy=False)
        return cls(dtype=name, shape=tuple(array.shape), data=np.ascontiguousarray(little).tobytes())

    def to_numpy(self) -> np.ndarray:
        dtype = np.dtype(self.dtype).newbyteorder("<")
        return np.frombuffer(self.data, dtype=dtype).reshape(self.shape)


# --------------------------------------------------------------------------- actions


class ActionKind(str, enum.Enum):
    """The robot's action set (paper §4): what System One and System Two may decide."""

    FORWARD = "forward"
    CW = "cw"  # clockwise, i.e. turn right by N degrees
    CCW = "ccw"  # counter-clockwise, turn left by N degrees
    TURN_BACK = "turn_back"  # 180° ± 20°
    IDLE = "idle"  # arrived: stop and stay
    HOLD = "hold"  # stop and wait for a further decision (timeouts, no table)
    ESTOP = "estop"  # safety stop, only the executor's own safety logic leaves it


_ACTION_TEXT = re.compile(
    r"^\s*(?P<name>forward|cw|ccw|turn[\s_-]?back|idle|arrived|hold|e[\s_-]?stop)"
    r"\s*(?:\(\s*(?P<deg>[0-9]+(?:\.[0-9]+)?)\s*(?:°|deg|degrees)?\s*\))?\s*$",
    re.IGNORECASE,
)


class Action(BaseModel):
    """One discrete action; CW/CCW carry the turn angle in degrees, nothing else does."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    kind: ActionKind
    degrees: float | None = Field(default=None, gt=0.0, le=180.0)

    @model_validator(mode="after")
    def _degrees_only_for_turns(self) -> Action:
        turning = self.kind in (ActionKind.CW, ActionKind.CCW)
        if turning and self.degrees is None:
            raise ValueError(f"{self.kind.value} needs degrees in (0, 180], e.g. CW(90)")
        if not turning and self.degrees is not None:
            raise ValueError(f"{self.kind.value} takes no degrees")
        return self

    @classmethod
    def parse(cls, text: str) -> Action:
        """Parse the paper's notation: ``Forward``, ``CW(90)``, ``CCW(45°)``, ``Turn Back``."""
        match = _ACTION_TEXT.match(text)
        if match is None:
            raise ValueError(
                f"not an action: {text!r}; expected Forward, CW(N), CCW(N), TurnBack, Idle, Hold"
            )
        name = re.sub(r"[\s_-]", "", match["name"].lower())
        kind = {
            "forward": ActionKind.FORWARD,
            "cw": ActionKind.CW,
            "ccw": ActionKind.CCW,
            "turnback": ActionKind.TURN_BACK,
            "idle": ActionKind.IDLE,
            "arrived": ActionKind.IDLE,
            "hold": ActionKind.HOLD,
            "estop": ActionKind.ESTOP,
        }[name]
        degrees = float(match["deg"]) if match["deg"] else None
        if kind in (ActionKind.CW, ActionKind.CCW) and degrees is None:
            degrees = 90.0  # the paper's bare "CW" is a right-angle turn
        return cls(kind=kind, degrees=degrees)

    def __str__(self) -> str:
        names = {
            ActionKind.FORWARD: "Forward",
            ActionKind.CW: "CW",
            ActionKind.CCW: "CCW",
            ActionKind.TURN_BACK: "TurnBack",
            ActionKind.IDLE: "Idle",
            ActionKind.HOLD: "Hold",
            ActionKind.ESTOP: "EStop",
        }
        if self.degrees is not None:
            return f"{names[self.kind]}({self.degrees:g})"
        return names[self.kind]


# --------------------------------------------------------------------------- camera


class Intrinsics(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float


MAX_IMAGE_SIDE = 8192


class CameraImage(BaseModel):
    """One camera's image as JPEG bytes with the metadata needed to use it."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    camera: CameraName
    width: int = Field(gt=0, le=MAX_IMAGE_SIDE)
    height: int = Field(gt=0, le=MAX_IMAGE_SIDE)
    encoding: Literal["jpeg"] = "jpeg"
    data: bytes = Field(min_length=4)
    intrinsics: Intrinsics
    yaw_deg: float = Field(default=0.0, ge=-180.0, le=180.0, description="mount yaw, left > 0")
    labels: Array | None = Field(
        default=None,
        description="simulator ground truth only: HxW uint8 ADE20K ids (iros.shared.ade20k); "
        "the sim_labels segmentation backend reads it, real cameras never set it",
    )

    @model_validator(mode="after")
    def _labels_match(self) -> CameraImage:
        if self.labels is not None and (
            self.labels.dtype != "uint8" or tuple(self.labels.shape) != (self.height, self.width)
        ):
            raise ValueError(
                f"labels must be uint8 {self.height}x{self.width}, got "
                f"{self.labels.dtype} {list(self.labels.shape)}"
            )
        return self

    @field_validator("data")
    @classmethod
    def _is_jpeg(cls, data: bytes) -> bytes:
        if data[:2] != b"\xff\xd8":
            raise ValueError("data is not JPEG (no SOI marker); encode images with encode_jpeg()")
        return data


class FrameSet(Message):
    """Three synchronised camera images (``camera/frames``)."""

    KIND: ClassVar[str] = "frame_set"
    seq: Seq
    stamp: Stamp
    source: str = Field(default="unknown", max_length=64)
    cameras: list[CameraImage] = Field(min_length=1, max_length=3)

    @field_validator("cameras")
    @classmethod
    def _unique_cameras(cls, cameras: list[CameraImage]) -> list[CameraImage]:
        names = [c.camera for c in cameras]
        if len(set(names)) != len(names):
            raise ValueError(f"camera names repeat: {names}")
        return cameras

    def camera(self, name: CameraName) -> CameraImage | None:
        return next((c for c in self.cameras if c.camera == name), None)


def without_labels(frames: FrameSet) -> FrameSet:
    """``frames`` with no simulator label image: what travels on ``camera/frames``."""
    if all(c.labels is None for c in frames.cameras):
        return frames
    cameras = [c.model_copy(update={"labels": None}) for c in frames.cameras]
    return frames.model_copy(update={"cameras": cameras})


class SimLabels(Message):
    """Simulator ground truth for one frame set (``sim/labels``), apart from the frames.

    Only the ``sim_labels`` segmentation backend subscribes to it (the perception service
    attaches it to the frame set of the same seq in its own process); no other service,
    request or recording sees it, so ground truth cannot reach a decision or a prompt.
    """

    KIND: ClassVar[str] = "sim_labels"
    seq: Seq
    stamp: Stamp
    labels: dict[CameraName, Array] = Field(min_length=1, max_length=3)

    @classmethod
    def of(cls, frames: FrameSet) -> SimLabels | None:
        labels = {c.camera: c.labels for c in frames.cameras if c.labels is not None}
        return cls(seq=frames.seq, stamp=frames.stamp, labels=labels) if labels else None

    def attach(self, frames: FrameSet) -> FrameSet:
        """The frame set of the same seq with these label images (perception's process only)."""
        cameras = [
            c.model_copy(update={"labels": self.labels[c.camera]}) if c.camera in self.labels else c
            for c in frames.cameras
        ]
        return FrameSet.model_validate({**frames.model_dump(), "cameras": [c.model_dump() for c in cameras]})


# --------------------------------------------------------------------------- perception


class GateScore(Message):
    """Key Frame Compare result for one frame set (``perception/gate``)."""

    KIND: ClassVar[str] = "gate_score"
    seq: Seq
    stamp: Stamp
    per_camera: dict[CameraName, float]
    combined: float = Field(ge=-1.0, le=1.0, description="similarity to the last key frame")
    threshold: Unit
    is_key: bool
    method: Literal["patch", "pooled"] = "patch"


class SpatialFact(BaseModel):
    """One segmentation class seen in one zone of one camera."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    label: str = Field(min_length=1, max_length=64, description="ADE20K class name, e.g. floor")
    camera: CameraName
    side: Side
    region: Region
    coverage: Unit = Field(description="share of the zone's pixels with this class")

    def sentence(self) -> str:
        return f"A {self.label} is on the {self.side} side, {self.region}."


class OcrText(BaseModel):
    """One piece of text read by OCR, with where it was seen."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    text: str = Field(min_length=1, max_length=256)
    camera: CameraName
    box: tuple[Unit, Unit, Unit, Unit] = Field(description="x0, y0, x1, y1 as image fractions")
    confidence: Unit
    side: Side = "front"
    region: Region = "distant"

    def sentence(self) -> str:
        return f"'{self.text}' on the {self.camera} camera, {self.region}."


class Pose2D(BaseModel):
    """A planar odometry pose: metres and radians (yaw counter-clockwise), in the executor's
    odometry frame (dead-reckoned from the commands it sent; not the simulator's truth)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)
    x: float = Field(ge=-1e6, le=1e6)
    y: float = Field(ge=-1e6, le=1e6)
    yaw: float = Field(ge=-math.pi - 1e-9, le=math.pi + 1e-9)


class SceneDescription(Message):
    """System One's reading of a key frame (``perception/scene``)."""

    KIND: ClassVar[str] = "scene_description"
    seq: Seq
    stamp: Stamp
    is_key: bool = True
    spatial: list[SpatialFact] = Field(default_factory=list, max_length=512)
    texts: list[OcrText] = Field(default_factory=list, max_length=256)
    vanishing_points: dict[CameraName, tuple[float, float]] = Field(default_factory=dict)
    goal_similarity: float | None = Field(default=None, ge=-1.0, le=1.0)
    latency_ms: dict[str, Annotated[float, Field(ge=0.0)]] = Field(default_factory=dict)
    notes: list[str] = Field(default_factory=list, max_length=32, description="degraded input")
    pose: Pose2D | None = Field(default=None, description="odometry pose when the frames were captured")

    def sentences(self) -> list[str]:
        """Spatial then textual sentences, each once, in a stable order."""
        out = [f.sentence() for f in self.spatial] + [t.sentence() for t in self.texts]
        return list(dict.fromkeys(out))


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


class LabelMap(BaseModel):
    """One camera's per-pixel classes as a single-channel PNG of ADE20K ids (iros.shared.ade20k),
    at 1/scale of the camera image (iros.shared.labelmap encodes and decodes it)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    png: bytes = Field(min_length=8, max_length=4 * 1024 * 1024)
    scale: int = Field(ge=1, le=64, description="the map is 1/scale of the image side")
    image_width: int = Field(gt=0, le=MAX_IMAGE_SIDE, description="the camera image it labels")
    image_height: int = Field(gt=0, le=MAX_IMAGE_SIDE)

    @field_validator("png")
    @classmethod
    def _is_png(cls, data: bytes) -> bytes:
        if data[:8] != PNG_SIGNATURE:
            raise ValueError("png is not a PNG (no signature); encode with iros.shared.labelmap")
        return data


class SegmentationMask(Message):
    """The segmentation of one key frame, per pixel (``perception/mask``, when
    perception.publish_mask is on). For display only: no service decides on it."""

    KIND: ClassVar[str] = "segmentation_mask"
    seq: Seq
    stamp: Stamp
    backend: str = Field(default="unknown", max_length=64, description="perception.segmentation")
    masks: dict[CameraName, LabelMap] = Field(min_length=1, max_length=3)


# --------------------------------------------------------------------------- mission


class Goal(Message):
    """What the robot is asked to do (``mission/goal``)."""

    KIND: ClassVar[str] = "goal"
    id: str = Field(min_length=1, max_length=64)
    text: str = Field(min_length=1, max_length=512, description='e.g. "go to room 306"')
    destination_text: str | None = Field(default=None, max_length=64)
    stamp: Stamp = 0.0

    @field_validator("text")
    @classmethod
    def _not_blank(cls, text: str) -> str:
        if not text.strip():
            raise ValueError("goal text is blank; say where to go, e.g. 'go to room 306'")
        return text


class ConditionAction(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    condition: str = Field(min_length=1, max_length=256)
    action: Action


class TableRequest(Message):
    """Ask the reasoner for a Condition-to-Action table (``reasoner/table``)."""

    KIND: ClassVar[str] = "table_request"
    request_id: str = Field(min_length=1, max_length=64)
    goal: Goal
    frames: FrameSet | None = None

    @field_validator("frames")
    @classmethod
    def _no_ground_truth(cls, frames: FrameSet | None) -> FrameSet | None:
        return None if frames is None else without_labels(frames)  # never in a prompt


class ConditionActionTable(Message):
    """The VLM's rule set for one trip (paper §4.2.1)."""

    KIND: ClassVar[str] = "condition_action_table"
    request_id: str = Field(min_length=1, max_length=64)
    goal_id: str = Field(min_length=1, max_length=64)
    destination_text: str = Field(min_length=1, max_length=64)
    goal_description: str = Field(min_length=1, max_length=512)
    entries: list[ConditionAction] = Field(min_length=1, max_length=32)
    generation_s: float = Field(default=0.0, ge=0.0)
    backend: str = Field(default="unknown", max_length=64)


class ThinkRequest(Message):
    """Hand an ambiguous scene to System Two (``reasoner/think``)."""

    KIND: ClassVar[str] = "think_request"
    request_id: str = Field(min_length=1, max_length=64)
    goal: Goal
    scene: SceneDescription
    frames: FrameSet | None = None
    table: ConditionActionTable | None = None
    augment: bool = Field(default=True, description="include System One's sentences")
    deadline_s: float = Field(default=25.0, gt=0.0, le=600.0)

    @field_validator("frames")
    @classmethod
    def _no_ground_truth(cls, frames: FrameSet | None) -> FrameSet | None:
        return None if frames is None else without_labels(frames)  # never in a prompt


# --------------------------------------------------------------------------- decisions


DecisionSource = Literal["system1", "system2", "arrival", "timeout", "safety"]


class MatchedCondition(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
    condition: str
    action: Action
    score: float = Field(ge=-1.0, le=1.0)
    sentence: str | None = None


class Decision(Message):
    """An action chosen for a frame set (``decision``)."""

    KIND: ClassVar[str] = "decision"
    seq: Seq
    stamp: Stamp
    action: Action
    source: DecisionSource
    reason: str = Field(default="", max_length=2048)
    latency_ms: float = Field(default=0.0, ge=0.0)
    matched: list[MatchedCondition] = Field(default_factory=list, max_length=64)
    request_id: str | None = Field(default=None, max_length=64)
    reasoning: str | None = Field(default=None, max_length=16384)
    stats: dict[str, float] = Field(default_factory=dict, description="tokens, ttft_s, …")
    turnover: bool = Field(
        default=False,
        description="System Two is thinking about this scene: the executor stops or creeps "
        "(executor.turnover_behaviour) until a decision without this flag arrives",
    )
    custom_action: str | None = Field(
        default=None,
        pattern=r"^[a-z][a-z0-9_]{0,63}$",
        description="a deployment-defined action registered with the executor (plugins); "
        "executed instead of `action`, rejected by an executor that does not know it",
    )
    pose: Pose2D | None = Field(
        default=None,
        description="the odometry pose of the scene this decision was made on (the executor "
        "reconciles it with where the robot is now)",
    )
    then: Action | None = Field(
        default=None,
        description="System Two's next step at this junction: the turn a sign asked for before "
        "that side was open (action Forward now, then CW(90) once the right side opens beside the "
        "robot); the matcher carries it out at the junction's next turnovers without asking again",
    )


# --------------------------------------------------------------------------- executor


class ExecutorState(Message):
    """The executor FSM's state (``executor/state``)."""

    KIND: ClassVar[str] = "executor_state"
    stamp: Stamp
    state: str = Field(min_length=1, max_length=64)
    action: Action | None = None
    decision_seq: Seq | None = None
    progress: Unit = 0.0
    estop: bool = False
    reason: str = Field(default="", max_length=512)
    safety: Literal["go", "creep", "protect", "stop", "estop"] = Field(
        default="go",
        description="the safety verdict: protect = protective stop (an obstacle ahead, resumes by itself)",
    )
    pose: Pose2D | None = Field(default=None, description="the executor's odometry pose now")
    range_ahead_m: float | None = Field(
        default=None,
        ge=0.0,
        le=100.0,
        description="the ultrasonic range straight ahead (executor.ahead_sensor), None without a "
        "fresh reading: how far the wall a dead end is judged by still is",
    )
    openings_ahead: list[Literal["left", "right"]] | None = Field(
        default=None,
        max_length=2,
        description="sides whose diagonal ultrasonic sensor sees past where the side wall would "
        "be (executor.diagonal_sensors): an opening ahead there, or beside; None without fresh "
        "diagonal and side ranges. A wall ahead with neither side open is a dead end",
    )
    wall_left_m: float | None = Field(
        default=None,
        ge=0.0,
        le=100.0,
        description="the left wall's distance from the cameras (the left side sensor's fresh range "
        "plus executor.range_sensor_offset_m) while it goes on ahead; None while that side reads open, "
        "beside or ahead (openings_ahead), or no range is fresh",
    )
    wall_right_m: float | None = Field(
        default=None, ge=0.0, le=100.0, description="the right wall's, as wall_left_m"
    )


class OperatorReset(Message):
    """An operator clears a latched e-stop (``executor/reset``); needed when
    executor.estop_requires_reset is on, and after an EStop decision."""

    KIND: ClassVar[str] = "operator_reset"
    stamp: Stamp
    operator: str = Field(default="operator", min_length=1, max_length=64)


MAX_TTL_S = 2.0


class VelocityCommand(Message):
    """A body-frame velocity for the base (``base/cmd``), valid for ``ttl_s`` only."""

    KIND: ClassVar[str] = "velocity_command"
    seq: Seq
    stamp: Stamp
    vx: float = Field(default=0.0, description="m/s forward")
    vy: float = Field(default=0.0, description="m/s left")
    wz: float = Field(default=0.0, description="rad/s counter-clockwise")
    ttl_s: float = Field(gt=0.0, le=MAX_TTL_S, description="the base stops when this expires")

    def is_stop(self) -> bool:
        return self.vx == 0.0 and self.vy == 0.0 and self.wz == 0.0

    def expired(self, now: float) -> bool:
        return now > self.stamp + self.ttl_s


class RangeReading(Message):
    """Ultrasonic ranges in metres, by sensor name (``base/range``)."""

    KIND: ClassVar[str] = "range_reading"
    stamp: Stamp
    ranges_m: dict[str, Annotated[float, Field(ge=0.0, le=100.0)]] = Field(max_length=32)

    def nearest(self) -> float:
        return min(self.ranges_m.values(), default=math.inf)


# --------------------------------------------------------------------------- service plumbing


LogLevelName = Literal["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"]


class LogLine(Message):
    """One of a service's own log records (``log/{service}``), sent by its bus log handler
    (iros.shared.buslog) at ``log.bus_level`` and above."""

    KIND: ClassVar[str] = "log_line"
    service: str = Field(min_length=1, max_length=64)
    level: LogLevelName
    logger: str = Field(max_length=256, description="the Python logger's name, e.g. iros.matcher")
    text: str = Field(max_length=8192, description="the formatted message (and traceback), truncated")
    stamp: Stamp
    file: str = Field(default="", max_length=256, description="source file name of the log call")
    line: int = Field(default=0, ge=0)
    dropped: int = Field(default=0, ge=0, description="records this service's handler dropped so far")


class ErrorReply(Message):
    """A queryable's error answer: what went wrong and what to do about it."""

    KIND: ClassVar[str] = "error_reply"
    code: Literal["bad_request", "unavailable", "timeout", "superseded", "internal"]
    message: str = Field(max_length=2048)
    request_id: str | None = None


class Diagnostics(Message):
    """A service's counters, served on ``diag/{service}`` for operators and tests."""

    KIND: ClassVar[str] = "diagnostics"
    service: str
    stamp: Stamp
    uptime_s: float = Field(ge=0.0)
    rejects: dict[str, int] = Field(default_factory=dict, description="'key|kind' -> count")
    counters: dict[str, int] = Field(default_factory=dict)
    health: str = "ok"


class DiagnosticsRequest(Message):
    KIND: ClassVar[str] = "diagnostics_request"


class TripRequest(Message):
    """Ask the matcher for the current trip (``matcher/trip``); the reply is a TripState."""

    KIND: ClassVar[str] = "trip_request"


class TripState(Message):
    """The matcher's trip: its goal, phase, Condition-to-Action table and health."""

    KIND: ClassVar[str] = "trip_state"
    phase: Literal["no_goal", "awaiting_table", "matching", "arrived"]
    goal: Goal | None = None
    table: ConditionActionTable | None = None
    health: str = Field(default="ok", max_length=2048)
    decisions: dict[str, int] = Field(default_factory=dict, description="decisions so far, by source")


MESSAGE_TYPES: tuple[type[Message], ...] = (
    FrameSet,
    SimLabels,
    GateScore,
    SceneDescription,
    Goal,
    TableRequest,
    ConditionActionTable,
    ThinkRequest,
    Decision,
    ExecutorState,
    OperatorReset,
    VelocityCommand,
    RangeReading,
    ErrorReply,
    Diagnostics,
    DiagnosticsRequest,
    SegmentationMask,
    LogLine,
)
