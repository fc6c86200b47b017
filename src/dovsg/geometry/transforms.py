"""Rigid-transform helpers (4x4 homogeneous matrices, float64)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.types import Pose


def make_pose(rotation: NDArray[Any], translation: NDArray[Any]) -> Pose:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = np.asarray(translation, dtype=np.float64).reshape(3)
    return m


def invert(pose: NDArray[Any]) -> Pose:
    """Inverse of a rigid transform without a general matrix inverse."""
    r = pose[:3, :3]
    t = pose[:3, 3]
    return make_pose(r.T, -r.T @ t)


def transform_points(pose: NDArray[Any], points: NDArray[Any]) -> NDArray[np.float64]:
    """Apply a 4x4 transform to an (N, 3) array."""
    pts = np.asarray(points, dtype=np.float64)
    return pts @ pose[:3, :3].T + pose[:3, 3]


def look_at(
    eye: NDArray[Any], target: NDArray[Any], up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> Pose:
    """Camera-to-world pose (OpenCV axes: x right, y down, z forward) looking at ``target``."""
    eye = np.asarray(eye, dtype=np.float64)
    forward = np.asarray(target, dtype=np.float64) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, np.asarray(up, dtype=np.float64))
    norm = np.linalg.norm(right)
    if norm < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to 'up'")
    right /= norm
    down = np.cross(forward, right)
    return make_pose(np.stack([right, down, forward], axis=1), eye)


def rotation_angle_deg(a: NDArray[Any], b: NDArray[Any]) -> float:
    """Angle of the relative rotation between two poses (or rotation matrices)."""
    r = a[:3, :3].T @ b[:3, :3]
    cos = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.degrees(np.arccos(cos)))
