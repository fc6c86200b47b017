"""An in-memory robot for unit tests of whatever drives a :class:`~dovsg.robot.protocol.Robot`.

No physics and no drift: the base goes exactly where it is told unless its footprint would
cross one of the given rectangular obstacles; the arm puts the TCP wherever it is asked within
reach (no IK, the commanded joints are only remembered); the gripper picks the named point
object nearest the TCP if it lies within half the gripper's opening. Observations see a
checkered floor (z = 0), ray-cast in numpy, and are written as a native observation folder.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.io.native import NativeScanWriter
from dovsg.robot.base_motion import (
    Waypoint,
    end_pose,
    integrate,
    matrix_to_pose,
    plan_waypoints,
    pose_to_matrix,
    velocity_motion,
    wrap,
)
from dovsg.robot.description import RobotDescription, load_description
from dovsg.robot.protocol import (
    Collision,
    MotionResult,
    Observation,
    RobotError,
    check_joints,
    check_pose,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame


@dataclass(frozen=True)
class Rect:
    """An axis-aligned obstacle on the floor."""

    label: str
    x_min: float
    y_min: float
    x_max: float
    y_max: float

    def distance(self, xy: NDArray[np.float64]) -> NDArray[np.float64]:
        """Distance of points (N, 2) to the rectangle (0 inside)."""
        dx = np.maximum.reduce([self.x_min - xy[:, 0], np.zeros(len(xy)), xy[:, 0] - self.x_max])
        dy = np.maximum.reduce([self.y_min - xy[:, 1], np.zeros(len(xy)), xy[:, 1] - self.y_max])
        return np.asarray(np.hypot(dx, dy))


def floor_view(
    camera_to_world: Pose, intr: Intrinsics, max_depth_m: float = 8.0, tile_m: float = 0.25
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Colour and depth of a checkered floor plane z = 0 seen by a pinhole camera."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], -1)
    r, t = camera_to_world[:3, :3], camera_to_world[:3, 3]
    dirs = rays @ r.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -t[2] / dirs[..., 2]  # ray parameter = depth along the optical axis (z_cam = 1)
    ok = np.isfinite(s) & (s > 0) & (s < max_depth_m)
    hit = t + dirs * np.where(ok, s, 0.0)[..., None]
    cells = (np.floor(hit[..., 0] / tile_m) + np.floor(hit[..., 1] / tile_m)).astype(np.int64) % 2
    grey = np.where(ok, np.where(cells == 0, 200, 90), 30).astype(np.uint8)
    depth = np.where(ok, s, 0.0).astype(np.float32)
    return np.repeat(grey[..., None], 3, axis=2), depth


class DummyRobot:
    """Implements :class:`dovsg.robot.protocol.Robot` in memory (see the module docstring)."""

    def __init__(
        self,
        description: RobotDescription | None = None,
        *,
        start: tuple[float, float, float] = (0.0, 0.0, 0.0),
        obstacles: Sequence[Rect] = (),
        objects: dict[str, Sequence[float]] | None = None,
        image_size: tuple[int, int] | None = (80, 60),
        path_step_m: float = 0.02,
    ) -> None:
        self._desc = description or load_description()
        self._pose = (float(start[0]), float(start[1]), wrap(float(start[2])))
        self.obstacles = list(obstacles)
        self.objects = {k: np.asarray(v, dtype=np.float64) for k, v in (objects or {}).items()}
        self.image_size = image_size
        self.path_step_m = path_step_m
        self._joints = tuple(self._desc.home_joints)
        home = self._desc.observation_poses[0].camera_to_base
        self._tcp = (
            np.asarray(home)
            @ np.linalg.inv(self._desc.camera_to_gripper)
            @ self._desc.tcp_to_gripper
            if home is not None and self._desc.camera_to_gripper is not None
            else self._desc.arm_mount.copy()
        )
        self._held: str | None = None
        self._captures = 0
        self.log: list[str] = []  # what was commanded, for tests of executors

    @property
    def description(self) -> RobotDescription:
        return self._desc

    @property
    def held_object(self) -> str | None:
        return self._held

    # ---- base ----------------------------------------------------------------------------
    def base_pose(self) -> Pose:
        return pose_to_matrix(*self._pose)

    def set_base_pose_estimate(self, base_to_world: Pose) -> None:
        self._pose = matrix_to_pose(check_pose(base_to_world, "base_to_world"))

    def _hit(self, samples: NDArray[np.float64]) -> tuple[int, Collision] | None:
        r = self._desc.base_radius_m
        for rect in self.obstacles:
            d = rect.distance(samples[:, :2])
            inside = np.flatnonzero(d < r)
            if inside.size:
                i = int(inside[0])
                # the contact: the rectangle's point nearest the base centre
                x = float(np.clip(samples[i, 0], rect.x_min, rect.x_max))
                y = float(np.clip(samples[i, 1], rect.y_min, rect.y_max))
                return i, Collision(rect.label, rect.label, (x, y, 0.0), "base")
        return None

    def move_base(self, waypoints: Sequence[Waypoint]) -> MotionResult:
        motions = plan_waypoints(self._pose, list(waypoints))
        pose, samples = self._pose, []
        for m in motions:
            samples.append(integrate(pose, m, self.path_step_m, np.deg2rad(5.0)))
            pose = end_pose(pose, m)
        self.log.append(f"move_base {len(waypoints)} waypoints")
        if samples:
            hit = self._hit(np.concatenate(samples))
            if hit is not None:
                return MotionResult(False, f"path refused: {hit[1].describe()}", hit[1])
        self._pose = pose
        self._carry()
        return MotionResult(True, travelled_m=sum(m.amount for m in motions if m.kind != "turn"))

    def move_base_velocity(
        self, linear_mps: float, angular_rps: float, duration_s: float
    ) -> MotionResult:
        if not all(np.isfinite([linear_mps, angular_rps, duration_s])) or duration_s < 0:
            raise RobotError("velocity command must be finite with a non-negative duration")
        m = velocity_motion(linear_mps, angular_rps, duration_s)
        samples = integrate(self._pose, m, self.path_step_m, np.deg2rad(5.0))
        hit = self._hit(samples)
        self.log.append(f"move_base_velocity {linear_mps} {angular_rps} {duration_s}")
        if hit is None:
            self._pose = end_pose(self._pose, m)
            self._carry()
            return MotionResult(True, travelled_m=abs(m.amount) if m.kind != "turn" else 0.0)
        travelled = 0.0
        if hit[0] > 0:
            x, y, yaw = samples[hit[0] - 1]
            self._pose = (float(x), float(y), wrap(float(yaw)))
            travelled = abs(m.amount) * hit[0] / len(samples) if m.kind != "turn" else 0.0
        self._carry()
        return MotionResult(False, f"stopped: {hit[1].describe()}", hit[1], travelled)

    # ---- arm and gripper -------------------------------------------------------------------
    def arm_joints(self) -> tuple[float, ...]:
        return self._joints

    def move_arm_joints(self, joints: Sequence[float]) -> MotionResult:
        self._joints = check_joints(joints, self._desc.dof)
        self.log.append("move_arm_joints")
        return MotionResult(True)

    def move_arm_pose(self, tcp_to_base: Pose) -> MotionResult:
        target = check_pose(tcp_to_base, "tcp_to_base")
        self.log.append("move_arm_pose")
        if np.linalg.norm(target[:3, 3] - self._desc.arm_mount[:3, 3]) > self._desc.reach_m:
            return MotionResult(False, "target beyond the arm's reach")
        self._tcp = target
        self._carry()
        return MotionResult(True)

    def move_arm_line(self, tcp_to_base: Pose) -> MotionResult:
        """No kinematics here: a straight line ends where a pose move does."""
        return self.move_arm_pose(tcp_to_base)

    def tcp_pose(self) -> Pose:
        return np.asarray(self._tcp).copy()

    def _tcp_world(self) -> NDArray[np.float64]:
        return (self.base_pose() @ self._tcp)[:3, 3]

    def _carry(self) -> None:
        if self._held is not None:
            self.objects[self._held] = self._tcp_world()

    def open_gripper(self) -> None:
        self.log.append("open_gripper")
        self._held = None

    def close_gripper(self) -> bool:
        self.log.append("close_gripper")
        if self._held is None and self.objects:
            tcp = self._tcp_world()
            name, pos = min(self.objects.items(), key=lambda kv: np.linalg.norm(kv[1] - tcp))
            if np.linalg.norm(pos - tcp) <= self._desc.gripper_width_m / 2:
                self._held = name
        return self._held is not None

    def is_holding(self) -> bool:
        return self._held is not None

    # ---- observations ----------------------------------------------------------------------
    def capture_observations(self, out: Path, observation_id: str | None = None) -> Observation:
        out = Path(out)
        if (out / "scan.json").exists():
            raise RobotError(f"{out}: already holds an observation; choose a new folder")
        intr = self._desc.intrinsics_at(*(self.image_size or (None, None)))
        obs_id = observation_id or f"obs-{self._captures}"
        self._captures += 1
        base = self.base_pose()
        frames: list[RGBDFrame] = []
        skipped: list[str] = []
        with NativeScanWriter(
            out, meta={"source": "dovsg.robot.dummy", "robot": self._desc.name}
        ) as w:
            for pose in self._desc.observation_poses:
                if pose.camera_to_base is None:
                    skipped.append(f"{pose.name}: the dummy robot needs camera_to_base")
                    continue
                rgb, depth = floor_view(base @ pose.camera_to_base, intr)
                empty = np.zeros(depth.shape, dtype=bool)
                frame = RGBDFrame(
                    rgb,
                    depth,
                    intr,
                    None,
                    f"{obs_id}-{pose.name}",
                    len(frames),
                    observation_id=obs_id,
                    camera_to_base=pose.camera_to_base,
                    base_pose_guess=base,
                    robot_mask=empty,
                    held_mask=empty if self._held is not None else None,
                )
                w.add(frame)
                frames.append(frame)
            if not frames:
                raise RobotError(f"{self._desc.source}: no observation pose has camera_to_base")
        self.log.append(f"capture_observations {obs_id}")
        return Observation(out, obs_id, frames, skipped)
