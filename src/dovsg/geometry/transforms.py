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


def compose(*poses: NDArray[Any]) -> Pose:
    """Product of 4x4 transforms, left to right (``compose(a, b) = a @ b``)."""
    out = np.eye(4)
    for p in poses:
        out = out @ np.asarray(p, dtype=np.float64)
    return out


def relative(pose_a: NDArray[Any], pose_b: NDArray[Any]) -> Pose:
    """Transform taking frame b into frame a: ``inv(a) @ b``."""
    return invert(pose_a) @ np.asarray(pose_b, dtype=np.float64)


def translation_distance(a: NDArray[Any], b: NDArray[Any]) -> float:
    return float(np.linalg.norm(np.asarray(a)[:3, 3] - np.asarray(b)[:3, 3]))


def orthonormalize(rotation: NDArray[Any]) -> NDArray[np.float64]:
    """The nearest rotation matrix (SVD), without reflections."""
    u, _, vt = np.linalg.svd(np.asarray(rotation, dtype=np.float64))
    d = np.sign(np.linalg.det(u @ vt))
    return np.asarray(u @ np.diag([1.0, 1.0, d]) @ vt)


def is_rigid(pose: NDArray[Any], atol: float = 1e-6) -> bool:
    m = np.asarray(pose, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        return False
    r = m[:3, :3]
    return bool(
        np.allclose(m[3], [0, 0, 0, 1], atol=atol)
        and np.allclose(r.T @ r, np.eye(3), atol=atol)
        and np.linalg.det(r) > 0
    )


def rotation_between(a: NDArray[Any], b: NDArray[Any]) -> NDArray[np.float64]:
    """The smallest rotation taking direction ``a`` onto direction ``b`` (Rodrigues)."""
    u = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    v = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(u @ v)
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # opposite: rotate by pi about any axis perpendicular to u
        perp = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        perp /= np.linalg.norm(perp)
        return np.asarray(2.0 * np.outer(perp, perp) - np.eye(3))
    k = axis / s
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.asarray(np.eye(3) + s * kx + (1 - c) * (kx @ kx))


def rigid_align(
    source: NDArray[Any], target: NDArray[Any], with_scale: bool = False
) -> tuple[Pose, float]:
    """Least-squares transform (Kabsch/Umeyama) with ``T @ source ~ target``.

    ``source`` and ``target`` are corresponding (N, 3) points, N >= 3. Returns the 4x4
    transform (rotation + translation; the scale, if estimated, is folded into the rotation
    block) and the scale (1.0 unless ``with_scale``).
    """
    src = np.asarray(source, dtype=np.float64).reshape(-1, 3)
    dst = np.asarray(target, dtype=np.float64).reshape(-1, 3)
    if src.shape != dst.shape or src.shape[0] < 3:
        raise ValueError(f"rigid_align needs two (N, 3) arrays with N >= 3, got {src.shape}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    u, sv, vt = np.linalg.svd(xd.T @ xs / src.shape[0])
    d = np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))])
    r = u @ d @ vt
    scale = float(np.trace(np.diag(sv) @ d) / xs.var(axis=0).sum()) if with_scale else 1.0
    m = np.eye(4)
    m[:3, :3] = scale * r
    m[:3, 3] = mu_d - scale * r @ mu_s
    return m, scale
