"""``dovsg bench odometry``: ATE, speed and memory of pose estimation against ground truth."""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from dovsg.config import OdometryConfig
from dovsg.errors import DovsgError
from dovsg.eval.benchio import peak_rss_mb
from dovsg.io.base import DatasetReader, FrameSelection
from dovsg.slam.evaluate import absolute_trajectory_error
from dovsg.slam.tracker import track


def _run(
    reader: DatasetReader, indices: list[int], cfg: OdometryConfig, mode: str
) -> dict[str, Any]:
    gt = np.array([reader.frame(i).pose for i in indices])
    start = time.perf_counter()
    traj = track((reader.frame(i) for i in indices), cfg, mode=mode)
    elapsed = time.perf_counter() - start
    err = absolute_trajectory_error(traj.poses, gt)
    return {
        "ate_rmse_m": err.ate_rmse_m,
        "ate_median_m": err.ate_median_m,
        "ate_max_m": err.ate_max_m,
        "fps": len(indices) / elapsed,
        "seconds": elapsed,
        "keyframes": len(traj.keyframes),
        "loop_edges": traj.loop_edges,
        "tracking_failures": traj.tracking_failures,
    }


def run_odometry_bench(
    reader: DatasetReader,
    selection: str,
    cfg: OdometryConfig,
    baseline: bool = True,
) -> dict[str, Any]:
    """The full method and (optionally) plain frame-to-frame odometry on the same frames.

    The baseline runs at full resolution like the number the issue quotes (7.2 cm, 2.2 fps).
    ``peak_rss_mb`` is the process peak after the method's run (the baseline runs after it).
    Frame reading (JPEG/PNG decoding) counts in the time: it is part of the cost per frame.
    """
    if not reader.has_poses:
        raise DovsgError(f"{reader.root}: the odometry benchmark needs ground-truth poses")
    indices = list(FrameSelection.parse(selection).indices(len(reader)))
    if len(indices) < 3:
        raise DovsgError(f"frame range {selection!r} selects {len(indices)} frames; need >= 3")
    method = _run(reader, indices, cfg, "keyframe")
    results: dict[str, Any] = {
        "frames": len(indices),
        "selection": selection,
        "dataset": str(reader.root),
        "ate_rmse_m": method["ate_rmse_m"],
        "fps": method["fps"],
        "peak_rss_mb": peak_rss_mb(),
        "method": method,
    }
    if baseline:
        base = _run(reader, indices, replace(cfg, image_scale=1.0), "frame")
        results["baseline_frame_to_frame"] = base
        results["ate_ratio_vs_baseline"] = method["ate_rmse_m"] / base["ate_rmse_m"]
        results["fps_ratio_vs_baseline"] = method["fps"] / base["fps"]
    return results


def odometry_markdown(results: dict[str, Any]) -> str:
    from dovsg.eval.benchio import markdown_table

    rows = [["keyframes + loop closure (ours)", results["method"]]]
    if "baseline_frame_to_frame" in results:
        rows.append(["frame-to-frame hybrid (baseline)", results["baseline_frame_to_frame"]])
    table = markdown_table(
        ["method", "ATE RMSE (cm)", "median (cm)", "fps", "keyframes", "loop edges", "lost"],
        [
            [
                name,
                r["ate_rmse_m"] * 100,
                r["ate_median_m"] * 100,
                r["fps"],
                r["keyframes"],
                r["loop_edges"],
                r["tracking_failures"],
            ]
            for name, r in rows
        ],
    )
    return (
        f"# Odometry: {results['dataset']} frames {results['selection']} "
        f"({results['frames']} frames)\n\n{table}\npeak RSS {results['peak_rss_mb']:.0f} MB\n"
    )
