"""Loop-closure candidates by pose proximity (pure) and their verification by registration
(appearance candidates: :mod:`dovsg.slam.place_recognition`)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.slam.odometry import Registration, register
from dovsg.slam.rgbd import WorkingImage


def view_angles_deg(poses: NDArray[Any], pose: NDArray[Any]) -> NDArray[np.float64]:
    """Relative rotation angle between ``pose`` and each of ``poses`` (N, 4, 4)."""
    r = np.einsum("nji,jk->nik", np.asarray(poses)[:, :3, :3], np.asarray(pose)[:3, :3])
    cos = np.clip((np.trace(r, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.asarray(np.degrees(np.arccos(cos)))


def proximity_candidates(
    keyframe_poses: NDArray[Any], query: int, cfg: OdometryConfig
) -> list[int]:
    """Older keyframes near keyframe ``query`` (centre distance and view angle), closest first.

    The ``loop_min_separation`` most recent keyframes are left to the local edges.
    """
    poses = np.asarray(keyframe_poses, dtype=np.float64)
    last = query - cfg.loop_min_separation
    if last < 0:
        return []
    older = poses[: last + 1]
    dist = np.linalg.norm(older[:, :3, 3] - poses[query, :3, 3], axis=1)
    ok = (dist <= cfg.loop_max_distance_m) & (
        view_angles_deg(older, poses[query]) <= cfg.loop_max_angle_deg
    )
    idx = np.flatnonzero(ok)
    return [int(i) for i in idx[np.argsort(dist[idx])][: cfg.loop_max_candidates]]


def verify_edge(
    source: WorkingImage,
    target: WorkingImage,
    start: NDArray[Any],
    cfg: OdometryConfig,
) -> Registration | None:
    """Register ``source`` to ``target`` from ``start`` (source -> target); None if rejected.

    ``start`` comes from the current pose estimates (proximity and local edges) or from a
    place match. Accepted when the registration passes the fitness/RMSE check, explains at
    least ``loop_min_overlap`` of the source pixels, and moves the start by less than
    ``loop_max_correction_m``.
    """
    guess = np.asarray(start, dtype=np.float64)
    reg = register(source, target, guess, cfg)
    if not reg.passes(cfg) or reg.overlap < cfg.loop_min_overlap:
        return None
    correction = float(np.linalg.norm(reg.transform[:3, 3] - guess[:3, 3]))
    if correction > cfg.loop_max_correction_m:
        return None
    return reg
