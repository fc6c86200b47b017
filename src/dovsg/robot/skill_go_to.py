"""Go to: plan on the memory's occupancy grid, follow with the PID follower, re-plan around a
bump; after arrival, check the target is still in reach and face it."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from dovsg.navigation import (
    NavigationError,
    PathFollower,
    drive,
    plan_path,
)
from dovsg.planning.grounding import Grounded
from dovsg.planning.plan import BACK
from dovsg.robot.base_motion import matrix_to_pose
from dovsg.robot.protocol import Collision

if TYPE_CHECKING:
    pass

from dovsg.robot.executor_base import Attempt, ExecutorBase


class GoToSkill(ExecutorBase):
    """The Go to subtask."""

    def go_to(self, target: Grounded) -> Attempt:
        nav = self.cfg.navigation
        masks = self._masks()
        x, y, _ = matrix_to_pose(self.robot.base_pose())
        back = target.id == BACK
        try:
            plan = plan_path(
                masks.grid,
                self.radius_m,
                (x, y),
                target.points,
                0.0 if back else nav.standoff_m,
                max_distance_m=nav.back_tolerance_m if back else nav.max_goal_distance_m,
                free=masks.free,
                turn_free=masks.turn_free,
                fallback_distance_m=None if back else nav.fallback_goal_distance_m,
            )
        except NavigationError as exc:
            return Attempt(False, f"no path: {exc}", target.id)
        goal_yaw = self.start_pose[2] if back else plan.goal.yaw
        follower = PathFollower(plan.waypoints, goal_yaw, nav)

        ticks = 0
        hits: list[Collision] = []

        def send(v: float, w: float, dt: float) -> tuple[bool, str]:
            nonlocal ticks
            res = self.robot.move_base_velocity(v, w, dt)
            ticks += 1
            if ticks % 5 == 0:  # 4 Hz is plenty for a plot
                self._record()
            if res.collision is not None:
                hits.append(res.collision)
            return res.ok, res.reason

        self._record()

        res = drive(follower, lambda: matrix_to_pose(self.robot.base_pose()), send)
        detail: dict[str, Any] = {
            "goal": [plan.goal.x, plan.goal.y, goal_yaw],
            "goal_distance_m": round(plan.goal.distance_m, 3),
            "ticks": res.steps,
            "path_m": round(plan.length_m, 3),
            "collided": res.collided,
        }
        if hits:
            # remember the contact (the next plan avoids it) and back away from it, so the
            # re-plan starts from a pose the base can turn in
            hx, hy, _ = hits[-1].point
            self.bumps_xy.append((round(float(hx), 3), round(float(hy), 3)))
            detail["bump_xy"] = list(self.bumps_xy[-1])
            detail["backed_off_m"] = self._back_off(nav.back_off_m)
        self._record()
        return Attempt(res.reached, res.message, target.id, detail)

    def _back_off(self, distance_m: float) -> float:
        """Reverse ``distance_m`` (slowly; a collision behind stops it); the odometry's count."""
        if distance_m <= 0:
            return 0.0
        speed = self.cfg.navigation.max_linear_mps / 3
        res = self.robot.move_base_velocity(-speed, 0.0, distance_m / speed)
        return round(float(res.travelled_m), 3)

    def arrival_problem(self, target: Grounded, facing: bool = True) -> str:
        """Why the base, where it now believes it is, does not meet the arrival test for
        ``target``'s points ('' when it does): within the goal distance (+ slack) of the
        nearest point, facing the target's near side (:func:`facing_bearing`) within
        ``executor.arrival_yaw_deg``. Run after the memory update on arrival: a moved object
        shows up there. ``facing=False``: the distance alone."""
        ex = self.cfg.executor
        x, y, yaw = matrix_to_pose(self.robot.base_pose())
        tp = np.asarray(target.points, dtype=np.float64).reshape(-1, 3)[:, :2]
        if not len(tp):
            return "target has no points"
        dist = float(np.min(np.hypot(tp[:, 0] - x, tp[:, 1] - y)))
        limit = self.cfg.navigation.max_goal_distance_m + ex.arrival_slack_m
        if dist > limit:
            return f"{target.label} ({target.id}) is {dist:.2f} m away (> {limit:.2f} m)"
        if not facing:
            return ""
        bearing = facing_bearing(tp, x, y, ex.face_band_m, ex.face_support)
        err = abs(float(np.rad2deg((bearing - yaw + np.pi) % (2 * np.pi) - np.pi)))
        if err > ex.arrival_yaw_deg:
            return f"facing {target.label} ({target.id}) {err:.0f} deg off"
        return ""

    def _face(self, target: Grounded) -> float:
        """Turn in place to face the target's near side from where the base now is (the
        goal's yaw faced it from the goal cell's centre; the base stops a few cm off it, and the
        update may have moved the points). Returns the turn in degrees (0: none needed)."""
        ex = self.cfg.executor
        x, y, yaw = matrix_to_pose(self.robot.base_pose())
        tp = np.asarray(target.points, dtype=np.float64).reshape(-1, 3)[:, :2]
        if not len(tp):
            return 0.0
        turn = facing_bearing(tp, x, y, ex.face_band_m, ex.face_support) - yaw
        turn = float((turn + np.pi) % (2 * np.pi) - np.pi)
        if abs(np.rad2deg(turn)) <= ex.reface_deg:
            return 0.0
        w = float(np.deg2rad(self.cfg.navigation.max_angular_deg_s) / 2) * float(np.sign(turn))
        res = self.robot.move_base_velocity(0.0, w, abs(turn) / abs(w))
        return round(float(np.rad2deg(turn)), 1) if res.ok else 0.0


def facing_bearing(points_xy: np.ndarray, x: float, y: float, band_m: float, support: int) -> float:
    """The bearing from (x, y) of the target's near side: the median bearing of the points
    within ``band_m`` of the ``support``-th nearest one. The single nearest point is what a
    judge on the true surface faces, but a map's nearest voxel is often a stray one a few cm
    proud of a wide face (a TV stand's: 20 deg to the side from a square stance); a band
    around a supported distance keeps the face's foot, and a small object's few points still
    decide alone."""
    d = np.hypot(points_xy[:, 0] - x, points_xy[:, 1] - y)
    k = min(max(support, 1), len(d)) - 1
    near = d <= np.partition(d, k)[k] + band_m
    bearings = np.arctan2(points_xy[near, 1] - y, points_xy[near, 0] - x)
    ref = bearings[int(np.argmin(np.where(near, d, np.inf)[near]))]
    rel = (bearings - ref + np.pi) % (2 * np.pi) - np.pi  # unwrapped around one of them
    return float(ref + np.median(rel))
