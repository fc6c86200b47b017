"""Pinhole projection and back-projection, vectorised over pixels and points."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.transforms import invert
from dovsg.types import Intrinsics, RGBDFrame


def pixel_rays(intr: Intrinsics) -> NDArray[np.float64]:
    """(H, W, 3) camera-frame rays with z = 1 for every pixel centre."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    return np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1)


def backproject(
    depth: NDArray[Any],
    intr: Intrinsics,
    mask: NDArray[np.bool_] | None = None,
    pose: NDArray[Any] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Points of valid (finite, > 0) depth pixels inside ``mask``.

    Returns (N, 3) points (in the world if ``pose`` camera-to-world is given, else in the
    camera frame) and the (N,) flat pixel indices they came from.
    """
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        valid &= mask
    flat = np.flatnonzero(valid)
    v, u = np.divmod(flat, intr.width)
    z = depth.reshape(-1)[flat].astype(np.float64)
    pts = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    if pose is not None:
        pts = pts @ pose[:3, :3].T + pose[:3, 3]
    return pts, flat


def project(
    points_world: NDArray[Any], intr: Intrinsics, pose: NDArray[Any]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Project world points into a camera (pose camera-to-world).

    Returns pixel coordinates (N, 2) as (u, v), camera depth z (N,), and whether each point is
    in front of the camera and inside the image.
    """
    w2c = invert(pose)
    cam = np.asarray(points_world, dtype=np.float64) @ w2c[:3, :3].T + w2c[:3, 3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = intr.fx * cam[:, 0] / z + intr.cx
        v = intr.fy * cam[:, 1] / z + intr.cy
    inside = (z > 0) & (u >= -0.5) & (u < intr.width - 0.5) & (v >= -0.5) & (v < intr.height - 0.5)
    return np.stack([u, v], axis=1), z, inside


def project_to_pixels(
    points_world: NDArray[Any], intr: Intrinsics, pose: NDArray[Any]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """The points that :func:`project` puts inside the image: their indices, integer pixel
    columns u and rows v (rounded, clipped to the image), and camera depths z."""
    uv, z, inside = project(points_world, intr, pose)
    idx = np.flatnonzero(inside)
    u = np.clip(np.rint(uv[idx, 0]).astype(np.int64), 0, intr.width - 1)
    v = np.clip(np.rint(uv[idx, 1]).astype(np.int64), 0, intr.height - 1)
    return idx, u, v, z[idx]


def sample_views(
    points_world: NDArray[Any], views: Sequence[RGBDFrame]
) -> Iterator[
    tuple[
        RGBDFrame,
        NDArray[np.int64],
        NDArray[np.int64],
        NDArray[np.int64],
        NDArray[np.float64],
        NDArray[np.float64],
    ]
]:
    """For each posed view that has some of the points in its image: (the view, the points'
    indices, pixel columns u, rows v and camera depths z as :func:`project_to_pixels` gives
    them, and the depth the view measured at those pixels, float64). The loop every
    "compare a map's voxels with what the views measured" test starts with."""
    for view in views:
        if view.pose is None:
            continue
        idx, u, v, z = project_to_pixels(points_world, view.intrinsics, view.pose)
        if idx.size == 0:
            continue
        yield view, idx, u, v, z, np.asarray(view.depth)[v, u].astype(np.float64)


def stride_mask(height: int, width: int, stride: int) -> NDArray[np.bool_]:
    """A pixel grid mask keeping every ``stride``-th row and column (cheap subsampling)."""
    if stride < 1:
        raise ValueError(f"pixel stride must be >= 1, got {stride}")
    mask = np.zeros((height, width), dtype=bool)
    mask[::stride, ::stride] = True
    return mask


def frame_points(
    depth: NDArray[Any],
    intr: Intrinsics,
    pose: NDArray[Any] | None,
    depth_min: float,
    depth_max: float,
    stride: int = 1,
    mask: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """World (or camera) points of the pixels with depth in [depth_min, depth_max].

    ``stride`` keeps every n-th row and column; ``mask`` restricts to a pixel set.
    """
    d = np.asarray(depth)
    with np.errstate(invalid="ignore"):
        keep = (d >= depth_min) & (d <= depth_max)
    if stride > 1:
        keep &= stride_mask(intr.height, intr.width, stride)
    if mask is not None:
        keep &= mask
    return backproject(d, intr, mask=keep, pose=pose)
