"""Stop-pose sanity for the update (ours): re-refine each stop's relocalised pose against the
whole stored map, and refuse an update whose changes are one rigid motion of the stop.

Relocalisation refines a stop's pose by coloured ICP against the few keyframes with the most
feature inliers, with the target cropped to what the views see under the current estimate.
From a PnP or odometry pose 2-4 degrees off that crop follows the error, and ICP stops in a
local minimum (bench changes, kitchen: 0.7-3.6 deg off at fitness 0.15-0.47). Every stored
surface in view then sits a few centimetres from its observation, and the update reports the
fridge, the shelf and the cabinet "moved" at once. :func:`refine_stop` runs point-to-plane ICP
of the stop's points against every keyframe that sees their box, from coarse to fine
correspondence distances with a robust (Tukey) loss; the correction is kept only when it
makes clearly more of the stop's points land on the stored surfaces. :func:`coherent_motion`
is the last guard: several independent objects "moved" by one rigid transform is a pose
error, not a scene change.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ChangeConfig
from dovsg.geometry.camera import backproject
from dovsg.types import Pose, RGBDFrame


@dataclass(frozen=True)
class StopRefinement:
    """``correction`` (world -> world) applied to the stop's camera poses when ``adopted``."""

    correction: Pose
    fitness_before: float
    fitness_after: float
    adopted: bool
    keyframes: int
    shift_m: float = 0.0
    """How far the correction moves the centre of the stop's points."""

    def to_dict(self) -> dict[str, Any]:
        from dovsg.geometry.transforms import rotation_angle_deg

        return {
            "adopted": self.adopted,
            "fitness_before": round(self.fitness_before, 4),
            "fitness_after": round(self.fitness_after, 4),
            "correction_m": round(self.shift_m, 4),
            "correction_deg": round(rotation_angle_deg(self.correction, np.eye(4)), 3),
            "keyframes": self.keyframes,
        }


def stop_points(views: Sequence[RGBDFrame], cfg: ChangeConfig) -> NDArray[np.float64]:
    """World points of the posed views (every ``pose_refine_pixel_stride``-th pixel, valid
    depth up to ``pose_refine_depth_max_m``, outside robot/held masks)."""
    out = []
    s = int(cfg.pose_refine_pixel_stride)
    for v in views:
        if v.pose is None:
            continue
        depth = np.asarray(v.depth)
        keep = np.zeros(depth.shape, dtype=bool)
        keep[::s, ::s] = True
        keep &= ~v.excluded_mask & (depth <= cfg.pose_refine_depth_max_m)
        pts, _ = backproject(depth, v.intrinsics, mask=keep, pose=v.pose)
        out.append(pts)
    return np.concatenate(out) if out else np.zeros((0, 3))


def _cloud(xyz: NDArray[Any], normals: NDArray[Any] | None = None) -> Any:
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, dtype=np.float64)))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=np.float64))
    return pcd


def poorly_fitted(summaries: Sequence[dict[str, Any]], cfg: ChangeConfig) -> list[int]:
    """Indices of the stops whose refined pose (or relocalised one, when the correction was
    not adopted) fits the map for less than ``pose_check_min_fitness`` of their points: such a
    stop is relocalised at a wrong place (a room's mirror image: 93 deg off at 0.26), which no
    local refinement repairs. Summaries without a fitness (no refinement) never count."""
    out = []
    for k, s in enumerate(summaries):
        fit = s.get("fitness_after") if s.get("adopted") else s.get("fitness_before")
        if fit is not None and fit < cfg.pose_check_min_fitness:
            out.append(k)
    return out


def keyframes_in_box(
    database: Any, scale: int, lo: NDArray[np.float64], hi: NDArray[np.float64], need: int
) -> list[int]:
    """The keyframes with at least ``need`` stored points at ``scale`` inside [lo, hi].

    With the index's ``cloud_sizes`` all keyframes are tested on one concatenated cloud: one
    call per keyframe cost 0.35 s a stop on a 405-keyframe map, growing with the map (ours)."""
    n = len(database)
    sizes = getattr(database, "cloud_sizes", None)
    if sizes is None:
        return [
            k
            for k in range(n)
            if int(_inside(database.cloud([k], scale).xyz, lo, hi).sum()) >= need
        ]
    counts = np.asarray(sizes(scale), dtype=np.int64)
    if n == 0 or int(counts.sum()) == 0:
        return []
    inside = _inside(database.cloud(range(n), scale).xyz, lo, hi)
    ends = np.cumsum(counts)
    before = np.concatenate([[0], np.cumsum(inside, dtype=np.int64)])
    per_kf = before[ends] - before[ends - counts]
    return np.flatnonzero(per_kf >= need).tolist()


def _inside(xyz: NDArray[Any], lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[Any]:
    return np.all((xyz >= lo) & (xyz <= hi), axis=1)


def refine_stop(
    views: Sequence[RGBDFrame], database: Any, cfg: ChangeConfig
) -> StopRefinement | None:
    """Point-to-plane ICP of one stop's posed views against the stored keyframe clouds.

    ``database`` offers ``len()``, ``voxel_sizes_m`` and ``cloud(keyframes, scale)`` (the
    relocalisation index). None when the stop or the map gives too few points.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    pts = stop_points(views, cfg)
    if len(pts) < 100 or len(database) == 0:
        return None
    sizes = [float(v) for v in database.voxel_sizes_m]
    source = _cloud(pts).voxel_down_sample(float(cfg.pose_refine_source_voxel_m))
    n = len(source.points)
    if n > cfg.pose_refine_source_points:  # seeded: the same stop gives the same pose
        keep = np.random.default_rng(0).choice(n, cfg.pose_refine_source_points, replace=False)
        source = source.select_by_index(np.sort(keep).tolist())
    src = np.asarray(source.points)
    lo = src.min(axis=0) - cfg.pose_refine_box_margin_m
    hi = src.max(axis=0) + cfg.pose_refine_box_margin_m
    kfs = keyframes_in_box(database, int(np.argmax(sizes)), lo, hi, cfg.pose_refine_min_kf_points)
    if not kfs:
        return None
    targets: dict[int, Any] = {}

    def target(scale: int) -> Any:
        if scale not in targets:
            c = database.cloud(kfs, scale)
            inside = _inside(c.xyz, lo, hi)
            t = _cloud(c.xyz[inside], c.normals[inside]).voxel_down_sample(sizes[scale])
            t.normalize_normals()
            targets[scale] = t
        return targets[scale]

    dists = [float(d) for d in cfg.pose_refine_distances_m]
    scales = [min(int(s), len(sizes) - 1) for s in cfg.pose_refine_scales]
    final = target(scales[-1])
    if len(final.points) < 100:
        return None
    before = float(reg.evaluate_registration(source, final, dists[-1], np.eye(4)).fitness)
    corr = np.eye(4)
    for dist, scale in zip(dists, scales, strict=True):
        result = reg.registration_icp(
            source,
            target(scale),
            dist,
            corr,
            reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=dist)),
            reg.ICPConvergenceCriteria(max_iteration=int(cfg.pose_refine_iterations)),
        )
        corr = np.asarray(result.transformation, dtype=np.float64)
    after = float(reg.evaluate_registration(source, final, dists[-1], corr).fitness)
    from dovsg.geometry.transforms import rotation_angle_deg

    # the shift the correction gives the stop's points (its translation alone is measured at
    # the world origin, metres away)
    centre = src.mean(axis=0)
    shift = float(np.linalg.norm(corr[:3, :3] @ centre + corr[:3, 3] - centre))
    sane = (
        shift <= cfg.pose_refine_max_correction_m
        and rotation_angle_deg(corr, np.eye(4)) <= cfg.pose_refine_max_correction_deg
    )
    adopted = sane and after - before >= cfg.pose_refine_min_gain
    return StopRefinement(corr, before, after, adopted, len(kfs), shift)


def refine_stops(
    posed: Sequence[RGBDFrame], counts: Sequence[int], database: Any, cfg: ChangeConfig
) -> tuple[list[RGBDFrame], list[dict[str, Any]]]:
    """:func:`refine_stop` per stop (``counts``: the number of views of each, in order): the
    views with the adopted corrections applied, and one summary per stop."""
    if sum(counts) != len(posed):
        raise ValueError(f"{len(posed)} views for stops of {list(counts)} views")
    out: list[RGBDFrame] = []
    summaries: list[dict[str, Any]] = []
    start = 0
    for n in counts:
        views = list(posed[start : start + n])
        start += n
        ref = refine_stop(views, database, cfg)
        summaries.append(ref.to_dict() if ref is not None else {"adopted": False})
        if ref is not None and ref.adopted:
            views = [replace(v, pose=ref.correction @ np.asarray(v.pose)) for v in views]
        out += views
    return out, summaries


def fit_of(summary: dict[str, Any]) -> float | None:
    """The fitness a stop ends with: after the correction when adopted, before otherwise."""
    return summary.get("fitness_after") if summary.get("adopted") else summary.get("fitness_before")


def from_odometry(
    views: Sequence[RGBDFrame], database: Any, cfg: ChangeConfig
) -> tuple[list[RGBDFrame], dict[str, Any]] | None:
    """The stop posed from its odometry guess (``base_pose_guess`` x ``camera_to_base``) and
    refined (ours); None without a guess or when the result fits the map for less than
    ``pose_check_min_fitness``.

    Relocalisation put 3 of 156 bench stops at the room's mirror image (25-93 deg off, fitness
    0.26-0.51 against the map) and failed one outright, while their odometry was 4.5-13 cm and
    0.8-3.9 deg off: refined from there, a stop that then fits the map as well as a correctly
    relocalised one (the same ``pose_check_min_fitness``, far stricter than relocalisation's
    ICP fitness) is posed by it instead of refusing the update."""
    from dovsg.slam.reloc.views import base_prior, camera_to_base

    base = base_prior(views, None)
    if base is None:
        return None
    guessed = [v.with_pose(base @ camera_to_base(v)) for v in views]
    ref = refine_stop(guessed, database, cfg)
    if ref is None:
        return None
    summary = {**ref.to_dict(), "from_odometry": True}
    fit = fit_of(summary)
    if fit is None or fit < cfg.pose_check_min_fitness:
        return None
    if ref.adopted:
        guessed = [replace(v, pose=ref.correction @ np.asarray(v.pose)) for v in guessed]
    return guessed, summary


def coherent_motion(
    moves: Sequence[tuple[str, Sequence[float], Sequence[float]]], cfg: ChangeConfig
) -> dict[str, Any] | None:
    """Evidence that ``moves`` (object, old centroid, new centroid) are one rigid motion.

    Returns None unless at least ``pose_check_min_moved`` objects moved, each by at most
    ``pose_check_max_shift_m``, and one rigid transform (Kabsch) carries every old centroid
    to its new one within ``pose_check_residual_m``: independent objects do not move together
    by a rotation, a stop pose error moves everything it sees that way.
    """
    from dovsg.geometry.transforms import rotation_angle_deg

    small = [
        (o, np.asarray(a, float), np.asarray(b, float))
        for o, a, b in moves
        if np.linalg.norm(np.subtract(b, a)) <= cfg.pose_check_max_shift_m
    ]
    if len(small) < cfg.pose_check_min_moved:
        return None
    a = np.stack([m[1] for m in small])
    b = np.stack([m[2] for m in small])
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    u, _, vt = np.linalg.svd((a - ca).T @ (b - cb))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    residual = np.linalg.norm((a - ca) @ rot.T + cb - b, axis=1)
    if float(residual.max()) > cfg.pose_check_residual_m:
        return None
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = cb - rot @ ca
    return {
        "objects": [m[0] for m in small],
        "max_residual_m": round(float(residual.max()), 4),
        "rotation_deg": round(rotation_angle_deg(t, np.eye(4)), 3),
        "mean_shift_m": round(float(np.linalg.norm(b - a, axis=1).mean()), 4),
    }


__all__ = [
    "StopRefinement",
    "coherent_motion",
    "fit_of",
    "from_odometry",
    "refine_stop",
    "refine_stops",
    "stop_points",
]
