"""Place: drop points on the reachable flat top of the target (around the paper's drop-height
pose), release upright, step closer by the shortfall when none is in reach."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dovsg.manipulation import (
    GraspError,
    PlaceCandidate,
    out_of_reach_by,
    place_candidates,
)
from dovsg.planning.grounding import Grounded
from dovsg.robot.protocol import MotionResult
from dovsg.types import Pose

if TYPE_CHECKING:
    pass

from dovsg.robot.executor_base import Attempt, ExecutorBase


class PlaceSkill(ExecutorBase):
    """The Place subtask."""

    def place(self, target: Grounded) -> Attempt:
        """Put the held object down on the target: the drop centres of
        :func:`~dovsg.manipulation.place_candidates` in order (the paper's drop height first,
        then straight down to a small clearance, the object kept upright). When every one is
        out of the arm's reach, the base steps closer (by what the nearest one lacks, at least
        ``executor.reach_step_m``) once; the reason then says so."""
        if not self.robot.is_holding():
            return Attempt(False, "nothing in the gripper to place", target.id)
        try:
            cands = self._place_candidates(target)
        except GraspError as exc:
            return Attempt(False, str(exc), target.id)
        attempt = self._place_from(cands, target)
        step = self.cfg.executor.reach_step_m
        if attempt.ok or not _any_out_of_reach(attempt.reason):
            return attempt
        short, where = self._reach_gap(cands, attempt.reason)
        if step <= 0:
            return self._with_reach(attempt, short, where)
        # out of the arm's reach: step the base towards the nearest drop centre, retry
        moved = self._step_towards(np.r_[where, 0.0], max(step, short + 0.02))
        try:
            cands = self._place_candidates(target)
            again = self._place_from(cands, target)
        except GraspError as exc:
            again = Attempt(False, str(exc), target.id)
        again.detail["stepped_closer_m"] = moved
        if not again.ok:
            if _any_out_of_reach(again.reason):
                again = self._with_reach(again, *self._reach_gap(cands, again.reason))
            again.reason = f"{attempt.reason}; after stepping {moved:.2f} m closer: {again.reason}"
        return again

    def _reach_gap(
        self, cands: list[PlaceCandidate], reason: str
    ) -> tuple[float, NDArray[np.float64]]:
        """How much closer the base must come (the larger of the nearest drop centre's
        excess over ``place_max_radius_m`` and the arm's reported excess), and that centre in
        the world (xy)."""
        radius = self.cfg.manipulation.place_max_radius_m
        short = max(out_of_reach_by(cands, radius), _reach_shortfall(reason))
        nearest = min(cands, key=lambda c: float(np.hypot(*c.centre_xy)))
        where = (self.robot.base_pose() @ np.r_[nearest.centre_xy, 0.0, 1.0])[:2]
        return short, where

    @staticmethod
    def _with_reach(attempt: Attempt, short: float, where: NDArray[np.float64]) -> Attempt:
        """The signal for a navigation retry of a Place that failed on reach."""
        attempt.detail["reach_short_m"] = round(short, 3)
        attempt.detail["drop_world_xy"] = [round(float(v), 3) for v in where]
        return attempt

    def _place_candidates(self, target: Grounded) -> list[PlaceCandidate]:
        """Drop poses on the target, with the other mapped objects on it as obstacles."""
        pts = self._to_base(target.points)
        lo, hi = target.points.min(axis=0), target.points.max(axis=0)
        others = []
        for o in self.memory.objects:
            if o.id in (target.id, self.held_id) or not len(o.voxels):
                continue
            olo, ohi = o.bbox()
            if bool(np.all(ohi[:2] >= lo[:2]) and np.all(olo[:2] <= hi[:2])):
                others.append(np.asarray(o.voxels.centres(), dtype=np.float64))
        obstacles = self._to_base(np.concatenate(others)) if others else None
        return place_candidates(pts, self._held, self.cfg.manipulation, obstacles)

    def _place_from(self, cands: list[PlaceCandidate], target: Grounded) -> Attempt:
        home = self.robot.arm_joints()
        reasons: list[str] = []
        for n, cand in enumerate(cands, 1):
            res, raised = self._to_drop_pose(cand.pre, target.label)
            if not res.ok:
                x, y = cand.centre_xy
                reasons.append(f"{cand.kind} drop pose at ({x:.2f}, {y:.2f}): {res.reason}")
                self.robot.move_arm_joints(home)  # the next centre swings from home again
                continue
            # down to the release height: the lowest of a few heights down the line the arm
            # takes (a rim, or more of the held object below the gripper than its points
            # showed, stops it higher); else release where it is
            top = cand.pre[2, 3] + raised
            lowered = 0.0
            if cand.release[2, 3] < top - 1e-3:
                for frac in (1.0, 0.75, 0.5, 0.25):
                    pose = cand.release.copy()
                    pose[2, 3] = top - frac * (top - cand.release[2, 3])
                    if self.robot.move_arm_line(pose).ok:
                        lowered = float(top - pose[2, 3])
                        break
            release_world = self.robot.base_pose() @ self.robot.tcp_pose()
            self.robot.open_gripper()
            self._tell("released", target)
            self._clear_and_home(self.robot.tcp_pose(), home)
            ok = not self.robot.is_holding()
            detail: dict[str, Any] = {
                "drop": cand.kind,
                "drop_xy": [round(float(v), 3) for v in cand.centre_xy],
                "lowered_m": round(lowered, 3),
                "tried": n,
            }
            if raised:
                detail["raised_m"] = round(raised, 3)
            if reasons:
                detail["refused"] = reasons
            if ok and self._grasp_world is not None:
                # the object moved as the gripper did between the grasp and the release
                self._moved = release_world @ np.linalg.inv(self._grasp_world)
                detail["moved_m"] = round(float(np.linalg.norm(self._moved[:3, 3])), 3)
            return Attempt(ok, "" if ok else "still holding after opening", target.id, detail)
        return Attempt(False, "drop pose: " + "; ".join(reasons), target.id, {})

    def _to_drop_pose(self, pre: Pose, target_label: str) -> tuple[MotionResult, float]:
        """The arm to the drop pose ``pre``, or as close above it as it gets: when the swing
        there sweeps the held object through a neighbour (the target's own front edge, a
        candle beside the drop centre), from straight above it; when the pose itself
        collides with the target (the object hangs lower than its points showed), raised in
        thirds of ``executor.approach_above_m``. Returns the motion's result and how much
        higher the arm ended than ``pre``; every motion is still checked for collisions."""
        step = self.cfg.executor.approach_above_m / 3
        first: MotionResult | None = None
        for k in range(4):
            pose = pre.copy()
            pose[2, 3] += k * step
            res = self.robot.move_arm_pose(pose)
            if not res.ok and res.collision is not None:
                res = self._via_above(pose)
            if res.ok:
                return res, k * step
            first = first or res
            if res.collision is None or res.collision.label != target_label:
                # out of reach (higher is farther), or a neighbour in the way: released
                # higher the object would land on the neighbour, not the target
                break
        return (first or res), 0.0


def _reach_shortfall(reason: str) -> float:
    """The smallest excess over the arm's reach the robot reported ("(0.71 m > 0.7 m)"), 0
    when none was reported: how much closer the shoulder must come for the nearest pose."""
    import re

    gaps = [float(d) - float(r) for d, r in re.findall(r"\((\d+\.\d+) m > (\d+\.\d+) m\)", reason)]
    return max(0.0, min(gaps)) if gaps else 0.0


def _any_out_of_reach(reason: str) -> bool:
    """Some drop centre failed on the arm's reach alone: a step closer may bring it in reach
    (the paper's formula pose, last, may fail on a neighbour at the same time)."""
    return any(
        any(k in r for k in ("IK", "inverse-kinematics", "reach")) and "refused" not in r
        for r in reason.split("; ")
    )
