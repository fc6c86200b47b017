"""The task executor: runs a plan's subtasks (Go to, Pick up, Place) on any
:class:`~dovsg.robot.protocol.Robot`, keeping the memory current (method step 16).

Each subtask is grounded on the memory as it is *now* (earlier subtasks may have moved
things), then executed: Go to plans on the occupancy grid of the memory's voxels and follows
the path with the PID follower; Pick up computes heuristic grasps from the object's points in
the base frame, ranked from the current TCP pose, approaches from ``pregrasp_m`` back, closes,
lifts ``lift_m``; Place drops at the paper's drop-height pose. After an arrival and after every
Pick up and Place, the robot captures observations and the injected :class:`MemoryUpdater`
(the change/update pipeline: relocalisation, fusion, graph update) returns the new memory and
the relocalised base pose, which corrects the odometry. A failed subtask is retried up to
``executor.max_attempts`` times (a failed grounding target is excluded on the next try); the
episode log records every attempt and is JSON-ready.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.graph.scene_graph import SceneGraph
from dovsg.manipulation import GraspError, heuristic_grasps, place_pose, rank_grasps
from dovsg.mapping.objects import MapObject
from dovsg.navigation import (
    BandRadius,
    NavigationError,
    PathFollower,
    build_grid,
    drive,
    layered_traversable,
    plan_path,
    split_profile,
)
from dovsg.perception.base import TextEncoder
from dovsg.planning.grounding import Grounded, NotFound, ground
from dovsg.planning.plan import GO_TO, PICK_UP, PLACE, Subtask
from dovsg.robot.base_motion import matrix_to_pose
from dovsg.robot.protocol import Observation, Robot
from dovsg.types import Pose


@dataclass
class Memory:
    objects: list[MapObject]
    graph: SceneGraph


@dataclass(frozen=True)
class MemoryUpdate:
    memory: Memory
    base_to_world: Pose | None = None  # the relocalised base pose, None: keep the odometry


MemoryUpdater = Callable[[Memory, Observation], MemoryUpdate]
"""The change/update pipeline as the executor sees it: memory + observation -> new memory
and the relocalised base pose."""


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


class Executor:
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
    ) -> None:
        self.robot, self.memory, self.encoder = robot, memory, encoder
        self.cfg = cfg or Config()
        self.radius_m = robot.description.base_radius_m if radius_m is None else radius_m
        # per-height radii (e.g. dovsg.navigation.bench.height_profile); the bands up to the
        # first much wider than the base are for driving, all of them for turning in place
        self.profile = profile
        self.update, self.work_dir = update, work_dir
        self.observations = 0
        self.log: list[SubtaskLog] = []

    # ---- memory --------------------------------------------------------------------------
    def observe(self) -> None:
        """Capture, update the memory, take the relocalised pose (no updater: nothing)."""
        if self.update is None or self.work_dir is None:
            return
        self.observations += 1
        obs = self.robot.capture_observations(
            self.work_dir / f"obs_{self.observations:03d}", f"obs_{self.observations:03d}"
        )
        out = self.update(self.memory, obs)
        self.memory = out.memory
        if out.base_to_world is not None:
            self.robot.set_base_pose_estimate(out.base_to_world)

    def _ground(self, phrase: str, exclude: frozenset[str]) -> Grounded | NotFound:
        return ground(
            phrase,
            self.memory.objects,
            self.memory.graph,
            self.encoder,
            self.cfg.grounding,
            self.cfg.graph,
            exclude,
        )

    def _to_base(self, points: np.ndarray) -> np.ndarray:
        inv = np.linalg.inv(self.robot.base_pose())
        return np.asarray(points @ inv[:3, :3].T + inv[:3, 3], dtype=np.float64)

    # ---- skills --------------------------------------------------------------------------
    def go_to(self, target: Grounded) -> Attempt:
        nav = self.cfg.navigation
        voxels = [o.voxels for o in self.memory.objects]
        grid = build_grid(voxels, nav)
        free = turn_free = None
        if self.profile:
            drive_bands, _ = split_profile(self.profile, self.robot.description.base_radius_m)
            _, free = layered_traversable(voxels, drive_bands, nav)
            _, turn_free = layered_traversable(voxels, self.profile, nav)
        x, y, _ = matrix_to_pose(self.robot.base_pose())
        try:
            plan = plan_path(
                grid,
                self.radius_m,
                (x, y),
                target.points,
                nav.standoff_m,
                max_distance_m=nav.max_goal_distance_m,
                free=free,
                turn_free=turn_free,
            )
        except NavigationError as exc:
            return Attempt(False, f"no path: {exc}", target.id)
        follower = PathFollower(plan.waypoints, plan.goal.yaw, nav)

        def send(v: float, w: float, dt: float) -> tuple[bool, str]:
            res = self.robot.move_base_velocity(v, w, dt)
            return res.ok, res.reason

        res = drive(follower, lambda: matrix_to_pose(self.robot.base_pose()), send)
        detail = {"goal": [plan.goal.x, plan.goal.y, plan.goal.yaw], "ticks": res.steps}
        return Attempt(res.reached, res.message, target.id, detail)

    def pick_up(self, target: Grounded) -> Attempt:
        mc = self.cfg.manipulation
        if self.robot.is_holding():
            return Attempt(False, "the gripper is not empty", target.id)
        try:
            cands = rank_grasps(
                heuristic_grasps(self._to_base(target.points), mc), self.robot.tcp_pose(), mc
            )
        except GraspError as exc:
            return Attempt(False, str(exc), target.id)
        opening = self.robot.description.gripper_width_m
        reasons = [
            f"{c.kind}: {c.width_m:.3f} m wider than the gripper"
            for c in cands
            if c.width_m >= opening
        ]
        cands = [c for c in cands if c.width_m < opening]
        home = self.robot.arm_joints()
        for cand in cands:
            grasp = cand.tcp_to_base
            pre = grasp.copy()
            pre[:3, 3] -= mc.pregrasp_m * grasp[:3, 2]
            lift = grasp.copy()
            lift[2, 3] += mc.lift_m
            self.robot.open_gripper()
            for step, motion in (("pre-grasp", "pose"), ("grasp", "line")):
                pose = pre if step == "pre-grasp" else grasp
                mv = self.robot.move_arm_pose if motion == "pose" else self.robot.move_arm_line
                res = mv(pose)
                if not res.ok:
                    reasons.append(f"{cand.kind} {step}: {res.reason}")
                    break
            else:
                self.robot.close_gripper()
                self.robot.move_arm_line(lift)
                if self.robot.is_holding():
                    self.robot.move_arm_joints(home)
                    return Attempt(True, "", target.id, {"grasp": cand.kind})
                reasons.append(f"{cand.kind}: nothing held after closing")
                self.robot.open_gripper()
            self.robot.move_arm_joints(home)
        return Attempt(False, "; ".join(reasons), target.id)

    def place(self, target: Grounded) -> Attempt:
        mc = self.cfg.manipulation
        if not self.robot.is_holding():
            return Attempt(False, "nothing in the gripper to place", target.id)
        tcp = self.robot.tcp_pose()
        yaw = float(np.arctan2(tcp[1, 1], tcp[0, 1]))
        try:
            drop = place_pose(self._to_base(target.points), yaw, mc)
        except GraspError as exc:
            return Attempt(False, str(exc), target.id)
        home = self.robot.arm_joints()
        res = self.robot.move_arm_pose(drop)
        if not res.ok:
            return Attempt(False, f"drop pose: {res.reason}", target.id)
        self.robot.open_gripper()
        self.robot.move_arm_joints(home)
        ok = not self.robot.is_holding()
        return Attempt(ok, "" if ok else "still holding after opening", target.id)

    # ---- the loop ------------------------------------------------------------------------
    def run_subtask(self, sub: Subtask) -> SubtaskLog:
        entry = SubtaskLog(sub)
        phrase = sub.object2 if sub.action == PLACE and sub.object2 else sub.object1
        skill: dict[str, Callable[[Grounded], Attempt]] = {
            GO_TO: self.go_to,
            PICK_UP: self.pick_up,
            PLACE: self.place,
        }
        if sub.action not in skill:
            entry.attempts.append(Attempt(False, f"unknown action {sub.action!r}"))
            return entry
        failed: set[str] = set()
        for _ in range(max(1, self.cfg.executor.max_attempts)):
            target = self._ground(phrase, frozenset(failed))
            if isinstance(target, NotFound):
                entry.attempts.append(Attempt(False, f"not found: {target.reason}"))
                break
            attempt = skill[sub.action](target)
            entry.attempts.append(attempt)
            self.observe()
            if attempt.ok:
                break
            if sub.action == GO_TO and "no path" in attempt.reason:
                failed.add(target.id)  # unreachable: try the next best match
        return entry

    def run(self, subtasks: list[Subtask]) -> list[SubtaskLog]:
        """All subtasks in order; stops at the first that fails after its retries."""
        for sub in subtasks:
            entry = self.run_subtask(sub)
            self.log.append(entry)
            if not entry.ok:
                break
        return self.log

    def episode(self) -> dict[str, Any]:
        return {
            "ok": bool(self.log) and all(e.ok for e in self.log),
            "subtasks": [e.to_dict() for e in self.log],
            "observations": self.observations,
        }
