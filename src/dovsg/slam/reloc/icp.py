"""Multi-scale coloured ICP of an observation's points (base frame) against keyframe points.

As in the release: voxel sizes 0.04 / 0.02 / 0.01 m with 50 / 30 / 14 iterations, maximum
correspondence distance = voxel size, lambda_geometric 0.9999, and a scale's result is kept
only if its correspondences number at least 1/5 of the smaller cloud.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.slam.reloc.database import KeyframeCloud
from dovsg.types import Pose

CROP_MARGIN_M = 0.15


@dataclass(frozen=True)
class IcpResult:
    base_pose: Pose
    fitness: float
    rmse: float
    scales_used: int


def _o3d_cloud(xyz: NDArray[Any], rgb: NDArray[Any], normals: NDArray[Any] | None = None) -> Any:
    import open3d as o3d

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(xyz, dtype=np.float64)))
    pcd.colors = o3d.utility.Vector3dVector(np.asarray(rgb, dtype=np.float64))
    if normals is not None:
        pcd.normals = o3d.utility.Vector3dVector(np.asarray(normals, dtype=np.float64))
    return pcd


def multiscale_coloured_icp(
    source_xyz: NDArray[Any],
    source_rgb: NDArray[Any],
    target_at_scale: Callable[[int], KeyframeCloud],
    init: Pose,
    cfg: RelocConfig,
    crop: Callable[[NDArray[Any], Pose], NDArray[np.bool_]] | None = None,
    scales: Sequence[int] | None = None,
) -> IcpResult | None:
    """Refine ``init`` (source -> world); None when no scale had enough correspondences.

    ``target_at_scale(s)`` gives the target cloud (with normals) pre-voxelised at scale ``s``;
    ``crop(target_xyz, pose)`` keeps the target points the source can see under the current
    estimate (default: the source's bounding box). Open3D's coloured ICP spends most of its
    time fitting colour gradients on every target point, so a tight crop is the main saving.
    The source is randomly thinned to ``icp_max_source_points`` per scale.
    """
    import open3d as o3d

    reg = o3d.pipelines.registration
    source_full = _o3d_cloud(source_xyz, source_rgb)
    pose = np.asarray(init, dtype=np.float64).copy()
    fitness, rmse, used = 0.0, float("inf"), 0
    voxels, iters = cfg.icp_voxel_sizes_m, cfg.icp_iterations
    previous, finest = 0, int(np.argmin(voxels))
    last_source: Any = None
    last_target: Any = None
    # the source is voxelised once at the finest size and the coarser sizes from that cloud
    # (voxel averages of voxel averages): a stop's views give ~0.7 M points, and voxelising
    # all of them again at every scale cost more than the coarse ICP itself
    order = list(range(len(voxels))) if scales is None else list(scales)
    fine_voxel = min(float(voxels[s]) for s in order) if order else 0.0
    source_fine = source_full.voxel_down_sample(fine_voxel) if order else source_full
    for s in order:
        voxel = float(voxels[s])
        source = source_fine if voxel == fine_voxel else source_fine.voxel_down_sample(voxel)
        if len(source.points) > cfg.icp_max_source_points:
            # seeded thinning: Open3D's random_down_sample draws from a process-wide generator,
            # which made a query's pose depend on what ran before it
            keep = np.random.default_rng(s).choice(
                len(source.points), cfg.icp_max_source_points, replace=False
            )
            source = source.select_by_index(np.sort(keep).tolist())
        target_np = target_at_scale(s)
        if crop is not None:
            inside = crop(target_np.xyz, pose)
        else:
            src_world = np.asarray(source.points) @ pose[:3, :3].T + pose[:3, 3]
            lo = src_world.min(axis=0) - CROP_MARGIN_M
            hi = src_world.max(axis=0) + CROP_MARGIN_M
            inside = np.all((target_np.xyz >= lo) & (target_np.xyz <= hi), axis=1)
        if int(inside.sum()) < 10 or len(source.points) < 10:
            continue
        target = _o3d_cloud(target_np.xyz[inside], target_np.rgb[inside], target_np.normals[inside])
        # overlapping keyframes repeat surfaces: merge them back to one point per voxel
        target = target.voxel_down_sample(voxel)
        target.normalize_normals()
        if s == finest:
            last_source, last_target = source, target
        try:
            result = reg.registration_colored_icp(
                source,
                target,
                voxel,
                pose,
                reg.TransformationEstimationForColoredICP(
                    lambda_geometric=cfg.icp_lambda_geometric
                ),
                reg.ICPConvergenceCriteria(
                    relative_fitness=1e-6, relative_rmse=1e-6, max_iteration=int(iters[s])
                ),
            )
        except RuntimeError:  # Open3D raises when no pair is within the voxel size
            continue
        smaller = min(len(source.points), len(target.points))
        refined = np.asarray(result.transformation, dtype=np.float64)
        enough = len(result.correspondence_set) >= cfg.icp_min_correspondence_ratio * smaller
        # a finer scale only polishes: a jump beyond the coarser voxel is a divergence
        # (sparse points or noisy colour gradients), not a correction
        jump = float(np.linalg.norm(refined[:3, 3] - pose[:3, 3]))
        stable = used == 0 or jump <= max(float(voxels[previous]), voxel)
        if enough and stable:
            pose = refined
            fitness, rmse, used = float(result.fitness), float(result.inlier_rmse), used + 1
            previous = s
    if used == 0:
        return None
    if last_source is not None and previous != finest:
        # the finest scale was refused: score the pose kept, at the finest voxel anyway
        check = reg.evaluate_registration(last_source, last_target, float(voxels[finest]), pose)
        fitness, rmse = float(check.fitness), float(check.inlier_rmse)
    return IcpResult(pose, fitness, rmse, used)
