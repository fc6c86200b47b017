"""Where the memory's views saw the floor: the navigation grid's evidence of free space.

The map keeps objects only (walls and floor are never mapped: ``classes.floor_like``), so a
mapped memory alone says nothing about the room's extent. Its keyframes do: every depth pixel
that lands on the floor plane (floor-aligned world, z = 0) is floor the camera saw, so free
of anything standing there at that time. One sample per ``navigation.cell_m`` cell is kept.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import NDArray

from dovsg.config import NavigationConfig
from dovsg.geometry.camera import frame_points
from dovsg.types import Pose, RGBDFrame

FLOOR_TOLERANCE_M = 0.03  # ours: depth noise at 3 m is ~2 cm; furniture feet are taller
MAX_RANGE_M = 4.0  # ours: farther floor pixels are noisy and grazing
PIXEL_STRIDE = 4  # ours: 1/16 of the pixels is ~5 cm spacing at 3 m for 320x240


def floor_cells(
    frames: Iterable[tuple[RGBDFrame, Pose]], cfg: NavigationConfig | None = None
) -> NDArray[np.float64]:
    """(M, 2) centres of the grid cells where the posed views (frame, camera-to-world) saw
    floor; empty (0, 2) when none did."""
    cfg = cfg or NavigationConfig()
    cell = cfg.cell_m
    keys = []
    for frame, pose in frames:
        pts, _ = frame_points(
            frame.depth, frame.intrinsics, np.asarray(pose), 0.1, MAX_RANGE_M, PIXEL_STRIDE
        )
        on = np.abs(pts[:, 2]) <= FLOOR_TOLERANCE_M
        keys.append(np.floor(pts[on, :2] / cell).astype(np.int64))
    if not keys:
        return np.zeros((0, 2))
    uniq = np.unique(np.concatenate(keys), axis=0)
    return np.asarray((uniq + 0.5) * cell, dtype=np.float64)


def merge_floor(a: NDArray[np.float64] | None, b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The union of two floor-cell sets (cell centres, so exact duplicates)."""
    if a is None or not len(a):
        return b
    return np.asarray(np.unique(np.round(np.concatenate([a, b]), 6), axis=0), dtype=np.float64)


__all__ = ["floor_cells", "merge_floor"]
