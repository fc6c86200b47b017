"""Forward kinematics of furniture specs without PyBullet (placement, interiors, changes)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.sim.spec import FurnitureSpec, Part

Mat4 = NDArray[np.float64]


def rot_z(yaw: float) -> NDArray[np.float64]:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def axis_angle(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def pose_matrix(position: list[float], rotation: NDArray[np.float64]) -> Mat4:
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = position
    return m


def quat_to_matrix(q: list[float] | tuple[float, ...]) -> NDArray[np.float64]:
    """PyBullet quaternion (x, y, z, w) to a rotation matrix."""
    x, y, z, w = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(m: NDArray[np.float64]) -> list[float]:
    """Rotation part of a 3x3 or 4x4 matrix to a PyBullet quaternion (x, y, z, w)."""
    from scipy.spatial.transform import Rotation

    r = np.asarray(m, dtype=np.float64)[:3, :3]
    return [float(v) for v in Rotation.from_matrix(r).as_quat()]


def pos_quat_matrix(
    position: list[float] | tuple[float, ...], quat: list[float] | tuple[float, ...]
) -> Mat4:
    """A PyBullet (position, quaternion) pair as a 4x4 matrix."""
    return pose_matrix(list(position), quat_to_matrix(quat))


def yaw_quat(yaw: float) -> list[float]:
    return [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]


def body_matrix(f: FurnitureSpec) -> Mat4:
    return pose_matrix([f.position[0], f.position[1], 0.0], rot_z(f.yaw))


def joint_local(part: Part, value: float) -> Mat4:
    """Transform of a part's frame in its parent's frame at joint ``value``."""
    m = pose_matrix(part.origin, rot_z(part.origin_yaw))
    axis = np.asarray(part.axis, dtype=np.float64)
    if part.joint == "prismatic":
        m[:3, 3] += m[:3, :3] @ (axis * value)
    elif part.joint == "revolute":
        m[:3, :3] = m[:3, :3] @ axis_angle(axis, value)
    return m


def part_matrix(f: FurnitureSpec, name: str, joints: dict[str, float] | None = None) -> Mat4:
    """World transform of part ``name`` of ``f`` at the given (default: the spec's) joints."""
    values = f.joints if joints is None else joints
    chain = []
    part: Part | None = f.part(name)
    while part is not None:
        chain.append(part)
        part = f.part(part.parent) if part.parent else None
    m = body_matrix(f)
    for p in reversed(chain):
        m = m @ joint_local(p, values.get(p.name, 0.0))
    return m
