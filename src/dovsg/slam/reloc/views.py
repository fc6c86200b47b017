"""Checks on the views handed to a relocaliser; each problem becomes a failure with its reason.

Views are checked here rather than trusted to ``RGBDFrame.__post_init__``: observation folders
are read by other code, and a frame's arrays can be replaced after construction.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dovsg.slam.reloc.result import FailureReason, RelocFailure
from dovsg.types import Intrinsics, Pose, RGBDFrame

RIGID_TOLERANCE = 1e-3


def view_name(view: RGBDFrame, k: int) -> str:
    return f"view {k} ({getattr(view, 'frame_id', '?')})"


def check_view(view: RGBDFrame, k: int) -> RelocFailure | None:
    name = view_name(view, k)
    intr = getattr(view, "intrinsics", None)
    if not isinstance(intr, Intrinsics):
        return RelocFailure(FailureReason.MISSING_INTRINSICS, f"{name}: no camera intrinsics")
    rgb, depth = np.asarray(view.rgb), np.asarray(view.depth)
    if depth.ndim != 2 or rgb.ndim != 3 or rgb.shape[2] != 3:
        return RelocFailure(
            FailureReason.SIZE_MISMATCH,
            f"{name}: colour must be HxWx3 and depth HxW, got {rgb.shape} and {depth.shape}",
        )
    if rgb.shape[:2] != depth.shape:
        return RelocFailure(
            FailureReason.SIZE_MISMATCH,
            f"{name}: colour {rgb.shape[1]}x{rgb.shape[0]} != "
            f"depth {depth.shape[1]}x{depth.shape[0]}",
        )
    if (intr.width, intr.height) != (depth.shape[1], depth.shape[0]):
        return RelocFailure(
            FailureReason.SIZE_MISMATCH,
            f"{name}: image {depth.shape[1]}x{depth.shape[0]} != intrinsics "
            f"{intr.width}x{intr.height}",
        )
    if not np.any(np.isfinite(depth) & (depth > 0)):
        return RelocFailure(FailureReason.EMPTY_DEPTH, f"{name}: no valid depth pixel")
    c2b = view.camera_to_base
    if c2b is not None and not is_rigid(c2b):
        return RelocFailure(
            FailureReason.BAD_CAMERA_TO_BASE, f"{name}: camera_to_base is not a rigid 4x4 transform"
        )
    return None


def check_views(views: Sequence[RGBDFrame]) -> RelocFailure | None:
    """The first problem found, or None when every view can be used."""
    if len(views) == 0:
        return RelocFailure(FailureReason.NO_VIEWS, "no views to relocalise")
    for k, view in enumerate(views):
        failure = check_view(view, k)
        if failure is not None:
            return failure
    obs = {v.observation_id for v in views if v.observation_id is not None}
    if len(obs) > 1:
        return RelocFailure(
            FailureReason.MIXED_OBSERVATIONS,
            f"views come from several observations {sorted(obs)}; relocalise each on its own",
        )
    return None


def is_rigid(m: object) -> bool:
    a = np.asarray(m, dtype=np.float64)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        return False
    r = a[:3, :3]
    return bool(
        np.allclose(r.T @ r, np.eye(3), atol=RIGID_TOLERANCE)
        and np.linalg.det(r) > 0
        and np.allclose(a[3], [0, 0, 0, 1])
    )


def camera_to_base(view: RGBDFrame) -> Pose:
    """A view without ``camera_to_base`` is its own base (hand-held scans)."""
    if view.camera_to_base is None:
        return np.eye(4)
    return np.asarray(view.camera_to_base, dtype=np.float64)


def base_prior(views: Sequence[RGBDFrame], prior: Pose | None) -> Pose | None:
    """The explicit prior, else the first view's ``base_pose_guess`` (odometry)."""
    if prior is not None:
        return np.asarray(prior, dtype=np.float64) if is_rigid(prior) else None
    for view in views:
        if view.base_pose_guess is not None and is_rigid(view.base_pose_guess):
            return np.asarray(view.base_pose_guess, dtype=np.float64)
    return None
