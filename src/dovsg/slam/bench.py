"""``dovsg bench odometry``: ATE, speed and memory of pose estimation against ground truth."""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

import numpy as np

from dovsg.config import OdometryConfig
from dovsg.errors import DovsgError
from dovsg.eval.benchio import peak_rss_mb
from dovsg.io.base import DatasetReader, FrameSelection
from dovsg.slam.baseline import frame_to_frame_legacy
from dovsg.slam.evaluate import absolute_trajectory_error
from dovsg.slam.tracker import track


def _run(root: str, fmt: str, indices: list[int], cfg: OdometryConfig, mode: str) -> dict[str, Any]:
    """One tracking run; also the body of a worker process (so it takes a path, not a reader).

    ``mode``: "keyframe" (the method) or "frame" (the legacy frame-to-frame baseline).
    """
    from dovsg.io import open_dataset

    reader = open_dataset(root, fmt)
    gt = np.array([reader.frame(i).pose for i in indices])
    load_before = os.getloadavg()[0]
    start, cpu = time.perf_counter(), time.process_time()
    run = track if mode == "keyframe" else frame_to_frame_legacy
    traj = run((reader.frame(i) for i in indices), cfg)
    elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
    err = absolute_trajectory_error(traj.poses, gt)
    return {
        "ate_rmse_m": err.ate_rmse_m,
        "ate_median_m": err.ate_median_m,
        "ate_max_m": err.ate_max_m,
        "fps": len(indices) / elapsed,
        "seconds": elapsed,
        "cpu_seconds": cpu,
        "fps_per_cpu_second": len(indices) / cpu,
        "peak_rss_mb": peak_rss_mb(),
        "keyframes": len(traj.keyframes),
        "loop_edges": traj.loop_edges,
        "place_edges": traj.place_edges,
        "keyframe_rejections": traj.keyframe_rejections,
        "tracking_failures": traj.tracking_failures,
        "load_avg_1min": [load_before, os.getloadavg()[0]],
    }


def run_odometry_bench(
    reader: DatasetReader,
    selection: str,
    cfg: OdometryConfig,
    baseline: bool = True,
    parallel: bool = False,
) -> dict[str, Any]:
    """The full method and (optionally) plain frame-to-frame odometry on the same frames.

    The baseline is Open3D's legacy hybrid odometry chained frame to frame at full resolution,
    like the number the issue quotes (7.2 cm, 2.2 fps).
    Frame reading (JPEG/PNG decoding) counts in the time: it is part of the cost per frame.
    ``parallel`` runs the two in separate processes at once (on a busy shared machine that
    halves the wait; each run's CPU seconds stay comparable, its wall-clock fps less so).
    ``peak_rss_mb`` is the peak of the process that ran the method.
    """
    if not reader.has_poses:
        raise DovsgError(f"{reader.root}: the odometry benchmark needs ground-truth poses")
    indices = list(FrameSelection.parse(selection).indices(len(reader)))
    if len(indices) < 3:
        raise DovsgError(f"frame range {selection!r} selects {len(indices)} frames; need >= 3")
    root, fmt = str(reader.root), reader.format_name
    base_cfg = replace(cfg, image_scale=1.0)
    base: dict[str, Any] | None = None
    if parallel and baseline:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=2) as pool:
            fm = pool.submit(_run, root, fmt, indices, cfg, "keyframe")
            fb = pool.submit(_run, root, fmt, indices, base_cfg, "frame")
            method, base = fm.result(), fb.result()
    else:
        method = _run(root, fmt, indices, cfg, "keyframe")
        if baseline:
            base = _run(root, fmt, indices, base_cfg, "frame")
    results: dict[str, Any] = {
        "frames": len(indices),
        "selection": selection,
        "dataset": root,
        "parallel": parallel,
        "ate_rmse_m": method["ate_rmse_m"],
        "fps": method["fps"],
        "peak_rss_mb": method["peak_rss_mb"],
        "method": method,
    }
    if base is not None:
        results["baseline_frame_to_frame"] = base
        results["ate_ratio_vs_baseline"] = method["ate_rmse_m"] / base["ate_rmse_m"]
        results["fps_ratio_vs_baseline"] = method["fps"] / base["fps"]
        results["cpu_ratio_vs_baseline"] = method["cpu_seconds"] / base["cpu_seconds"]
    return results


def odometry_markdown(results: dict[str, Any]) -> str:
    from dovsg.eval.benchio import markdown_table

    rows = [["keyframes + loop closure + pose graph (ours)", results["method"]]]
    if "baseline_frame_to_frame" in results:
        rows.append(["frame-to-frame legacy hybrid (baseline)", results["baseline_frame_to_frame"]])
    table = markdown_table(
        [
            "method",
            "ATE RMSE (cm)",
            "median (cm)",
            "fps",
            "CPU s",
            "keyframes",
            "loop edges",
            "by appearance",
            "kf rejected",
            "lost",
            "load before/after",
        ],
        [
            [
                name,
                r["ate_rmse_m"] * 100,
                r["ate_median_m"] * 100,
                r["fps"],
                r["cpu_seconds"],
                r["keyframes"],
                r["loop_edges"],
                r["place_edges"],
                r["keyframe_rejections"],
                r["tracking_failures"],
                "{:.1f} / {:.1f}".format(*r["load_avg_1min"]),
            ]
            for name, r in rows
        ],
    )
    return (
        f"# Odometry: {results['dataset']} frames {results['selection']} "
        f"({results['frames']} frames)\n\n{table}\npeak RSS {results['peak_rss_mb']:.0f} MB\n"
    )
