"""The executor's state and the helpers its skills share (robot frames, the path log, the
monitor, the navigation masks, arm motions); :mod:`dovsg.robot.executor` runs the plan."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dovsg.config import Config
from dovsg.manipulation import (
    HeldObject,
)
from dovsg.navigation import (
    BandRadius,
    RobotMasks,
    robot_masks,
)
from dovsg.perception.base import TextEncoder
from dovsg.planning.grounding import Grounded
from dovsg.planning.plan import Subtask
from dovsg.robot.base_motion import matrix_to_pose
from dovsg.robot.memory_link import (
    Memory,
    MemoryUpdater,
)
from dovsg.robot.protocol import MotionResult, Robot
from dovsg.types import Pose

if TYPE_CHECKING:
    from dovsg.robot.live_perception import LivePerception


Monitor = Callable[[str, Subtask, Grounded], None]
"""Called at moments a benchmark judges on the simulator's truth: ``("lifted", sub, target)``
right after a successful lift (before the arm goes home), ``("arrived", ...)`` after a Go to,
``("released", ...)`` after a Place opened the gripper."""


@dataclass
class Attempt:
    ok: bool
    reason: str = ""
    target_id: str | None = None
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass
class SubtaskLog:
    subtask: Subtask
    attempts: list[Attempt] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return bool(self.attempts) and self.attempts[-1].ok

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.subtask.to_dict(),
            "ok": self.ok,
            "attempts": [a.__dict__ for a in self.attempts],
        }


class ExecutorBase:
    """What every skill reads and writes: the robot, the memory, the held object, the logs."""

    def __init__(
        self,
        robot: Robot,
        memory: Memory,
        encoder: TextEncoder,
        cfg: Config | None = None,
        *,
        radius_m: float | None = None,
        profile: list[BandRadius] | None = None,
        update: MemoryUpdater | None = None,
        work_dir: Path | None = None,
        live: LivePerception | None = None,
        monitor: Monitor | None = None,
    ) -> None:
        self.robot, self.memory, self.encoder = robot, memory, encoder
        self.cfg = cfg or Config()
        self.radius_m = robot.description.base_radius_m if radius_m is None else radius_m
        # per-height radii (e.g. dovsg.navigation.bench.height_profile); the bands up to the
        # first much wider than the base are for driving, all of them for turning in place
        self.profile = profile
        self.update, self.work_dir = update, work_dir
        self.live, self.monitor = live, monitor
        self.observations = 0
        self.log: list[SubtaskLog] = []
        self.replans: list[dict[str, Any]] = []  # each re-plan: after which entry, why, what
        self.completed = False  # the last plan ran to its end
        self.not_attempted = 0  # subtasks left when the episode stopped
        self.start_pose = matrix_to_pose(robot.base_pose())  # "Go to back" returns here
        self.held_id: str | None = None  # memory id of the object in the gripper
        self._grasp_world: Pose | None = None  # gripper (TCP) in the world at the grasp
        self._held: HeldObject | None = None  # the held object's points in the TCP frame
        self._moved: Pose | None = None  # the held object's motion from grasp to release
        self._sub: Subtask | None = None  # the subtask running (for the monitor)
        # where the base went (its estimate; the truth too when the robot knows it: a
        # simulator) and where it observed, for plots
        self.path_xy: list[tuple[float, float]] = []
        self.true_path_xy: list[tuple[float, float]] = []
        self.stops_xy: list[tuple[float, float]] = []
        # where the base bumped into something: obstacles for every later plan (the map may
        # not hold them: a drawer opened after the scan, a leg under a table top)
        self.bumps_xy: list[tuple[float, float]] = []
        # phrase -> the object the last counted Go to of that phrase reached: a Pick up or
        # Place of the same phrase acts on it (when the Go to fell back to a second match)
        self.visited: dict[str, str] = {}

    def _to_base(self, points: np.ndarray) -> np.ndarray:
        inv = np.linalg.inv(self.robot.base_pose())
        return np.asarray(points @ inv[:3, :3].T + inv[:3, 3], dtype=np.float64)

    def _xy(self) -> tuple[tuple[float, float], tuple[float, float] | None]:
        x, y, _ = matrix_to_pose(self.robot.base_pose())
        truth = getattr(self.robot, "true_base_pose", None)
        if truth is None:
            return (round(x, 3), round(y, 3)), None
        tx, ty, _ = matrix_to_pose(truth())
        return (round(x, 3), round(y, 3)), (round(tx, 3), round(ty, 3))

    def _record(self) -> None:
        est, true = self._xy()
        self.path_xy.append(est)
        if true is not None:
            self.true_path_xy.append(true)

    def _tell(self, moment: str, target: Grounded) -> None:
        if self.monitor is not None and self._sub is not None:
            self.monitor(moment, self._sub, target)

    # ---- skills --------------------------------------------------------------------------
    def _masks(self) -> RobotMasks:
        """The grid and the drive / turn masks on the memory as it is now, with the bumps."""
        bumps = np.asarray(self.bumps_xy, dtype=np.float64).reshape(-1, 2)
        if len(bumps):  # a contact marks the cells around it (the part is a few cm wide)
            ring = self.cfg.navigation.cell_m * np.array(
                [[0, 0], [1, 0], [-1, 0], [0, 1], [0, -1], [1, 1], [1, -1], [-1, 1], [-1, -1]]
            )
            bumps = (bumps[:, None, :] + ring[None]).reshape(-1, 2)
        return robot_masks(
            [o.voxels for o in self.memory.objects],
            self.profile,
            self.radius_m,
            self.cfg.navigation,
            floor_xy=self.memory.floor_xy,
            obstacles_xy=bumps,
        )

    def _step_towards(self, point: np.ndarray, distance_m: float) -> float:
        """Turn to face ``point`` and drive up to ``distance_m`` towards it (the robot stops
        short of any collision); returns the distance the odometry counted."""
        return step_towards(self.robot, self.cfg, point, distance_m)

    def _via_above(self, pose: Pose) -> MotionResult:
        """``pose`` reached from ``executor.approach_above_m`` straight above it, down a line;
        the first refusal's result when neither works."""
        return via_above(self.robot, self.cfg, pose)

    def _clear_and_home(self, released: Pose, home: tuple[float, ...]) -> None:
        """After a release: back out along the approach (up for a top-down gripper, away for
        a side one, whose fingers still straddle the object), then home; when the swing home
        is refused, from higher up."""
        back = released.copy()
        back[:3, 3] -= self.cfg.manipulation.pregrasp_m * released[:3, 2]
        self.robot.move_arm_line(back)
        if self.robot.move_arm_joints(home).ok:
            return
        up = self.robot.tcp_pose()
        up[2, 3] += self.cfg.manipulation.lift_m
        self.robot.move_arm_line(up)
        self.robot.move_arm_joints(home)

    def _retreat(self, pre: Pose, home: tuple[float, ...]) -> None:
        """Back out along the approach to the pre-grasp, then home (each may be refused)."""
        self.robot.move_arm_line(pre)
        self.robot.move_arm_joints(home)


def step_towards(robot: Robot, cfg: Config, point: np.ndarray, distance_m: float) -> float:
    """Turn ``robot`` to face ``point`` and drive up to ``distance_m`` towards it (it stops
    short of any collision); the distance the odometry counted (the draw's arm check uses
    this too)."""
    x, y, yaw = matrix_to_pose(robot.base_pose())
    turn = float(np.arctan2(point[1] - y, point[0] - x)) - yaw
    turn = float((turn + np.pi) % (2 * np.pi) - np.pi)
    nav = cfg.navigation
    w = np.deg2rad(nav.max_angular_deg_s) * np.sign(turn)
    if abs(turn) > 1e-3:
        robot.move_base_velocity(0.0, float(w), abs(turn) / abs(float(w)))
    res = robot.move_base_velocity(
        nav.max_linear_mps / 2, 0.0, distance_m / (nav.max_linear_mps / 2)
    )
    return round(float(res.travelled_m), 3)


def via_above(robot: Robot, cfg: Config, pose: Pose) -> MotionResult:
    """``pose`` reached from ``executor.approach_above_m`` straight above it, down a line;
    the first refusal's result when neither works."""
    above = pose.copy()
    above[2, 3] += cfg.executor.approach_above_m
    first = robot.move_arm_pose(above)
    if not first.ok:
        return first
    return robot.move_arm_line(pose)  # refused: the arm stays above (caller: home)
