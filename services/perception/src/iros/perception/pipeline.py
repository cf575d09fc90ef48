"""System One's per-frame-set perception: FrameSet -> GateScore (+ SceneDescription on key frames).

Every frame set: decode and check the cameras at the encoder's scale (libjpeg's reduced
decode: a 640x480 JPEG read at 1/4 for the 84-pixel descriptor), encode them (three cameras
in one batch), Key Frame Compare against the last key frame. On a key frame only: the full-
resolution decode, then segmentation and OCR
run concurrently (two worker threads; both release the GIL in torch/onnxruntime), then
vanishing points and zones per camera, then the description with per-stage latency.

Bad input never raises: a corrupt JPEG, a frame whose size disagrees with its metadata, a
missing camera or a black frame is left out and described in the notes (and as a problem
code the service counts); with no usable camera the frame set is skipped and the last key
frame is kept. The clock is injected, so the core has no clock of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, TypeVar

import cv2
import numpy as np

from iros.perception.arrows import with_drawn_arrows
from iros.perception.describe import describe
from iros.perception.encoders import Encoding, ImageEncoder
from iros.perception.kfc import compare
from iros.perception.ocr import OcrReader, TextDetection, read_in_regions, text_regions
from iros.perception.rectify import reread_slanted
from iros.perception.segmentation import Segmenter
from iros.perception.vanishing import VanishingPoint, VpSettings, rig_consistent, vanishing_point
from iros.perception.zones import ZoneSettings, locate, spatial_facts
from iros.shared import ade20k
from iros.shared.config.perception import PerceptionSettings
from iros.shared.images import ImageDecodeError, decode_jpeg, jpeg_size, largest_scale
from iros.shared.messages import (
    CAMERA_NAMES,
    CameraImage,
    CameraName,
    FrameSet,
    GateScore,
    OcrText,
    Pose2D,
    SceneDescription,
    SpatialFact,
)

T = TypeVar("T")
Clock = Callable[[], float]


@dataclass(frozen=True)
class Result:
    """What one frame set gave: the gate (None when skipped), a scene on key frames."""

    gate: GateScore | None
    scene: SceneDescription | None = None
    skipped: str | None = None  # reason code when nothing could be computed
    notes: tuple[str, ...] = ()
    problems: tuple[str, ...] = ()  # reason codes for the service's counters
    # key frames: each camera's per-pixel segmentation (HxW uint8 ADE20K ids), for display
    masks: dict[CameraName, np.ndarray] = field(default_factory=dict)


@dataclass
class _Usable:
    names: list[CameraName] = field(default_factory=list)
    thumbs: list[np.ndarray] = field(default_factory=list)  # decoded at the gate's scale
    images: list[np.ndarray] = field(default_factory=list)  # full size, decoded on key frames only
    masks: list[np.ndarray | None] = field(default_factory=list)  # key frames: the segmenter's
    cameras: list[CameraImage] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


class Perception:
    """The pure core the service wraps; holds only the last key frame and the backends."""

    def __init__(
        self,
        encoder: ImageEncoder,
        segmenter: Segmenter,
        ocr: OcrReader,
        settings: PerceptionSettings,
        clock: Clock,
        names: dict[int, str] | None = None,
    ) -> None:
        self.encoder = encoder
        self.segmenter = segmenter
        self.ocr = ocr
        self.settings = settings
        self.clock = clock
        self.names = names if names is not None else getattr(segmenter, "names", ade20k.NAMES)
        self.key_frame: dict[CameraName, Encoding] | None = None
        self.key_stamp: float | None = None
        self.key_pose: Pose2D | None = None  # odometry where the last key frame was taken
        self.vp_settings = VpSettings(
            min_inliers=settings.vp_min_inliers,
            inlier_deg=settings.vp_inlier_deg,
            line_scale=settings.vp_line_scale,
            subpixel=settings.vp_subpixel,
            subpixel_blur=settings.vp_subpixel_blur,
        )
        self.zone_settings = ZoneSettings(
            front_box=settings.zone_front_box,
            immediate_fraction=settings.zone_immediate_fraction,
            min_coverage=settings.zone_min_coverage,
        )
        self._pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="perception")

    def close(self) -> None:
        self._pool.shutdown(wait=True)

    def refresh_due(self, stamp: float, pose: Pose2D | None = None) -> bool:
        """Whether a frame set stamped ``stamp``, taken at odometry ``pose`` (None: unknown), is
        key by age (kfc_max_interval_s) or by the way driven since the last key frame
        (kfc_max_distance_m)."""
        if self.key_stamp is None:
            return False
        interval = self.settings.kfc_max_interval_s
        if interval > 0 and stamp - self.key_stamp >= interval:
            return True
        return self.moved_m(pose) >= self.settings.kfc_max_distance_m > 0

    def moved_m(self, pose: Pose2D | None) -> float:
        """Metres from the last key frame's odometry to ``pose``; 0 when either is unknown."""
        if pose is None or self.key_pose is None:
            return 0.0
        return math.hypot(pose.x - self.key_pose.x, pose.y - self.key_pose.y)

    def reset(self) -> None:
        """Forget the last key frame: the next usable frame set is key (a new trip starts)."""
        self.key_frame = None
        self.key_stamp = None
        self.key_pose = None

    # -- input checks

    def _usable(self, frames: FrameSet) -> _Usable:
        out = _Usable()
        present = [(name, frames.camera(name)) for name in CAMERA_NAMES]
        cameras = [(name, camera) for name, camera in present if camera is not None]
        for name, camera in present:
            if camera is None:
                out.notes.append(f"{name} camera missing from the frame set")
                out.problems.append("missing_camera")
        # One after the other: decoding on the pool's threads won ~10 % alone but lost under a
        # frame burst (fewer frame sets processed) and grew RSS by ~60 MiB (a malloc arena per
        # thread), measured on 2 cores with tests/reliability/test_load.py.
        for name, camera in cameras:
            rgb, note, problem = self._gate_image(camera)
            if rgb is None:
                out.notes.append(f"{name} camera: {note}")
                out.problems.append(problem)
                continue
            out.names.append(name)
            out.thumbs.append(rgb)
            out.cameras.append(camera)
        return out

    def _gate_image(self, camera: CameraImage) -> tuple[np.ndarray | None, str, str]:
        """The camera's image at the gate's scale, or (None, note, problem code)."""
        # The gate needs no more pixels than the encoder looks at: decode at the smallest
        # scale that keeps them (the key-frame stages decode in full, _full_images).
        scale = largest_scale(camera.width, camera.height, self.encoder.input_side)
        try:
            rgb = decode_jpeg(camera.data, scale)
            # A reduced decode rounds the size up: compare the header's exact size instead.
            size = jpeg_size(camera.data) if scale > 1 else (rgb.shape[1], rgb.shape[0])
        except ImageDecodeError as exc:
            return None, f"corrupt JPEG ({exc}); left out", "corrupt_jpeg"
        if size != (camera.width, camera.height):
            return (
                None,
                f"JPEG is {size[0]}x{size[1]} but the metadata says {camera.width}x{camera.height}; left out",
                "wrong_size",
            )
        # Mean grey level from the channel means (grey is linear in RGB): no grey image needed.
        r, g, b, _ = cv2.mean(rgb)
        level = 0.299 * r + 0.587 * g + 0.114 * b
        if level < self.settings.black_level:
            return None, f"black frame (mean grey {level:.1f}); left out", "black_frame"
        return rgb, "", ""

    @staticmethod
    def _full_images(usable: _Usable) -> None:
        """Full-size decodes for the key-frame stages. The same bytes decoded at the gate's
        scale, so a failure here is rare (libjpeg fills a truncated tail in both): the
        gate's image, enlarged, stands in and a note says so."""
        usable.images = []
        for name, camera, thumb in zip(usable.names, usable.cameras, usable.thumbs, strict=True):
            if thumb.shape[:2] == (camera.height, camera.width):
                usable.images.append(thumb)
                continue
            try:
                usable.images.append(decode_jpeg(camera.data))
            except ImageDecodeError as exc:
                usable.notes.append(f"{name} camera: full-size decode failed ({exc}); gate image enlarged")
                usable.problems.append("corrupt_jpeg")
                size = (camera.width, camera.height)
                usable.images.append(cv2.resize(thumb, size, interpolation=cv2.INTER_LINEAR))

    # -- the per-frame-set function

    def process(
        self,
        frames: FrameSet,
        goal_text: str | None = None,
        on_gate: Callable[[GateScore], None] | None = None,
        pose: Pose2D | None = None,
    ) -> Result:
        """``on_gate`` gets the gate as soon as KFC has decided, before the key-frame stages, so
        the gate (perception's heartbeat) is never late by a segmentation + OCR step. ``pose`` is
        the executor's latest odometry (None: not heard), for the refresh by distance."""
        started = self.clock()
        usable = self._usable(frames)
        if not usable.names:
            return Result(None, None, "no_usable_camera", tuple(usable.notes), tuple(usable.problems))
        latency: dict[str, float] = {}

        t0 = self.clock()
        if self.settings.batch_cameras:
            encodings = self.encoder.encode(usable.thumbs)
        else:
            encodings = [self.encoder.encode([image])[0] for image in usable.thumbs]
        current = dict(zip(usable.names, encodings, strict=True))
        t1 = self.clock()
        latency["encoder"] = (t1 - t0) * 1000.0
        kfc = compare(
            current,
            self.key_frame,
            threshold=self.settings.kfc_threshold,
            method=self.settings.kfc_method,
            combine=self.settings.kfc_combine,
            centre=self.settings.kfc_centre,
            shift_tolerance=self.settings.kfc_shift_tolerance,
        )
        latency["kfc"] = (self.clock() - t1) * 1000.0
        refresh = self.refresh_due(frames.stamp, pose)
        is_key = kfc.is_key or refresh
        gate = GateScore(
            seq=frames.seq,
            stamp=frames.stamp,
            per_camera=kfc.per_camera,  # compare() clips every similarity to [-1, 1]
            combined=kfc.combined,
            threshold=self.settings.kfc_threshold,
            is_key=is_key,
            method=self.settings.kfc_method,
        )
        if on_gate is not None:
            on_gate(gate)
        if not is_key:
            return Result(gate, None, None, tuple(usable.notes), tuple(usable.problems))
        # Cameras missing now keep their older key encoding, so they compare next time.
        self.key_frame = {**(self.key_frame or {}), **current}
        self.key_stamp = frames.stamp
        self.key_pose = pose
        self._full_images(usable)
        scene = self._describe_key_frame(frames, usable, encodings, goal_text, latency, started)
        masks = {n: m for n, m in zip(usable.names, usable.masks, strict=False) if m is not None}
        return Result(gate, scene, None, tuple(scene.notes), tuple(usable.problems), masks)

    # -- key frames

    def _run(self, jobs: Sequence[Callable[[], Any]]) -> list[Any]:
        if self.settings.parallel_stages and len(jobs) > 1:
            futures = [self._pool.submit(job) for job in jobs]
            return [f.result() for f in futures]
        return [job() for job in jobs]

    def _timed(self, fn: Callable[[], T]) -> tuple[T, float]:
        t = self.clock()
        value = fn()
        return value, (self.clock() - t) * 1000.0

    def _segment_and_zone(
        self, usable: _Usable
    ) -> tuple[list[SpatialFact], dict[CameraName, VanishingPoint], list[str], list[str], float, float]:
        masks, notes, problems, seg_ms = self._segment(usable)
        return self._zone(usable, masks, notes, problems, seg_ms)

    def _segment(self, usable: _Usable) -> tuple[list[np.ndarray | None], list[str], list[str], float]:
        notes: list[str] = []
        problems: list[str] = []
        try:
            if self.settings.batch_cameras:
                masks, seg_ms = self._timed(lambda: self.segmenter.segment(usable.images, usable.cameras))
            else:
                masks, seg_ms = self._timed(
                    lambda: [
                        self.segmenter.segment([i], [c])[0]
                        for i, c in zip(usable.images, usable.cameras, strict=True)
                    ]
                )
        except Exception as exc:  # a model failing on one frame set must not stop the robot
            masks, seg_ms = [None] * len(usable.images), 0.0
            notes.append(f"segmentation failed ({type(exc).__name__}: {exc})")
            problems.append("segmentation_error")
        usable.masks = list(masks)
        return masks, notes, problems, seg_ms

    def _zone(
        self,
        usable: _Usable,
        masks: list[np.ndarray | None],
        notes: list[str],
        problems: list[str],
        seg_ms: float,
    ) -> tuple[list[SpatialFact], dict[CameraName, VanishingPoint], list[str], list[str], float, float]:
        t = self.clock()
        facts: list[SpatialFact] = []
        vps: dict[CameraName, VanishingPoint] = {}
        for name, image, mask in zip(usable.names, usable.images, masks, strict=True):
            vps[name] = vanishing_point(image, mask, self.vp_settings)
        if self.settings.vp_from_rig:
            vps = rig_consistent(vps, {c.camera: c for c in usable.cameras})
        for name, mask in zip(usable.names, masks, strict=True):
            if mask is None:
                notes.append(f"{name} camera: no {self.segmenter.name} mask; no spatial facts")
                problems.append("no_segmentation")
            vp = vps[name]
            if vp.source == "floor":
                notes.append(f"{name} camera: no vanishing lines; corridor centre from the floor mask")
                problems.append("no_vp_lines")
            elif vp.source == "centre":
                notes.append(
                    f"{name} camera: no vanishing point (no lines, no floor); zones around the centre"
                )
                problems.append("no_vp_lines")
            if mask is not None:
                facts += spatial_facts(mask, name, (vp.x, vp.y), self.zone_settings, self.names)
        return facts, vps, notes, problems, seg_ms, (self.clock() - t) * 1000.0

    def _read_text(self, usable: _Usable) -> tuple[list[list[TextDetection]], list[str], float]:
        try:
            if self.settings.batch_cameras:
                found, ms = self._timed(lambda: self.ocr.read(usable.images))
            else:
                found, ms = self._timed(lambda: [self.ocr.read([i])[0] for i in usable.images])
            return found, [], ms
        except Exception as exc:  # as above: degrade to no text, say so
            return [[] for _ in usable.images], [f"ocr failed ({type(exc).__name__}: {exc})"], 0.0

    def _read_text_in_regions(
        self, usable: _Usable, masks: list[np.ndarray | None]
    ) -> tuple[list[list[TextDetection]], list[str], float]:
        """OCR inside the masks' signboard/poster regions; a camera without a mask is read whole."""
        try:
            t = self.clock()
            # boxes in the full-size image's pixels, whatever size the masks were made at
            regions = [
                text_regions(m, image_size=im.shape[:2]) if m is not None else []
                for m, im in zip(masks, usable.images, strict=True)
            ]
            found = read_in_regions(self.ocr, usable.images, regions)
            whole = [i for i, m in enumerate(masks) if m is None]
            if whole:
                read = self.ocr.read([usable.images[i] for i in whole])
                for i, detections in zip(whole, read, strict=True):
                    found[i] = detections
            return found, [], (self.clock() - t) * 1000.0
        except Exception as exc:  # as in _read_text
            return [[] for _ in usable.images], [f"ocr failed ({type(exc).__name__}: {exc})"], 0.0

    def _segment_then_read(
        self, usable: _Usable
    ) -> tuple[
        tuple[list[SpatialFact], dict[CameraName, VanishingPoint], list[str], list[str], float, float],
        tuple[list[list[TextDetection]], list[str], float],
    ]:
        """ocr_regions = segmentation: OCR needs the masks, so it follows segmentation and runs
        beside the (cheap) vanishing points and zones instead of beside segmentation."""
        masks, notes, problems, seg_ms = self._segment(usable)
        zoned, read = self._run(
            [
                lambda: self._zone(usable, masks, notes, problems, seg_ms),
                lambda: self._read_text_in_regions(usable, masks),
            ]
        )
        return zoned, read

    def _signs_again(self, image: np.ndarray, detections: list[TextDetection]) -> list[TextDetection]:
        """One image's OCR lines with leaning signs read again level, then drawn arrows read."""
        if self.settings.reread_slanted:
            detections = reread_slanted(image, detections, self.ocr)
        if self.settings.read_drawn_arrows:
            detections = with_drawn_arrows(image, detections)
        return detections

    def _describe_key_frame(
        self,
        frames: FrameSet,
        usable: _Usable,
        encodings: list[Encoding],
        goal_text: str | None,
        latency: dict[str, float],
        started: float,
    ) -> SceneDescription:
        if self.settings.ocr_regions == "segmentation":
            zoned, read = self._segment_then_read(usable)
        else:
            zoned, read = self._run([lambda: self._segment_and_zone(usable), lambda: self._read_text(usable)])
        (facts, vps, seg_notes, seg_problems, seg_ms, zone_ms), (found, ocr_notes, ocr_ms) = zoned, read
        if not ocr_notes and (self.settings.reread_slanted or self.settings.read_drawn_arrows):
            t = self.clock()
            found = [self._signs_again(image, dets) for image, dets in zip(usable.images, found, strict=True)]
            ocr_ms += (self.clock() - t) * 1000.0
        usable.problems += seg_problems + (["ocr_error"] if ocr_notes else [])
        latency.update(segmentation=seg_ms, vp_zones=zone_ms, ocr=ocr_ms)
        t = self.clock()
        texts: list[OcrText] = []
        for name, image, detections in zip(usable.names, usable.images, found, strict=True):
            h, w = image.shape[:2]
            vp = vps[name]
            for d in detections:
                cx, cy = (d.box[0] + d.box[2]) / 2.0 * w, (d.box[1] + d.box[3]) / 2.0 * h
                side, region = locate(cx, cy, h, w, (vp.x, vp.y), self.zone_settings)
                texts.append(
                    OcrText(
                        text=d.text, camera=name, box=d.box, confidence=d.confidence, side=side, region=region
                    )
                )
        similarity = None
        if goal_text:
            similarity = self.encoder.goal_similarity(encodings, goal_text)
        latency["description"] = (self.clock() - t) * 1000.0
        latency["total"] = (self.clock() - started) * 1000.0
        return describe(
            seq=frames.seq,
            stamp=frames.stamp,
            facts=facts,
            texts=texts,
            vanishing_points={name: (vp.x, vp.y) for name, vp in vps.items()},
            goal_similarity=similarity,
            latency_ms=latency,
            notes=usable.notes + seg_notes + ocr_notes,
        )
