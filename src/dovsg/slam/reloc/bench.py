"""``dovsg bench reloc``: relocalise held-out frames of a posed scan against keyframes of it.

Keyframes (map frames) keep their ground-truth poses; each query is relocalised from its colour,
depth and intrinsics alone and compared with its ground-truth pose. A query "overlaps" the map
when at least ``OVERLAP_MIN_FRACTION`` of its valid pixels land within ``OVERLAP_DISTANCE_M`` of a
map point under the ground-truth pose: only those can be expected to relocalise.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.geometry.camera import backproject
from dovsg.geometry.transforms import rotation_angle_deg
from dovsg.slam.reloc.database import KeyframeDatabase
from dovsg.slam.reloc.relocaliser import FeatureRelocaliser
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)

OVERLAP_DISTANCE_M = 0.05
OVERLAP_MIN_FRACTION = 0.3
OVERLAP_PIXEL_STRIDE = 4


def overlap_fraction(frame: RGBDFrame, map_points: Any, cfg: RelocConfig) -> float:
    """Share of the frame's valid pixels within 5 cm of a map point (``map_points``: cKDTree)."""
    assert frame.pose is not None
    keep = np.zeros(frame.depth.shape, dtype=bool)
    keep[::OVERLAP_PIXEL_STRIDE, ::OVERLAP_PIXEL_STRIDE] = True
    keep &= frame.depth <= cfg.depth_max_m
    pts, _ = backproject(frame.depth, frame.intrinsics, mask=keep, pose=frame.pose)
    if len(pts) == 0:
        return 0.0
    dist, _ = map_points.query(pts, k=1, distance_upper_bound=OVERLAP_DISTANCE_M)
    return float(np.mean(np.isfinite(dist)))


def pose_errors(estimate: NDArray[Any], truth: NDArray[Any]) -> tuple[float, float]:
    return float(np.linalg.norm(estimate[:3, 3] - truth[:3, 3])), rotation_angle_deg(
        estimate, truth
    )


def ground_truth_drift(reloc: FeatureRelocaliser, frame: RGBDFrame) -> tuple[float, float]:
    """How far the ICP refinement moves a query's *ground-truth* pose (metres, degrees).

    Started at the truth, against the keyframes that see most of the view, the refinement
    should stay put; where it moves, the map's geometry and the query's ground truth disagree
    (the dataset's poses carry tracking drift), and no method refining against the map can
    score better than that drift.
    """
    from dovsg.slam.reloc.icp import multiscale_coloured_icp

    assert frame.pose is not None
    truth = frame.pose
    view = frame.with_pose(None)
    db = reloc.database
    coarsest = int(np.argmax(db.voxel_sizes_m))
    near = np.argsort(np.linalg.norm(db.poses[:, :3, 3] - truth[:3, 3], axis=1))[:10]
    seen = [
        int(reloc.visible_in_views(db.cloud([int(k)], coarsest).xyz, [view], truth).sum())
        for k in near
    ]
    kfs = [int(near[i]) for i in np.argsort(seen)[::-1][: int(reloc.cfg.icp_keyframes)]]
    src_xyz, src_rgb = reloc.source_points([view])
    icp = multiscale_coloured_icp(
        src_xyz,
        src_rgb,
        lambda s: db.cloud(kfs, s),
        truth,
        reloc.cfg,
        crop=lambda xyz, pose: reloc.visible_in_views(xyz, [view], pose),
    )
    return (float("nan"), float("nan")) if icp is None else pose_errors(icp.base_pose, truth)


def run_reloc_benchmark(
    map_frames: Sequence[RGBDFrame],
    query_frames: Callable[[], Any],
    cfg: RelocConfig,
    gt_drift_every: int = 0,
) -> dict[str, Any]:
    """Build the keyframe memory, relocalise every query, and summarise.

    ``query_frames()`` yields posed frames one at a time (the reader decodes them lazily);
    their poses are used only to score, and every ``gt_drift_every``-th query (0: none) to
    measure :func:`ground_truth_drift` (not timed).
    """
    from scipy.spatial import cKDTree

    t0 = time.perf_counter()
    db = KeyframeDatabase.build(map_frames, cfg)
    build_s = time.perf_counter() - t0
    finest = int(np.argmin(db.voxel_sizes_m))
    tree = cKDTree(db.cloud(range(len(db)), finest).xyz)
    reloc = FeatureRelocaliser(db, cfg)
    rows: list[dict[str, Any]] = []
    seconds: list[float] = []
    for frame in query_frames():
        if frame.pose is None:
            raise ValueError(f"query {frame.frame_id} has no ground-truth pose to score against")
        truth = frame.pose
        overlap = overlap_fraction(frame, tree, cfg)
        t = time.perf_counter()
        result = reloc.relocalise([frame.with_pose(None)])
        seconds.append(time.perf_counter() - t)
        row: dict[str, Any] = {
            "frame": frame.frame_id,
            "overlap": round(overlap, 4),
            "ok": result.ok,
            "seconds": round(seconds[-1], 4),
            "timings_s": {k: round(v, 4) for k, v in result.timings_s.items()},
        }
        if result.ok and result.base_pose is not None and result.confidence is not None:
            te, re = pose_errors(result.base_pose, truth)
            c = result.confidence
            row.update(trans_m=te, rot_deg=re, inliers=c.inliers, fitness=c.fitness, rmse=c.rmse)
            row["verified_inliers"] = c.verified_inliers
        elif result.failure is not None:
            row["failure"] = result.failure.reason.value
        row["success"] = bool(
            result.ok
            and row["trans_m"] < cfg.max_translation_error_m
            and row["rot_deg"] < cfg.max_rotation_error_deg
        )
        if gt_drift_every and len(rows) % gt_drift_every == 0:
            row["gt_drift_m"], row["gt_drift_deg"] = ground_truth_drift(reloc, frame)
        log.info("%s", row)
        rows.append(row)
    return summarise(rows, seconds, build_s, len(db), db.nbytes())


def summarise(
    rows: list[dict[str, Any]], seconds: list[float], build_s: float, n_keyframes: int, nbytes: int
) -> dict[str, Any]:
    n = len(rows)
    overlapping = [r for r in rows if r["overlap"] >= OVERLAP_MIN_FRACTION]
    ok = [r for r in rows if r["ok"]]
    # a failed query counts as an infinite error in the medians: refusing is not being right
    trans = [r.get("trans_m", float("inf")) for r in rows]
    rot = [r.get("rot_deg", float("inf")) for r in rows]
    failures: dict[str, int] = {}
    for r in rows:
        if "failure" in r:
            failures[r["failure"]] = failures.get(r["failure"], 0) + 1
    wrong = [r for r in ok if not r["success"]]
    drift = [r["gt_drift_m"] for r in rows if np.isfinite(r.get("gt_drift_m", np.nan))]
    return {
        "queries": n,
        "queries_overlapping": len(overlapping),
        "success_rate": sum(r["success"] for r in rows) / n if n else 0.0,
        "success_rate_overlapping": (
            sum(r["success"] for r in overlapping) / len(overlapping) if overlapping else 0.0
        ),
        "median_trans_m": float(np.median(trans)) if n else None,
        "median_rot_deg": float(np.median(rot)) if n else None,
        "median_trans_m_returned": float(np.median([r["trans_m"] for r in ok])) if ok else None,
        "median_rot_deg_returned": float(np.median([r["rot_deg"] for r in ok])) if ok else None,
        "returned_rate": len(ok) / n if n else 0.0,
        "wrong_returned": len(wrong),
        "refused": failures,
        "seconds_per_query": float(np.mean(seconds)) if seconds else None,
        "seconds_per_query_max": float(np.max(seconds)) if seconds else None,
        "gt_drift_queries": len(drift),
        "gt_drift_median_m": float(np.median(drift)) if drift else None,
        "gt_drift_over_5cm": float(np.mean(np.asarray(drift) >= 0.05)) if drift else None,
        "build_seconds": build_s,
        "keyframes": n_keyframes,
        "memory_mb": nbytes / 1e6,
        "per_query": rows,
    }


def markdown(results: dict[str, Any], command: str = "") -> str:
    from dovsg.eval.benchio import markdown_table

    r = results
    head = "# Relocalisation (7-Scenes style: map keyframes with GT poses, queries from RGB-D)\n\n"
    if command:
        head += f"`{command}`\n\n"
    summary = markdown_table(
        ["metric", "value"],
        [
            ["queries (overlapping the map)", f"{r['queries']} ({r['queries_overlapping']})"],
            ["success rate (< 5 cm, < 5 deg)", r["success_rate"]],
            ["success rate, overlapping queries", r["success_rate_overlapping"]],
            ["median translation error (failures = inf) [m]", r["median_trans_m"]],
            ["median rotation error (failures = inf) [deg]", r["median_rot_deg"]],
            ["median translation error of returned poses [m]", r["median_trans_m_returned"]],
            ["median rotation error of returned poses [deg]", r["median_rot_deg_returned"]],
            ["returned a pose", r["returned_rate"]],
            ["returned but wrong (>= 5 cm or 5 deg)", r["wrong_returned"]],
            ["refused, by reason", ", ".join(f"{k}: {v}" for k, v in r["refused"].items()) or "-"],
            [
                "seconds per query (mean / max)",
                f"{r['seconds_per_query']:.3f} / {r['seconds_per_query_max']:.3f}",
            ],
            [
                "ICP started at the ground truth moves it by (median m, share >= 5 cm, queries)",
                f"{r['gt_drift_median_m']:.4f}, {r['gt_drift_over_5cm']:.2f}, "
                f"{r['gt_drift_queries']}"
                if r["gt_drift_queries"]
                else "not measured",
            ],
            [
                "keyframes / memory [MB] / build [s]",
                f"{r['keyframes']} / {r['memory_mb']:.1f} / {r['build_seconds']:.1f}",
            ],
        ],
    )
    return head + summary
