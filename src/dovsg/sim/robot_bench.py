"""``dovsg bench robot``: odometry drift statistics and the simulated robot's speed.

Drift: many seeded robots drive the same commands (1 m straight, 3 m straight, a 2 m x 1 m
loop); the gap between the reported and the true end pose, RMS over seeds. Speed: swept
collision checks per metre of path, IK solves, observation captures (9 views) at two
resolutions, and the scripted pick-and-place end to end, with its success rate over seeds
(each seed drifts differently, so the robot stops at a different place each time). Closed
loop: how far the relocaliser brings the drifted base pose back.
"""

from __future__ import annotations

import copy
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.eval.benchio import bench_document, markdown_table, peak_rss_mb, write_bench
from dovsg.robot.base_motion import (
    DriftModel,
    DriftParams,
    Waypoint,
    end_pose,
    plan_waypoints,
    wrap,
)

PATHS: dict[str, list[Waypoint]] = {
    "straight 1 m": [Waypoint(1.0, 0.0)],
    "straight 3 m": [Waypoint(3.0, 0.0)],
    "loop 2 m x 1 m (6 m)": [
        Waypoint(2.0, 0.0),
        Waypoint(2.0, 1.0),
        Waypoint(0.0, 1.0),
        Waypoint(0.0, 0.0, 0.0),
    ],
}


def drift_statistics(cfg: Config, seeds: int) -> list[dict[str, Any]]:
    rc = cfg.robot
    params = DriftParams(
        rc.drift_translation_per_m,
        rc.drift_heading_deg_per_m,
        rc.drift_turn_fraction,
        rc.drift_systematic_share,
    )
    rows = []
    for name, wps in PATHS.items():
        motions = plan_waypoints((0.0, 0.0, 0.0), wps)
        length = sum(m.amount for m in motions if m.kind != "turn")
        pos, head = [], []
        for seed in range(seeds):
            model = DriftModel(params, seed)
            est = true = (0.0, 0.0, 0.0)
            for m in motions:
                est = end_pose(est, m)
                true = end_pose(true, model.executed(m))
            pos.append(np.hypot(est[0] - true[0], est[1] - true[1]))
            head.append(abs(np.degrees(wrap(est[2] - true[2]))))
        rms_p = float(np.sqrt(np.mean(np.square(pos))))
        rms_h = float(np.sqrt(np.mean(np.square(head))))
        rows.append(
            {
                "path": name,
                "length_m": round(length, 3),
                "rms_position_error_m": round(rms_p, 4),
                "rms_heading_error_deg": round(rms_h, 3),
                "p95_position_error_m": round(float(np.percentile(pos, 95)), 4),
                "position_error_per_m": round(rms_p / length, 4),
            }
        )
    return rows


def robot_speed(cfg: Config, seeds: int) -> dict[str, Any]:
    from dovsg.sim.robot_demo import START, pick_and_place, pick_place_world
    from dovsg.sim.sim_robot import SimRobot, gripper_down_pose
    from dovsg.sim.world import SimWorld

    cfg = copy.deepcopy(cfg)  # the capture sizes below are changed on a copy
    out: dict[str, Any] = {}
    with SimWorld(pick_place_world()) as world:
        world.settle(cfg.sim.settle_steps)
        t = time.perf_counter()
        robot = SimRobot(world, cfg=cfg, start=(-1.2, -1.2, 0.0))
        out["robot_build_s"] = round(time.perf_counter() - t, 4)
        t = time.perf_counter()
        ok = robot.move_base([Waypoint(1.2, -1.2), Waypoint(1.2, -1.5)]).ok
        out["swept_path_ms_per_m"] = round(1000 * (time.perf_counter() - t) / 2.7, 2)
        out["swept_path_ok"] = ok
        robot.move_base([Waypoint(0.40, 0.0, 0.0)])
        targets = [
            gripper_down_pose([x, y, z], 0.0)
            for x in (0.35, 0.5)
            for y in (-0.15, 0.15)
            for z in (0.75, 0.9)
        ]
        t = time.perf_counter()
        solved = sum(robot.solve_ik(m) is not None for m in targets)
        out["ik_ms"] = round(1000 * (time.perf_counter() - t) / len(targets), 2)
        out["ik_solved"] = f"{solved}/{len(targets)}"
        with tempfile.TemporaryDirectory() as tmp:
            for w, h in ((160, 120), (640, 480)):
                cfg.robot.observation_width, cfg.robot.observation_height = w, h
                t = time.perf_counter()
                obs = robot.capture_observations(Path(tmp) / f"{w}x{h}")
                out[f"capture_9_views_{w}x{h}_s"] = round(time.perf_counter() - t, 3)
                out[f"capture_views_{w}x{h}"] = len(obs.frames)
    successes, seconds = 0, []
    for seed in range(seeds):
        with SimWorld(pick_place_world()) as world:
            world.settle(cfg.sim.settle_steps)
            robot = SimRobot(world, cfg=cfg, start=START, seed=seed)
            t = time.perf_counter()
            report = pick_and_place(robot, world)
            seconds.append(time.perf_counter() - t)
            lo, hi = world.aabb(world.instance_by_key("tray"))
            mug = world.object_pose("mug")[:3, 3]
            inside = bool(np.all(mug[:2] > lo[:2]) and np.all(mug[:2] < hi[:2]))
            successes += int(report.ok and inside)
    out["pick_place_seeds"] = seeds
    out["pick_place_success"] = successes
    out["pick_place_mean_s"] = round(float(np.mean(seconds)), 3)
    return out


def run_bench(
    cfg: Config, out: Path, *, seeds: int = 200, pick_seeds: int = 20, reloc: bool = True
) -> dict[str, Any]:
    drift = drift_statistics(cfg, seeds)
    speed = robot_speed(cfg, pick_seeds)
    loop = closed_loop_reloc(cfg) if reloc else []
    results: dict[str, Any] = {
        "drift_seeds": seeds,
        "drift": drift,
        **speed,
        "closed_loop_reloc": loop,
        "peak_rss_mb": round(peak_rss_mb(), 1),
    }
    doc = bench_document("robot", results, cfg)
    md = "# dovsg bench robot\n\n## Odometry drift (reported vs true end pose)\n\n"
    md += markdown_table(
        ["path", "length (m)", "RMS position (m)", "p95 position (m)", "RMS heading (deg)"],
        [
            [
                r["path"],
                r["length_m"],
                r["rms_position_error_m"],
                r["p95_position_error_m"],
                r["rms_heading_error_deg"],
            ]
            for r in drift
        ],
    )
    md += f"\n{seeds} seeds; drift parameters in the `robot` config section.\n\n## Speed\n\n"
    md += markdown_table(["measure", "value"], [[k, v] for k, v in speed.items()])
    if loop:
        md += "\n## Closed loop: odometry vs relocalised base pose (320x240 views)\n\n"
        md += markdown_table(
            ["stop", "odometry error (m)", "reloc ok", "reloc error (m)", "reloc error (deg)", "s"],
            [
                [
                    r["stop"],
                    r["odometry_error_m"],
                    r["reloc_ok"],
                    r.get("reloc_error_m"),
                    r.get("reloc_error_deg"),
                    r["reloc_s"],
                ]
                for r in loop
            ],
        )
    write_bench(out, doc, md)
    return doc


MAP_STOPS = [
    (-0.8, -0.6, 0.0),
    (-0.8, -0.6, 1.2),
    (0.0, -1.0, 0.6),
    (-1.2, 0.3, 0.3),
    (-1.0, 0.0, -0.8),
]
QUERY_PATH = [Waypoint(0.2, -0.9), Waypoint(-0.3, -0.2, 0.9), Waypoint(-1.0, -0.3, 0.0)]


def closed_loop_reloc(cfg: Config, width: int = 320, height: int = 240) -> list[dict[str, Any]]:
    """Odometry error vs relocalisation error of SimRobot observations.

    A mapping pass captures the nine views at a few stops and keeps their true camera poses
    (what a mapped scan provides); the robot then drives with drift, observes, and the
    feature relocaliser (``dovsg.slam.reloc``) estimates its base pose from the views,
    ``camera_to_base`` and the ``base_pose_guess`` prior.
    """
    from dovsg.io import open_dataset
    from dovsg.sim.robot_demo import pick_place_world
    from dovsg.sim.sim_robot import SimRobot
    from dovsg.sim.world import SimWorld
    from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase

    cfg = copy.deepcopy(cfg)
    cfg.robot.observation_width, cfg.robot.observation_height = width, height
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp, SimWorld(pick_place_world()) as world:
        world.settle(cfg.sim.settle_steps)
        robot = SimRobot(world, cfg=cfg, start=MAP_STOPS[0])
        keyframes = []
        for k, stop in enumerate(MAP_STOPS):
            robot.teleport(stop)
            obs = robot.capture_observations(Path(tmp) / f"map-{k}")
            keyframes += [
                f.with_pose(robot.true_base_pose() @ f.camera_to_base)
                for f in obs.frames
                if f.camera_to_base is not None
            ]
        reloc = FeatureRelocaliser(KeyframeDatabase.build(keyframes, cfg.reloc), cfg.reloc)
        robot.teleport(MAP_STOPS[0])
        for i, wp in enumerate(QUERY_PATH):
            if not robot.move_base([wp]).ok:
                continue
            robot.capture_observations(Path(tmp) / f"query-{i}")
            ds = open_dataset(Path(tmp) / f"query-{i}")
            views = [ds.frame(j) for j in range(len(ds))]
            t = time.perf_counter()
            result = reloc.relocalise(views)
            seconds = time.perf_counter() - t
            true, est = robot.true_base_pose(), robot.base_pose()
            row: dict[str, Any] = {
                "stop": i,
                "odometry_error_m": round(float(np.linalg.norm(est[:2, 3] - true[:2, 3])), 4),
                "reloc_ok": result.ok,
                "reloc_s": round(seconds, 2),
            }
            if result.ok and result.base_pose is not None:
                b = result.base_pose
                cos = (np.trace(b[:3, :3].T @ true[:3, :3]) - 1) / 2
                row["reloc_error_m"] = round(float(np.linalg.norm(b[:2, 3] - true[:2, 3])), 4)
                row["reloc_error_deg"] = round(float(np.degrees(np.arccos(np.clip(cos, -1, 1)))), 3)
            rows.append(row)
    return rows
