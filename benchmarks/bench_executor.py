"""Executor benchmark: VP analysis per front frame, the controller step, and closed-loop runs.

- VP analysis (decode-free): simulator front images of the tiny building, LSD vs HoughLinesP,
  at the analysis widths 320 and 640; VP error against the simulator's ground truth.
- Controller step: one 20 Hz control step with decisions, candidates and ranges.
- Closed loop (lockstep with the simulator, one process): Forward 20 m, CCW(90) at the
  junction, TurnBack; sim seconds per wall second, final errors.

    .venv/bin/python benchmarks/bench_executor.py [--frames 40] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import machine, markdown_table, summary_ms, write_json

from iros.camera.sim.building import make_building
from iros.camera.sim.world import CameraRig, CameraSpec, Pose, SimWorld
from iros.executor.controller import Controller, FrontObservation, Inputs
from iros.executor.core import ExecutorCore, pinhole
from iros.executor.vp_tracker import HAS_LSD, analyse_front
from iros.shared.config.executor import ExecutorSettings
from iros.shared.messages import Action, Decision, RangeReading


def poses(n: int) -> list[Pose]:
    """Along the first corridor with some heading and offset variety."""
    out = []
    for k in range(n):
        x = 1.0 + 12.0 * k / max(1, n - 1)
        out.append(Pose(x, 0.4 * math.sin(k), math.radians(15.0 * math.sin(1.7 * k))))
    return out


def bench_vp(frames: int) -> list[list[object]]:
    building = make_building("tiny")
    rows: list[list[object]] = []
    detectors = ["lsd", "hough"] if HAS_LSD else ["hough"]
    for width in (320, 640):
        height = width * 3 // 4
        rig = CameraRig((CameraSpec("front", 0.0, 90.0, width, height),))
        world = SimWorld(building, rig=rig)
        cam = rig.cameras[0]
        camera = pinhole(cam.intrinsics(), width, height)
        views = []
        for pose in poses(frames):
            world.teleport(pose)
            views.append(world.render()["front"])
        for detector in detectors:
            settings = ExecutorSettings().vp.model_copy(
                update={"detector": detector, "analysis_width": width}
            )
            times, errors, found = [], [], 0
            for view in views:
                t = time.perf_counter()
                cands = analyse_front(view.rgb, camera, settings)
                times.append(time.perf_counter() - t)
                truth = view.vanishing_point
                if truth is not None and cands:
                    found += 1
                    errors.append(
                        min(math.hypot(c.x - truth[0], c.y - truth[1]) for c in cands) / width * 100
                    )
            s = summary_ms(times)
            med_err = sorted(errors)[len(errors) // 2] if errors else float("nan")
            rows.append(
                [f"{width}x{height}", detector, s["median_ms"], s["p95_ms"], f"{found}/{len(views)}", med_err]
            )
    return rows


def bench_presets(frames: int) -> list[list[object]]:
    """VP detection along each preset's first corridor, against the simulator's ground truth."""
    from iros.camera.sim.building import PRESETS

    settings = ExecutorSettings().vp
    rig = CameraRig((CameraSpec("front", 0.0, 90.0, 320, 240),))
    cam = rig.cameras[0]
    camera = pinhole(cam.intrinsics(), cam.width, cam.height)
    rows: list[list[object]] = []
    for preset in PRESETS:
        building = make_building(preset)
        world = SimWorld(building, rig=rig)
        start = building.start_pose
        hits, seen, errors = 0, 0, []
        for k in range(frames):
            d = 0.5 * k
            pose = Pose(
                start.x + math.cos(start.yaw) * d,
                start.y + math.sin(start.yaw) * d,
                start.yaw + math.radians(10.0 * math.sin(k)),
            )
            if not building.is_free(pose.x, pose.y):
                continue
            world.teleport(pose)
            view = world.render()["front"]
            if view.vanishing_point is None:
                continue
            seen += 1
            cands = analyse_front(view.rgb, camera, settings)
            if cands:
                tx, ty = view.vanishing_point
                error = min(math.hypot(c.x - tx, c.y - ty) for c in cands) / cam.width * 100
                errors.append(error)
                hits += error < 3.0
        errors.sort()
        median = errors[len(errors) // 2] if errors else float("nan")
        rows.append([preset, f"{hits}/{seen}", median])
    return rows


def bench_step(n: int = 2000) -> list[list[object]]:
    settings = ExecutorSettings(required_services=[])
    controller = Controller(settings)
    state = controller.initial()
    from iros.executor.vp_tracker import VpCandidate

    cands = (VpCandidate(330.0, 240.0, -0.03, 0.0, 2.0, 10), VpCandidate(600.0, 240.0, -0.7, 0.0, 1.0, 5))
    times = []
    for k in range(n):
        decisions = (
            (Decision(seq=k, stamp=0.0, action=Action.parse("Forward"), source="system1"),)
            if k % 5 == 0
            else ()
        )
        inputs = Inputs(
            decisions=decisions,
            front=FrontObservation(k, cands) if k % 4 == 0 else None,
            ranges=RangeReading(stamp=0.0, ranges_m={"front": 3.0, "left": 0.8, "right": 0.7}),
            scene=True,
        )
        t = time.perf_counter()
        state = controller.step(state, inputs, k * 0.05).state
        times.append(time.perf_counter() - t)
    s = summary_ms(times)
    return [["controller step (pure)", s["median_ms"], s["p95_ms"], n]]


def closed_loop(
    pose: Pose, action: str, seconds: float, stop_x: float | None = None
) -> tuple[float, float, Pose, str]:
    settings = ExecutorSettings(required_services=[])
    core = ExecutorCore(settings)
    rig = CameraRig((CameraSpec("front", 0.0, 90.0, 320, 240),))
    world = SimWorld(make_building("tiny"), pose=pose, rig=rig)
    cam = rig.cameras[0]
    camera = pinhole(cam.intrinsics(), cam.width, cam.height)
    dt, seq, k = 0.05, 0, 0
    started = time.perf_counter()
    state = ""
    while k * dt < seconds:
        now = k * dt
        if k % 4 == 0:
            seq += 1
            core.offer_front_rgb(seq, world.render()["front"].rgb, camera, now)
            core.offer_range(world.ranges(now))
            core.offer_scene()
        if k == 1 or (action == "Forward" and k % 20 == 1):
            core.offer_decision(Decision(seq=seq, stamp=now, action=Action.parse(action), source="system1"))
        result = core.step(now)
        state = result.status.state
        world.apply(result.command)
        world.advance(dt, now + dt)
        k += 1
        if stop_x is not None and world.pose.x >= stop_x:
            break
        if action != "Forward" and state == "Hold":
            break
    return k * dt, time.perf_counter() - started, world.pose, state


def bench_closed_loop() -> list[list[object]]:
    rows: list[list[object]] = []
    sim_s, wall, pose, state = closed_loop(Pose(0.0, 0.3, math.radians(8.0)), "Forward", 120.0, stop_x=20.0)
    rows.append(
        ["Forward 20 m (start 0.3 m, 8° off)", sim_s, sim_s / wall, f"lateral {abs(pose.y):.3f} m", state]
    )
    sim_s, wall, pose, state = closed_loop(Pose(14.0, 0.0, 0.0), "CCW(90)", 20.0)
    rows.append(["CCW(90) at the junction", sim_s, sim_s / wall, f"yaw {math.degrees(pose.yaw):.1f}°", state])
    sim_s, wall, pose, state = closed_loop(Pose(8.0, 0.0, 0.0), "TurnBack", 20.0)
    yaw = math.degrees(math.atan2(math.sin(pose.yaw), math.cos(pose.yaw)))
    rows.append(["TurnBack in the corridor", sim_s, sim_s / wall, f"yaw {yaw:.1f}°", state])
    return rows


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--json")
    args = parser.parse_args()
    vp = bench_vp(args.frames)
    presets = bench_presets(20)
    step = bench_step()
    loop = bench_closed_loop()
    print(f"Executor benchmark on {machine()}\n")
    print(
        markdown_table(
            ["front image", "detector", "median ms", "p95 ms", "frames with VP", "median VP error % width"],
            vp,
        )
    )
    print()
    print(
        markdown_table(
            ["preset", "frames with a candidate within 3 % width of truth", "median error % width"], presets
        )
    )
    print()
    print(markdown_table(["what", "median ms", "p95 ms", "n"], step))
    print()
    print(markdown_table(["closed loop", "sim s", "sim s / wall s", "result", "end state"], loop))
    write_json(args.json, {"vp": vp, "presets": presets, "step": step, "closed_loop": loop})
    return 0


if __name__ == "__main__":
    sys.exit(main())
