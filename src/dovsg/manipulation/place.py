"""The place pose by the paper's drop-height formula.

With the target's points in the robot base frame (x forward), (x_m, y_m) is their median;
the drop height is 0.1 m (``place_height_m``) above the highest target point in the strip
between the robot and that median, 0 <= x <= x_m and |y - y_m| < 0.1 (``place_band_m``):
the object is released just above whatever rim or surface lies on its way in.

Beyond the paper: when the target reaches farther than ``place_max_radius_m`` from the base
(a table, a counter) so that the paper's drop point is out of reach, only its points within
that radius count: the drop point lands on the part of the surface the arm can reach.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ManipulationConfig
from dovsg.manipulation.grasp import GraspError
from dovsg.types import Pose


def place_position(
    points_in_base: NDArray[np.float64], cfg: ManipulationConfig | None = None
) -> NDArray[np.float64]:
    """(3,) drop point (x_m, y_m, z) in the base frame."""
    cfg = cfg or ManipulationConfig()
    pts = np.asarray(points_in_base, dtype=np.float64).reshape(-1, 3)
    if not len(pts) or not np.isfinite(pts).all():
        raise GraspError(f"need finite target points to place on, got {len(pts)}")
    xm, ym = np.median(pts[:, 0]), np.median(pts[:, 1])
    # a large target (a table) whose median is out of reach: use its part within reach
    near = np.hypot(pts[:, 0], pts[:, 1]) <= cfg.place_max_radius_m
    if np.hypot(xm, ym) > cfg.place_max_radius_m and near.any():
        pts = pts[near]
        xm, ym = np.median(pts[:, 0]), np.median(pts[:, 1])
    strip = (pts[:, 0] >= 0.0) & (pts[:, 0] <= xm) & (np.abs(pts[:, 1] - ym) < cfg.place_band_m)
    if not strip.any():
        raise GraspError(
            f"no target points between the robot and their median (x_m = {xm:.3f} m): "
            "the target is behind the base"
        )
    return np.array([xm, ym, cfg.place_height_m + float(pts[strip, 2].max())])


def place_pose(
    points_in_base: NDArray[np.float64], yaw: float = 0.0, cfg: ManipulationConfig | None = None
) -> Pose:
    """A top-down TCP pose at the drop point, fingers along ``yaw`` (keep the grasp's)."""
    pos = place_position(points_in_base, cfg)
    c, s = np.cos(yaw), np.sin(yaw)
    y_axis, z_axis = np.array([c, s, 0.0]), np.array([0.0, 0.0, -1.0])
    m = np.eye(4)
    m[:3, :3] = np.stack([np.cross(y_axis, z_axis), y_axis, z_axis], axis=1)
    m[:3, 3] = pos
    return m
