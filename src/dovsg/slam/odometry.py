"""Dense RGB-D odometry between two frames (Open3D hybrid photometric + geometric term)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.slam.rgbd import WorkingImage, pinhole


@dataclass(frozen=True)
class Registration:
    """Result of registering a source frame to a target frame.

    ``transform`` maps source-camera coordinates into the target camera
    (``pose_target @ transform = pose_source``); ``information`` is Open3D's 6x6 information
    matrix, whose [5, 5] entry is the number of correspondences.
    """

    ok: bool
    transform: NDArray[np.float64]
    information: NDArray[np.float64]
    overlap: float
    """Correspondences / valid source pixels: how much of the source the target explains."""


def register(
    source: WorkingImage,
    target: WorkingImage,
    init: NDArray[Any],
    cfg: OdometryConfig,
) -> Registration:
    import open3d as o3d

    option = o3d.pipelines.odometry.OdometryOption(
        iteration_number_per_pyramid_level=o3d.utility.IntVector(list(cfg.iterations)),
        depth_diff_max=cfg.depth_diff_max_m,
        depth_min=cfg.depth_min_m,
        depth_max=cfg.depth_max_m,
    )
    ok, transform, info = o3d.pipelines.odometry.compute_rgbd_odometry(
        source.image,
        target.image,
        pinhole(source.intrinsics),
        np.asarray(init, dtype=np.float64),
        o3d.pipelines.odometry.RGBDOdometryJacobianFromHybridTerm(),
        option,
    )
    info = np.asarray(info, dtype=np.float64)
    overlap = float(info[5, 5]) / max(source.valid_pixels, 1) if ok else 0.0
    return Registration(bool(ok), np.asarray(transform, dtype=np.float64), info, overlap)
