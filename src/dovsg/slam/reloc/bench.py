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
from dovsg.slam.reloc.registration import ColourCalibration, register_colour_to_depth
from dovsg.slam.reloc.relocaliser import FeatureRelocaliser
from dovsg.types import Pose, RGBDFrame

log = logging.getLogger(__name__)

OVERLAP_DISTANCE_M = 0.05
OVERLAP_MIN_FRACTION = 0.3
OVERLAP_PIXEL_STRIDE = 4
# a ground truth within this of the map-consistent pose can score a 5 cm success fairly
GT_CONSISTENT_M = 0.03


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


REFERENCE_DISTANCES_M = (0.05, 0.02, 0.01)  # coarse-to-fine correspondence gates
REFERENCE_ITERATIONS = 40


def map_reference_pose(frame: RGBDFrame, target: Any, cfg: RelocConfig) -> Pose:
    """The pose the map's geometry supports next to the ground truth.

    Point-to-plane ICP (depth only, no colour) of the query against *all* keyframe points,
    started at the ground-truth pose. 7-Scenes poses come from KinectFusion: where its
    tracking drifted away from the part of the scan the keyframes cover, this optimum lies
    centimetres from the ground truth (it is the same optimum from starts 3 cm apart, so it
    is not ICP sliding), and no method registering to the map can land closer than it.
    ``target``: an Open3D cloud with normals.
    """
    import open3d as o3d

    assert frame.pose is not None
    reg = o3d.pipelines.registration
    keep = np.zeros(frame.depth.shape, dtype=bool)
    keep[::OVERLAP_PIXEL_STRIDE, ::OVERLAP_PIXEL_STRIDE] = True
    keep &= frame.depth <= cfg.depth_max_m
    pts, _ = backproject(frame.depth, frame.intrinsics, mask=keep)
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pose = np.asarray(frame.pose, dtype=np.float64).copy()
    # Open3D builds a k-d tree of the whole target per call: crop to what the view can reach
    world = pts @ pose[:3, :3].T + pose[:3, 3]
    margin = 2 * REFERENCE_DISTANCES_M[0]
    target = target.crop(
        o3d.geometry.AxisAlignedBoundingBox(world.min(axis=0) - margin, world.max(axis=0) + margin)
    )
    for dist in REFERENCE_DISTANCES_M:
        pose = np.asarray(
            reg.registration_icp(
                source,
                target,
                dist,
                pose,
                reg.TransformationEstimationPointToPlane(),
                reg.ICPConvergenceCriteria(max_iteration=REFERENCE_ITERATIONS),
            ).transformation
        )
    return pose


def _target_cloud(db: KeyframeDatabase) -> Any:
    import open3d as o3d

    finest = int(np.argmin(db.voxel_sizes_m))
    cloud = db.cloud(range(len(db)), finest)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.xyz.astype(np.float64)))
    pcd.normals = o3d.utility.Vector3dVector(cloud.normals.astype(np.float64))
    # keyframes overlap: one point per finest voxel (normals averaged, then re-normalised)
    pcd = pcd.voxel_down_sample(db.voxel_sizes_m[finest])
    return pcd.normalize_normals()


def run_reloc_benchmark(
    map_frames: Sequence[RGBDFrame],
    query_frames: Callable[[], Any],
    cfg: RelocConfig,
    reference_every: int = 1,
    calibration: ColourCalibration | None = None,
) -> dict[str, Any]:
    """Build the keyframe memory, relocalise every query, and summarise.

    ``query_frames()`` yields posed frames one at a time (the reader decodes them lazily);
    their poses are used only to score, and every ``reference_every``-th query (0: none) is
    also scored against :func:`map_reference_pose` (not timed). With ``calibration``, every
    frame's colour is first registered to its depth camera (not timed: a sensor driver's job).
    """
    from scipy.spatial import cKDTree

    def prepared(frame: RGBDFrame) -> RGBDFrame:
        return frame if calibration is None else register_colour_to_depth(frame, calibration)

    t0 = time.perf_counter()
    db = KeyframeDatabase.build([prepared(f) for f in map_frames], cfg)
    build_s = time.perf_counter() - t0
    finest = int(np.argmin(db.voxel_sizes_m))
    tree = cKDTree(db.cloud(range(len(db)), finest).xyz)
    target = _target_cloud(db) if reference_every else None
    reloc = FeatureRelocaliser(db, cfg)
    rows: list[dict[str, Any]] = []
    seconds: list[float] = []
    for raw in query_frames():
        if raw.pose is None:
            raise ValueError(f"query {raw.frame_id} has no ground-truth pose to score against")
        frame = prepared(raw)
        truth = frame.pose
        assert truth is not None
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
        reference = None
        if target is not None and len(rows) % reference_every == 0:
            reference = map_reference_pose(frame, target, cfg)
            row["gt_drift_m"], row["gt_drift_deg"] = pose_errors(reference, truth)
        if result.ok and result.base_pose is not None and result.confidence is not None:
            te, re = pose_errors(result.base_pose, truth)
            c = result.confidence
            row.update(trans_m=te, rot_deg=re, inliers=c.inliers, fitness=c.fitness, rmse=c.rmse)
            row["verified_inliers"] = c.verified_inliers
            if reference is not None:
                row["ref_trans_m"], row["ref_rot_deg"] = pose_errors(result.base_pose, reference)
        elif result.failure is not None:
            row["failure"] = result.failure.reason.value
        row["success"] = _within(row, "trans_m", "rot_deg", cfg)
        if reference is not None:
            row["success_ref"] = _within(row, "ref_trans_m", "ref_rot_deg", cfg)
        log.info("%s", row)
        rows.append(row)
    out = summarise(rows, seconds, build_s, len(db), db.nbytes())
    out["colour_registration"] = "none" if calibration is None else "depth camera"
    return out


def _within(row: dict[str, Any], trans: str, rot: str, cfg: RelocConfig) -> bool:
    return bool(
        row["ok"]
        and row[trans] < cfg.max_translation_error_m
        and row[rot] < cfg.max_rotation_error_deg
    )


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
    refd = [r for r in rows if "success_ref" in r]
    drift = np.asarray([r["gt_drift_m"] for r in refd])
    consistent = [r for r in refd if r["gt_drift_m"] < GT_CONSISTENT_M]
    ref_trans = [r.get("ref_trans_m", float("inf")) for r in refd]

    def rate(subset: list[dict[str, Any]], key: str = "success") -> float | None:
        return sum(r[key] for r in subset) / len(subset) if subset else None

    return {
        "queries": n,
        "queries_overlapping": len(overlapping),
        "success_rate": rate(rows) or 0.0,
        "success_rate_overlapping": rate(overlapping) or 0.0,
        "median_trans_m": float(np.median(trans)) if n else None,
        "median_rot_deg": float(np.median(rot)) if n else None,
        "median_trans_m_returned": float(np.median([r["trans_m"] for r in ok])) if ok else None,
        "median_rot_deg_returned": float(np.median([r["rot_deg"] for r in ok])) if ok else None,
        "returned_rate": len(ok) / n if n else 0.0,
        "wrong_returned": len(wrong),
        "refused": failures,
        "seconds_per_query": float(np.mean(seconds)) if seconds else None,
        "seconds_per_query_median": float(np.median(seconds)) if seconds else None,
        "seconds_per_query_max": float(np.max(seconds)) if seconds else None,
        "gt_drift_queries": len(refd),
        "gt_drift_median_m": float(np.median(drift)) if len(drift) else None,
        "gt_drift_over_5cm": float(np.mean(drift >= 0.05)) if len(drift) else None,
        "queries_gt_consistent": len(consistent),
        "success_rate_gt_consistent": rate(consistent),
        "success_rate_vs_reference": rate(refd, "success_ref"),
        "success_rate_overlapping_vs_reference": rate(
            [r for r in refd if r["overlap"] >= OVERLAP_MIN_FRACTION], "success_ref"
        ),
        "median_trans_m_vs_reference": float(np.median(ref_trans)) if refd else None,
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
                "seconds per query (mean / median / max)",
                f"{r['seconds_per_query']:.3f} / {r.get('seconds_per_query_median', 0):.3f} / "
                f"{r['seconds_per_query_max']:.3f}",
            ],
            ["colour registered to the depth camera", r.get("colour_registration", "none")],
            [
                "map-consistent reference vs GT: median [m], share >= 5 cm (queries)",
                f"{r['gt_drift_median_m']:.4f}, {r['gt_drift_over_5cm']:.2f} "
                f"({r['gt_drift_queries']})"
                if r["gt_drift_queries"]
                else "not measured",
            ],
            [
                f"success on queries whose GT is within {GT_CONSISTENT_M * 100:.0f} cm of the "
                "reference (queries)",
                f"{_fmt(r.get('success_rate_gt_consistent'))} ({r.get('queries_gt_consistent')})",
            ],
            [
                "success vs the reference: all / overlapping; median translation [m]",
                f"{_fmt(r.get('success_rate_vs_reference'))} / "
                f"{_fmt(r.get('success_rate_overlapping_vs_reference'))}; "
                f"{_fmt(r.get('median_trans_m_vs_reference'))}",
            ],
            [
                "keyframes / memory [MB] / build [s]",
                f"{r['keyframes']} / {r['memory_mb']:.1f} / {r['build_seconds']:.1f}",
            ],
        ],
    )
    return head + summary


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"
