"""A PID path follower for a unicycle base (the release's gains, in ``NavigationConfig``).

Each control tick (``control_hz``) the follower looks at the next waypoint: the angular PID
acts on the heading error, the linear PID on the distance left. When the heading error is
large the base turns in place first (a unicycle cannot move sideways, and driving while
pointing away would sweep the inflated margin). After the last waypoint it turns to the goal
yaw. Outputs are clamped to ``max_linear_mps`` and ``max_angular_deg_s``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dovsg.config import NavigationConfig
from dovsg.robot.base_motion import wrap


@dataclass
class Pid:
    kp: float
    ki: float
    kd: float
    limit: float
    dt: float
    integral: float = 0.0
    previous: float | None = None

    def reset(self) -> None:
        self.integral, self.previous = 0.0, None

    def __call__(self, error: float) -> float:
        deriv = 0.0 if self.previous is None else (error - self.previous) / self.dt
        self.previous = error
        out = self.kp * error + self.ki * (self.integral + error * self.dt) + self.kd * deriv
        if abs(out) < self.limit:  # anti-windup: integrate only while unsaturated
            self.integral += error * self.dt
        return float(np.clip(out, -self.limit, self.limit))


@dataclass(frozen=True)
class FollowTolerances:
    waypoint_m: float = 0.08  # ours: pass an intermediate waypoint within this
    goal_m: float = 0.04  # ours: final position tolerance
    yaw_deg: float = 3.0  # ours: final heading tolerance (the success criterion allows 15)
    turn_first_deg: float = 25.0  # ours: turn in place above this heading error


@dataclass
class PathFollower:
    """Call :meth:`command` with the current (x, y, yaw) every ``1 / control_hz`` seconds."""

    waypoints: NDArray[np.float64]  # (N, 2), the first may be the start
    goal_yaw: float | None
    cfg: NavigationConfig = field(default_factory=NavigationConfig)
    tol: FollowTolerances = field(default_factory=FollowTolerances)
    index: int = 0
    done: bool = False

    def __post_init__(self) -> None:
        dt = 1.0 / self.cfg.control_hz
        lp, ap = self.cfg.linear_pid, self.cfg.angular_pid
        self.linear = Pid(lp[0], lp[1], lp[2], limit=self.cfg.max_linear_mps, dt=dt)
        w_max = float(np.deg2rad(self.cfg.max_angular_deg_s))
        self.angular = Pid(ap[0], ap[1], ap[2], limit=w_max, dt=dt)
        self.waypoints = np.asarray(self.waypoints, dtype=np.float64).reshape(-1, 2)
        self.index = 1 if len(self.waypoints) > 1 else 0

    @property
    def dt(self) -> float:
        return 1.0 / self.cfg.control_hz

    def _advance(self) -> None:
        self.index += 1
        self.linear.reset()
        self.angular.reset()

    def command(self, pose: tuple[float, float, float]) -> tuple[float, float]:
        """(linear m/s, angular rad/s) for this tick; (0, 0) once done."""
        x, y, yaw = pose
        last = len(self.waypoints) - 1
        while self.index <= last:
            tx, ty = self.waypoints[self.index]
            dist = float(np.hypot(tx - x, ty - y))
            tol = self.tol.goal_m if self.index == last else self.tol.waypoint_m
            if dist > tol:
                break
            self._advance()
        if self.index <= last:
            tx, ty = self.waypoints[self.index]
            dist = float(np.hypot(tx - x, ty - y))
            err = wrap(float(np.arctan2(ty - y, tx - x)) - yaw)
            w = self.angular(err)
            if abs(err) > np.deg2rad(self.tol.turn_first_deg):
                return 0.0, w
            v = self.linear(dist) * float(np.cos(err))
            return max(v, 0.0), w
        if self.goal_yaw is None:
            self.done = True
            return 0.0, 0.0
        err = wrap(self.goal_yaw - yaw)
        if abs(err) <= np.deg2rad(self.tol.yaw_deg):
            self.done = True
            return 0.0, 0.0
        return 0.0, self.angular(err)


@dataclass(frozen=True)
class DriveResult:
    reached: bool
    collided: bool
    steps: int
    message: str = ""


def drive(
    follower: PathFollower,
    get_pose: Callable[[], tuple[float, float, float]],
    send: Callable[[float, float, float], tuple[bool, str]],
    max_steps: int = 6000,
) -> DriveResult:
    """Run the follower in closed loop: ``send(v, w, dt)`` returns (ok, message); a refused
    or stopped command (a collision) ends the drive."""
    for step in range(max_steps):
        v, w = follower.command(get_pose())
        if follower.done:
            return DriveResult(True, False, step)
        ok, msg = send(v, w, follower.dt)
        if not ok:
            return DriveResult(False, True, step + 1, msg)
    return DriveResult(False, False, max_steps, f"not arrived after {max_steps} steps")


def unicycle_step(
    pose: tuple[float, float, float], v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact integration of a constant (v, w) over dt (an arc, or a line when w = 0)."""
    x, y, th = pose
    if abs(w) < 1e-9:
        return x + v * dt * np.cos(th), y + v * dt * np.sin(th), th
    th2 = th + w * dt
    r = v / w
    return (
        float(x + r * (np.sin(th2) - np.sin(th))),
        float(y - r * (np.cos(th2) - np.cos(th))),
        wrap(float(th2)),
    )
