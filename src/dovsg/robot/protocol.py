"""The Robot protocol: what the task executor asks of a mobile manipulator.

A simulated robot (:class:`dovsg.sim.sim_robot.SimRobot`), the in-memory
:class:`dovsg.robot.dummy.DummyRobot` and, later, a real driver implement it. Frames:
``base_pose`` is the robot's own estimate (odometry) of base-to-world and may drift from the
truth; arm targets are in the robot's base frame (the arm knows where it is relative to the
base exactly). Motions that cannot be done return a :class:`MotionResult` with ``ok`` False
and the reason (a collision, an unreachable pose) instead of raising: the executor decides.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np

from dovsg.errors import DovsgError
from dovsg.robot.base_motion import Waypoint
from dovsg.robot.description import RobotDescription
from dovsg.types import Pose, RGBDFrame

__all__ = [
    "Collision",
    "MotionResult",
    "Observation",
    "Robot",
    "RobotError",
    "Waypoint",
]


class RobotError(DovsgError):
    """A request the robot cannot even attempt (bad arguments, a closed simulation)."""


@dataclass(frozen=True)
class Collision:
    """What a motion would have hit: the body's class label and id, and where (world frame)."""

    label: str
    instance: str
    point: tuple[float, float, float]
    robot_part: str  # "base" | "arm" | "held object"

    def describe(self) -> str:
        x, y, z = self.point
        return (
            f"{self.robot_part} hits {self.label} ({self.instance}) at ({x:.2f}, {y:.2f}, {z:.2f})"
        )


@dataclass(frozen=True)
class MotionResult:
    ok: bool
    reason: str = ""
    collision: Collision | None = None
    travelled_m: float = 0.0  # base motions: distance driven (by the odometry's count)

    def __bool__(self) -> bool:
        return self.ok


@dataclass
class Observation:
    """Views captured from one base pose, written as an observation folder (formats.md)."""

    folder: Path
    observation_id: str
    frames: list[RGBDFrame]
    skipped: list[str] = field(default_factory=list)  # observation poses that could not be used


@runtime_checkable
class Robot(Protocol):
    """A mobile manipulator with a wrist (or body) RGB-D camera and a parallel gripper."""

    @property
    def description(self) -> RobotDescription: ...

    def base_pose(self) -> Pose:
        """The robot's estimate of its base-to-world pose (4x4)."""
        ...

    def set_base_pose_estimate(self, base_to_world: Pose) -> None:
        """Correct the estimate (e.g. after relocalisation); the robot keeps integrating from it."""
        ...

    def move_base(self, waypoints: Sequence[Waypoint]) -> MotionResult:
        """Drive through ``waypoints`` (world frame, as the robot estimates it)."""
        ...

    def move_base_velocity(
        self, linear_mps: float, angular_rps: float, duration_s: float
    ) -> MotionResult:
        """Drive at a constant velocity for ``duration_s``; stops before a collision."""
        ...

    def arm_joints(self) -> tuple[float, ...]: ...

    def move_arm_joints(self, joints: Sequence[float]) -> MotionResult: ...

    def move_arm_pose(self, tcp_to_base: Pose) -> MotionResult:
        """Put the grasp centre (TCP) at ``tcp_to_base`` (gripper z = approach direction)."""
        ...

    def move_arm_line(self, tcp_to_base: Pose) -> MotionResult:
        """Like :meth:`move_arm_pose`, with the TCP on a straight line (approach, lift)."""
        ...

    def tcp_pose(self) -> Pose:
        """The grasp centre in the base frame (4x4)."""
        ...

    def open_gripper(self) -> None: ...

    def close_gripper(self) -> bool:
        """Close the gripper; True when it now holds an object."""
        ...

    def is_holding(self) -> bool: ...

    def capture_observations(self, out: Path, observation_id: str | None = None) -> Observation:
        """Views from every observation pose of the description, written to ``out``."""
        ...


def check_joints(joints: Sequence[float], dof: int) -> tuple[float, ...]:
    """Validate a joint vector for an arm of ``dof`` joints (shared by implementations)."""
    values = tuple(float(v) for v in joints)
    if len(values) != dof or not all(np.isfinite(values)):
        raise RobotError(f"expected {dof} finite joint values, got {list(joints)}")
    return values


def check_pose(pose: Pose, what: str) -> Pose:
    m = np.asarray(pose, dtype=np.float64)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise RobotError(f"{what} must be a finite 4x4 matrix, got shape {m.shape}")
    r = m[:3, :3]
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0:
        raise RobotError(f"{what} must be rigid (orthonormal rotation, no reflection)")
    return m
