"""Vectorised point and depth filters: valid-range masks and statistical outlier removal."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dovsg.errors import DovsgError


def depth_range_mask(depth: NDArray[Any], depth_min: float, depth_max: float) -> NDArray[np.bool_]:
    """Pixels with finite depth inside [depth_min, depth_max] (0 = no depth is never valid)."""
    if depth_min < 0 or depth_max <= depth_min:
        raise DovsgError(f"bad depth range [{depth_min}, {depth_max}] m")
    d = np.asarray(depth)
    with np.errstate(invalid="ignore"):
        return np.isfinite(d) & (d > 0) & (d >= depth_min) & (d <= depth_max)


def filter_depth(depth: NDArray[Any], depth_min: float, depth_max: float) -> NDArray[np.float32]:
    """A copy of ``depth`` (float32 metres) with out-of-range pixels set to 0."""
    out = np.asarray(depth, dtype=np.float32).copy()
    out[~depth_range_mask(out, depth_min, depth_max)] = 0.0
    return out


def depth_edge_mask(depth: NDArray[Any], max_jump_m: float) -> NDArray[np.bool_]:
    """Pixels whose 4-neighbours differ in depth by more than ``max_jump_m`` (flying pixels).

    Colour and depth disagree most at depth discontinuities; callers drop these pixels.
    """
    d = np.asarray(depth, dtype=np.float32)
    edge = np.zeros(d.shape, dtype=bool)
    dv = np.abs(np.diff(d, axis=0)) > max_jump_m
    dh = np.abs(np.diff(d, axis=1)) > max_jump_m
    edge[1:, :] |= dv
    edge[:-1, :] |= dv
    edge[:, 1:] |= dh
    edge[:, :-1] |= dh
    return edge


def statistical_outlier_mask(
    points: NDArray[Any], k: int = 20, std_ratio: float = 2.0
) -> NDArray[np.bool_]:
    """Inliers of the classic statistical outlier test (as PCL / Open3D define it).

    A point is an outlier when its mean distance to its ``k`` nearest neighbours exceeds the
    mean of that statistic over all points by more than ``std_ratio`` standard deviations.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    n = pts.shape[0]
    if k < 1:
        raise DovsgError(f"statistical outlier removal needs k >= 1, got {k}")
    if n <= 1:
        return np.ones(n, dtype=bool)
    kk = min(k, n - 1)
    dist, _ = cKDTree(pts).query(pts, k=kk + 1)  # the first neighbour is the point itself
    mean_d = dist[:, 1:].mean(axis=1)
    threshold = mean_d.mean() + std_ratio * mean_d.std()
    return np.asarray(mean_d <= threshold)


def radius_outlier_mask(
    points: NDArray[Any], radius: float, min_neighbours: int
) -> NDArray[np.bool_]:
    """Points with at least ``min_neighbours`` other points within ``radius``."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if pts.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    counts = cKDTree(pts).query_ball_point(pts, r=radius, return_length=True)
    return np.asarray(counts - 1 >= min_neighbours)
