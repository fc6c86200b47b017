"""Dense RGB-D odometry between two frames (Open3D tensor odometry, hybrid photometric +
point-to-plane term, coarse-to-fine)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.geometry.transforms import orthonormalize, rotation_angle_deg
from dovsg.slam.rgbd import WorkingImage


@dataclass(frozen=True)
class Registration:
    """Result of registering a source frame to a target frame.

    ``transform`` maps source-camera coordinates into the target camera
    (``pose_target @ transform = pose_source``) and is exactly rigid.
    """

    ok: bool
    """The solver did not fail (a singular system raises inside Open3D)."""
    transform: NDArray[np.float64]
    overlap: float
    """Open3D's fitness: the share of source pixels with a target correspondence."""
    rmse: float
    """Open3D's inlier RMSE of the final iteration (metres for the geometric term)."""

    def passes(self, cfg: OdometryConfig) -> bool:
        """Converged onto enough of the source with a small residual (the fitness/RMSE check)."""
        return self.ok and self.overlap >= cfg.track_min_overlap and self.rmse <= cfg.track_max_rmse


def rigid(transform: NDArray[Any]) -> NDArray[np.float64]:
    """The nearest exactly-rigid 4x4 transform.

    Open3D's results are rigid only to ~1e-7; chained through ``invert`` (which transposes)
    that error roughly doubles per frame and ruins a track within ~40 frames.
    """
    out = np.array(transform, dtype=np.float64)
    out[:3, :3] = orthonormalize(out[:3, :3])
    out[3] = (0.0, 0.0, 0.0, 1.0)
    return out


def disagreement(a: NDArray[Any], b: NDArray[Any]) -> tuple[float, float]:
    """(translation m, rotation deg) between two transforms."""
    return float(np.linalg.norm(a[:3, 3] - b[:3, 3])), rotation_angle_deg(a, b)


def register(
    source: WorkingImage,
    target: WorkingImage,
    init: NDArray[Any],
    cfg: OdometryConfig,
) -> Registration:
    import open3d as o3d
    import open3d.core as o3c

    if source.image is None or target.image is None:
        raise ValueError("register: an image without pixels (dropped) cannot be registered")
    odo = o3d.t.pipelines.odometry
    criteria = [odo.OdometryConvergenceCriteria(int(n)) for n in cfg.iterations]
    params = odo.OdometryLossParams(cfg.depth_diff_max_m, cfg.depth_huber_m, cfg.intensity_huber)
    start = rigid(init)
    try:
        with o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error):
            res = odo.rgbd_odometry_multi_scale(
                source.image,
                target.image,
                source.camera_matrix,
                o3c.Tensor(start, o3c.float64),
                1.0,
                cfg.depth_max_m,
                criteria,
                odo.Method.Hybrid,
                params,
            )
    except RuntimeError:  # "Singular 6x6 linear system detected, tracking failed."
        return Registration(False, start, 0.0, float("inf"))
    transform = np.asarray(res.transformation.numpy(), dtype=np.float64)
    if not np.all(np.isfinite(transform)):
        return Registration(False, start, 0.0, float("inf"))
    return Registration(True, rigid(transform), float(res.fitness), float(res.inlier_rmse))


def information(
    source: WorkingImage, target: WorkingImage, transform: NDArray[Any], cfg: OdometryConfig
) -> NDArray[np.float64]:
    """6x6 information matrix of a registration (for pose-graph edges)."""
    import open3d as o3d
    import open3d.core as o3c

    if source.image is None or target.image is None:
        raise ValueError("information: an image without pixels (dropped)")
    info = o3d.t.pipelines.odometry.compute_odometry_information_matrix(
        source.image.depth,
        target.image.depth,
        source.camera_matrix,
        o3c.Tensor(rigid(transform), o3c.float64),
        cfg.depth_diff_max_m,
        1.0,
        cfg.depth_max_m,
    )
    return np.asarray(info.numpy(), dtype=np.float64)
