"""Trajectory error: absolute trajectory error after a rigid (Kabsch/Umeyama) alignment."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.transforms import rigid_align, transform_points


@dataclass(frozen=True)
class TrajectoryError:
    ate_rmse_m: float
    ate_median_m: float
    ate_max_m: float
    alignment: NDArray[np.float64]
    """4x4 rigid transform applied to the estimate before comparing."""


def absolute_trajectory_error(
    estimate: NDArray[Any], ground_truth: NDArray[Any]
) -> TrajectoryError:
    """ATE of camera centres (N, 4, 4 poses) after the best rigid alignment (no scale:
    depth gives metric scale, so a scale error must count)."""
    est = np.asarray(estimate, dtype=np.float64)[:, :3, 3]
    gt = np.asarray(ground_truth, dtype=np.float64)[:, :3, 3]
    if est.shape != gt.shape or est.shape[0] < 3:
        raise ValueError(f"need >= 3 matching poses, got {est.shape} and {gt.shape}")
    align, _ = rigid_align(est, gt)
    err = np.linalg.norm(transform_points(align, est) - gt, axis=1)
    return TrajectoryError(
        float(np.sqrt(np.mean(err**2))), float(np.median(err)), float(err.max()), align
    )
