"""The benchmark's baseline: plain frame-to-frame odometry with Open3D's legacy hybrid RGB-D
odometry (Steinbruecker et al. 2011 + Park et al. 2017), each frame registered to the previous
one from no motion, full resolution, no checks, no keyframes, no optimisation.

This is the "plain frame-to-frame hybrid odometry" the issue quotes (7.2 cm, 2.2 fps on
redkitchen 0:600:2); the method itself uses Open3D's tensor odometry (:mod:`.odometry`).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.errors import DovsgError
from dovsg.geometry.filters import filter_depth
from dovsg.slam.odometry import rigid
from dovsg.slam.tracker import Trajectory
from dovsg.types import RGBDFrame


def _legacy_image(frame: RGBDFrame, cfg: OdometryConfig) -> Any:
    import open3d as o3d

    depth = filter_depth(frame.depth, cfg.depth_min_m, cfg.depth_max_m)
    return o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(frame.rgb)),
        o3d.geometry.Image(np.ascontiguousarray(depth, dtype=np.float32)),
        depth_scale=1.0,
        depth_trunc=cfg.depth_max_m,
        convert_rgb_to_intensity=True,
    )


def frame_to_frame_legacy(frames: Iterable[RGBDFrame], cfg: OdometryConfig) -> Trajectory:
    """Chain legacy hybrid registrations to the previous frame (a failed one holds the pose)."""
    import open3d as o3d

    odo = o3d.pipelines.odometry
    option = odo.OdometryOption(
        iteration_number_per_pyramid_level=o3d.utility.IntVector([20, 10, 5]),
        depth_diff_max=cfg.depth_diff_max_m,
        depth_min=cfg.depth_min_m,
        depth_max=cfg.depth_max_m,
    )
    jacobian = odo.RGBDOdometryJacobianFromHybridTerm()
    poses: list[NDArray[np.float64]] = []
    prev: Any = None
    failures = 0
    for frame in frames:
        img = _legacy_image(frame, cfg)
        if prev is None:
            poses.append(np.eye(4))
        else:
            i = frame.intrinsics
            pinhole = o3d.camera.PinholeCameraIntrinsic(i.width, i.height, i.fx, i.fy, i.cx, i.cy)
            ok, transform, _ = odo.compute_rgbd_odometry(
                img, prev, pinhole, np.eye(4), jacobian, option
            )
            failures += not ok
            # rigid(): Open3D's result is rigid to ~1e-7 only, and chaining amplifies that
            step = rigid(np.asarray(transform)) if ok else np.eye(4)
            poses.append(rigid(poses[-1] @ step))
        prev = img
    if not poses:
        raise DovsgError("no frames to track")
    n = len(poses)
    return Trajectory(np.array(poses), tuple(range(n)), np.arange(n, dtype=np.int64), 0, failures)
