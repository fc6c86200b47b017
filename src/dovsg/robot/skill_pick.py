"""Pick up: grasp candidates from the object's points (the paper's heuristic, then fallbacks),
approach, close, lift; step closer once when every candidate is out of reach."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dovsg.config import Config
from dovsg.manipulation import (
    GraspError,
    feasible_grasps,
    held_from_grasp,
    rank_grasps,
)
from dovsg.planning.grounding import Grounded

if TYPE_CHECKING:
    pass

from dovsg.robot.executor_base import Attempt, ExecutorBase, step_towards, via_above
from dovsg.robot.protocol import MotionResult, Robot
from dovsg.types import Pose


class PickSkill(ExecutorBase):
    """The Pick up subtask."""

    def _grasp_points(self, target: Grounded) -> tuple[np.ndarray, dict[str, Any]]:
        """The target's points in the base frame: live perception when configured (falling
        back to the memory's when it sees nothing), else the memory's."""
        if self.live is not None:
            pts, info = self.live.target_points(target)
            if pts is not None:
                return pts, {"points_from": "live", "live": info}
            return self._to_base(target.points), {"points_from": "memory", "live": info}
        return self._to_base(target.points), {"points_from": "memory"}

    def pick_up(self, target: Grounded) -> Attempt:
        attempt = self._pick_here(target)
        step = self.cfg.executor.reach_step_m
        if attempt.ok or step <= 0 or not _any_out_of_reach(attempt.reason):
            return attempt
        # a grasp failed on reach (IK; the others on other grounds: an alternative hit the
        # table): step the base towards the object and try them all again
        moved = self._step_towards(target.target_point, step)
        again = self._pick_here(target)
        again.detail["stepped_closer_m"] = moved
        if not again.ok:
            again.reason = f"{attempt.reason}; after stepping {moved:.2f} m closer: {again.reason}"
        return again

    def _pick_here(self, target: Grounded) -> Attempt:
        mc = self.cfg.manipulation
        if self.robot.is_holding():
            return Attempt(False, "the gripper is not empty", target.id)
        points, detail = self._grasp_points(target)
        opening = self.robot.description.gripper_width_m
        try:
            cands = rank_grasps(feasible_grasps(points, opening, mc), self.robot.tcp_pose(), mc)
        except GraspError as exc:
            return Attempt(False, str(exc), target.id, detail)
        reasons: list[str] = []
        home = self.robot.arm_joints()
        for cand in cands:
            grasp = cand.tcp_to_base
            lift = grasp.copy()
            lift[2, 3] += mc.lift_m
            self.robot.open_gripper()
            res, pre, refused = approach_pregrasp(self.robot, self.cfg, grasp, cand.kind)
            reasons += refused
            if not res.ok:
                self.robot.move_arm_joints(home)
                continue
            res = self.robot.move_arm_line(grasp)
            if not res.ok:
                reasons.append(f"{cand.kind} grasp: {res.reason}")
                self._retreat(pre, home)
                continue
            if not self.robot.close_gripper():
                # nothing between the fingers: open and back out the way it came (lifting
                # closed fingers through the object is what the arm would otherwise hit)
                reasons.append(f"{cand.kind}: nothing held after closing")
                self.robot.open_gripper()
                self._retreat(pre, home)
                continue
            grasp_world = self.robot.base_pose() @ self.robot.tcp_pose()
            lifted = self.robot.move_arm_line(lift)
            if not lifted.ok and "flip" in lifted.reason:
                # the straight line crosses a wrist flip: 10 cm up in joint space instead
                # (the motion is still swept for collisions, the held object included)
                lifted = self.robot.move_arm_pose(lift)
            if not lifted.ok:  # the way up is blocked or out of reach: put it back
                reasons.append(f"{cand.kind} lift: {lifted.reason}")
                self.robot.open_gripper()
                self._retreat(pre, home)
                continue
            if not self.robot.is_holding():
                reasons.append(f"{cand.kind}: dropped on the way up")
                self._retreat(pre, home)
                continue
            self._tell("lifted", target)
            # straight up first (done), then back along the approach, then home: the swing
            # home starts clear of the neighbours the object stood among
            away = lift.copy()
            away[:3, 3] -= mc.pregrasp_m * _horizontal(grasp[:3, 2])
            homed = self.robot.move_arm_line(away).ok and self.robot.move_arm_joints(home).ok
            if not homed:
                homed = self._home_from_above(home)
            self.held_id, self._grasp_world = target.id, grasp_world
            self._held = held_from_grasp(points, grasp, cand.kind)
            return Attempt(
                True,
                "",
                target.id,
                {
                    **detail,
                    "grasp": cand.kind,
                    "tier": cand.tier,
                    "width_m": cand.width_m,
                    "homed": homed,
                },
            )
        return Attempt(False, "; ".join(reasons), target.id, detail)

    def _home_from_above(self, home: tuple[float, ...]) -> bool:
        """Home with the object when the swing from where the arm is was refused: straight up
        first, in steps (an object lifted out of an opened drawer has the drawer's sides and
        the furniture's top around it; left there, the arm pins the base)."""
        step = self.cfg.executor.approach_above_m
        for _ in range(3):
            up = self.robot.tcp_pose()
            up[2, 3] += step
            if not self.robot.move_arm_line(up).ok:
                break
            if self.robot.move_arm_joints(home).ok:
                return True
        return False


def approach_pregrasp(
    robot: Robot, cfg: Config, grasp: Pose, kind: str
) -> tuple[MotionResult, Pose, list[str]]:
    """The arm to the pre-grasp of ``grasp`` (TCP in the base frame) back along the approach;
    a shorter one when the arm cannot reach that far (an object at the edge of the reach).
    Returns the last motion's result, the pre-grasp it aimed at and the refusals."""
    mc = cfg.manipulation
    reasons: list[str] = []
    for back in (mc.pregrasp_m, mc.pregrasp_m / 2):
        pre = grasp.copy()
        pre[:3, 3] -= back * grasp[:3, 2]
        res = robot.move_arm_pose(pre)
        if not res.ok and res.collision is not None:
            # the swing from home sweeps the arm through a neighbour (a counter's edge over
            # an open drawer): reach a pose above first, then go down
            res = via_above(robot, cfg, pre)
        if res.ok:
            break
        reasons.append(f"{kind} pre-grasp {back:.2f} m: {res.reason}")
    return res, pre, reasons


@dataclass(frozen=True)
class GraspReach:
    """Whether Pick up's motions reach a grasp (:func:`grasp_reach`)."""

    ok: bool
    kind: str | None = None
    reasons: tuple[str, ...] = ()
    stepped_m: float = 0.0


def grasp_reach(
    robot: Robot, cfg: Config, points_here: Callable[[], np.ndarray], toward: np.ndarray
) -> GraspReach:
    """Whether Pick up, standing where ``robot`` stands, reaches a grasp of an object:
    ``points_here()`` gives its points in the base frame where the robot stands now (as
    :meth:`PickSkill._grasp_points` does: live views, else the memory's); the same ranked
    candidates, pre-grasp approach and line in as :class:`PickSkill`, and one step closer
    (``executor.reach_step_m``, towards ``toward``, world frame) when a candidate failed on
    reach. Nothing is closed; the arm goes home after each candidate. Raises GraspError
    when the points give no grasp.

    The long-term draw asks this of task 1's object, so a trial whose object the executor
    cannot pick is not drawn."""
    mc = cfg.manipulation

    def here() -> GraspReach:
        pts = points_here()
        opening = robot.description.gripper_width_m
        cands = rank_grasps(feasible_grasps(pts, opening, mc), robot.tcp_pose(), mc)
        home = robot.arm_joints()
        reasons: list[str] = []
        for cand in cands:
            res, pre, refused = approach_pregrasp(robot, cfg, cand.tcp_to_base, cand.kind)
            reasons += refused
            if res.ok:
                line = robot.move_arm_line(cand.tcp_to_base)
                if line.ok:
                    robot.move_arm_joints(home)
                    return GraspReach(True, cand.kind, tuple(reasons))
                reasons.append(f"{cand.kind} grasp: {line.reason}")
                robot.move_arm_line(pre)
            robot.move_arm_joints(home)
        return GraspReach(False, None, tuple(reasons))

    first = here()
    step = cfg.executor.reach_step_m
    if first.ok or step <= 0 or not _any_out_of_reach("; ".join(first.reasons)):
        return first
    moved = step_towards(robot, cfg, np.asarray(toward, dtype=np.float64), step)
    again = here()
    return GraspReach(again.ok, again.kind, first.reasons + again.reasons, moved)


def _horizontal(v: np.ndarray) -> np.ndarray:
    """The unit horizontal part of ``v`` (zero for a vertical ``v``)."""
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return h / n if n > 1e-6 else np.zeros(3)


def _any_out_of_reach(reason: str) -> bool:
    """Some grasp candidate failed on the arm's reach (IK)."""
    return any(
        any(k in r for k in ("IK", "inverse-kinematics", "reach")) for r in reason.split("; ")
    )
