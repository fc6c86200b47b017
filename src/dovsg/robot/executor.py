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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.manipulation import (
    GraspError,
    HeldObject,
    PlaceCandidate,
    feasible_grasps,
    held_from_grasp,
    out_of_reach_by,
    place_candidates,
    rank_grasps,
)
from dovsg.navigation import (
    BandRadius,
    NavigationError,
    PathFollower,
    RobotMasks,
    drive,
    plan_path,
    robot_masks,
)
from dovsg.perception.base import TextEncoder
from dovsg.planning.grounding import Grounded, NotFound, ground
from dovsg.planning.plan import BACK, GO_TO, PICK_UP, PLACE, Subtask
from dovsg.robot.base_motion import matrix_to_pose
from dovsg.robot.memory_link import (
    ARRIVED,
    FAILED,
    PICKED,
    PLACED,
    EventAware,
    Memory,
    MemoryUpdate,
    MemoryUpdater,
    SkillEvent,
)
from dovsg.robot.protocol import Collision, MotionResult, Robot
from dovsg.robot.replan import Replan
from dovsg.types import Pose

if TYPE_CHECKING:
    from dovsg.robot.live_perception import LivePerception

__all__ = ["Attempt", "Executor", "Memory", "MemoryUpdate", "MemoryUpdater", "SubtaskLog"]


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

    # ---- memory --------------------------------------------------------------------------
    def observe(self, event: SkillEvent) -> dict[str, Any] | None:
        """Capture, update the memory, take the relocalised pose (no updater: nothing)."""
        if self.update is None or self.work_dir is None:
            return None
        self.observations += 1
        self.stops_xy.append(self._xy()[0])
        name = f"obs_{self.observations:03d}"
        obs = self.robot.capture_observations(self.work_dir / name, name)
        if isinstance(self.update, EventAware):
            self.update.skill_event(event)
        out = self.update(self.memory, obs)
        self.memory = out.memory
        if out.base_to_world is not None:
            self.robot.set_base_pose_estimate(out.base_to_world)
        return {"observation": name, "relocalised": out.base_to_world is not None, **out.info}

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

    def _visited_or_ground(self, phrase: str, exclude: frozenset[str]) -> Grounded | NotFound:
        """The object the last Go to of ``phrase`` reached, while the memory holds it; else
        the grounding of ``phrase``."""
        oid = self.visited.get(phrase.strip().lower())
        obj = next((o for o in self.memory.objects if o.id == oid), None)
        if obj is None or oid in exclude or not len(obj.voxels):
            return self._ground(phrase, exclude)
        pts = obj.voxels.centres()
        return Grounded(phrase, obj.id, obj.label, 1.0, pts, pts.mean(axis=0))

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

    def arrival_problem(self, target: Grounded) -> str:
        """Why the base, where it now believes it is, does not meet the arrival test for
        ``target``'s points ('' when it does): within the goal distance (+ slack) of the
        nearest point, facing it within ``executor.arrival_yaw_deg``. Run after the memory
        update on arrival: a moved object shows up there."""
        ex = self.cfg.executor
        x, y, yaw = matrix_to_pose(self.robot.base_pose())
        tp = np.asarray(target.points, dtype=np.float64).reshape(-1, 3)[:, :2]
        if not len(tp):
            return "target has no points"
        d = np.hypot(tp[:, 0] - x, tp[:, 1] - y)
        k = int(np.argmin(d))
        limit = self.cfg.navigation.max_goal_distance_m + ex.arrival_slack_m
        if d[k] > limit:
            return f"{target.label} ({target.id}) is {d[k]:.2f} m away (> {limit:.2f} m)"
        bearing = float(np.arctan2(tp[k, 1] - y, tp[k, 0] - x))
        err = abs(float(np.rad2deg((bearing - yaw + np.pi) % (2 * np.pi) - np.pi)))
        if err > ex.arrival_yaw_deg:
            return f"facing {target.label} ({target.id}) {err:.0f} deg off"
        return ""

    def _face(self, target: Grounded) -> float:
        """Turn in place to face the target's nearest point from where the base now is (the
        goal's yaw faced it from the goal cell's centre; the base stops a few cm off it, and the
        update may have moved the point). Returns the turn in degrees (0: none needed)."""
        x, y, yaw = matrix_to_pose(self.robot.base_pose())
        tp = np.asarray(target.points, dtype=np.float64).reshape(-1, 3)[:, :2]
        if not len(tp):
            return 0.0
        k = int(np.argmin(np.hypot(tp[:, 0] - x, tp[:, 1] - y)))
        turn = float(np.arctan2(tp[k, 1] - y, tp[k, 0] - x)) - yaw
        turn = float((turn + np.pi) % (2 * np.pi) - np.pi)
        if abs(np.rad2deg(turn)) <= self.cfg.executor.reface_deg:
            return 0.0
        w = float(np.deg2rad(self.cfg.navigation.max_angular_deg_s) / 2) * float(np.sign(turn))
        res = self.robot.move_base_velocity(0.0, w, abs(turn) / abs(w))
        return round(float(np.rad2deg(turn)), 1) if res.ok else 0.0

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

    def _step_towards(self, point: np.ndarray, distance_m: float) -> float:
        """Turn to face ``point`` and drive up to ``distance_m`` towards it (the robot stops
        short of any collision); returns the distance the odometry counted."""
        x, y, yaw = matrix_to_pose(self.robot.base_pose())
        turn = float(np.arctan2(point[1] - y, point[0] - x)) - yaw
        turn = float((turn + np.pi) % (2 * np.pi) - np.pi)
        nav = self.cfg.navigation
        w = np.deg2rad(nav.max_angular_deg_s) * np.sign(turn)
        if abs(turn) > 1e-3:
            self.robot.move_base_velocity(0.0, float(w), abs(turn) / abs(float(w)))
        res = self.robot.move_base_velocity(
            nav.max_linear_mps / 2, 0.0, distance_m / (nav.max_linear_mps / 2)
        )
        return round(float(res.travelled_m), 3)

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
            # the pre-grasp back along the approach; a shorter one when the arm cannot reach
            # that far (an object at the edge of the reach)
            for back in (mc.pregrasp_m, mc.pregrasp_m / 2):
                pre = grasp.copy()
                pre[:3, 3] -= back * grasp[:3, 2]
                res = self.robot.move_arm_pose(pre)
                if not res.ok and res.collision is not None:
                    # the swing from home sweeps the arm through a neighbour (a counter's
                    # edge over an open drawer): reach a pose above first, then go down
                    res = self._via_above(pre)
                if res.ok:
                    break
                reasons.append(f"{cand.kind} pre-grasp {back:.2f} m: {res.reason}")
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
            self.robot.move_arm_line(away)
            self.robot.move_arm_joints(home)
            self.held_id, self._grasp_world = target.id, grasp_world
            self._held = held_from_grasp(points, grasp, cand.kind)
            return Attempt(
                True,
                "",
                target.id,
                {**detail, "grasp": cand.kind, "tier": cand.tier, "width_m": cand.width_m},
            )
        return Attempt(False, "; ".join(reasons), target.id, detail)

    def _via_above(self, pose: Pose) -> MotionResult:
        """``pose`` reached from ``executor.approach_above_m`` straight above it, down a line;
        the first refusal's result when neither works."""
        above = pose.copy()
        above[2, 3] += self.cfg.executor.approach_above_m
        first = self.robot.move_arm_pose(above)
        if not first.ok:
            return first
        return self.robot.move_arm_line(pose)  # refused: the arm stays above (caller: home)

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
        if attempt.ok or not _out_of_reach(attempt.reason):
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
            if _out_of_reach(again.reason):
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
            res = self.robot.move_arm_pose(cand.pre)
            if not res.ok:
                x, y = cand.centre_xy
                reasons.append(f"{cand.kind} drop pose at ({x:.2f}, {y:.2f}): {res.reason}")
                continue
            # down to the release height (halfway when a rim is in the way; else release here)
            lowered = 0.0
            if cand.release[2, 3] < cand.pre[2, 3] - 1e-3:
                half = cand.release.copy()
                half[2, 3] = (cand.pre[2, 3] + cand.release[2, 3]) / 2
                for pose in (cand.release, half):
                    if self.robot.move_arm_line(pose).ok:
                        lowered = float(cand.pre[2, 3] - pose[2, 3])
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
            if reasons:
                detail["refused"] = reasons
            if ok and self._grasp_world is not None:
                # the object moved as the gripper did between the grasp and the release
                self._moved = release_world @ np.linalg.inv(self._grasp_world)
                detail["moved_m"] = round(float(np.linalg.norm(self._moved[:3, 3])), 3)
            return Attempt(ok, "" if ok else "still holding after opening", target.id, detail)
        return Attempt(False, "drop pose: " + "; ".join(reasons), target.id, {})

    # ---- the loop ------------------------------------------------------------------------
    def _back_target(self) -> Grounded:
        x, y, _ = self.start_pose
        pt = np.array([[x, y, 0.0]])
        return Grounded(BACK, BACK, BACK, 1.0, pt, pt[0])

    def _event(self, sub: Subtask, attempt: Attempt) -> SkillEvent:
        if not attempt.ok:
            return SkillEvent(FAILED)
        if sub.action == PICK_UP:
            return SkillEvent(PICKED, self.held_id)
        if sub.action == PLACE:
            held, self.held_id, self._grasp_world = self.held_id, None, None
            self._held = None
            moved, self._moved = self._moved, None
            return SkillEvent(PLACED, held, moved)
        return SkillEvent(ARRIVED)

    def run_subtask(self, sub: Subtask) -> SubtaskLog:
        entry = SubtaskLog(sub)
        self._sub = sub
        phrase = sub.object2 if sub.action == PLACE and sub.object2 else sub.object1
        if sub.action not in (GO_TO, PICK_UP, PLACE):
            entry.attempts.append(Attempt(False, f"unknown action {sub.action!r}"))
            return entry
        failed: set[str] = set()
        tries = max(1, self.cfg.executor.max_attempts)
        stops = 0  # Go to: re-plans after a stop, on top of the tries
        while len(entry.attempts) < tries + stops:
            back = sub.action == GO_TO and phrase.strip().lower() == BACK
            if back:
                target: Grounded | NotFound = self._back_target()
            elif sub.action == GO_TO:
                target = self._ground(phrase, frozenset(failed))
            else:
                target = self._visited_or_ground(phrase, frozenset(failed))
            if isinstance(target, NotFound):
                entry.attempts.append(Attempt(False, f"not found: {target.reason}"))
                break
            if sub.action == GO_TO:
                attempt = self.go_to(target)
                entry.attempts.append(attempt)
                upd = self.observe(self._event(sub, attempt))
                if upd is not None:
                    attempt.detail["memory_update"] = upd
                if attempt.ok and not back:
                    # the update on arrival may show the target elsewhere (it was moved):
                    # then this arrival is not one; the next try plans on the new memory
                    now = self._ground(phrase, frozenset(failed))
                    problem = self.arrival_problem(now) if isinstance(now, Grounded) else ""
                    if problem:
                        attempt.ok = False
                        attempt.reason = f"after the memory update: {problem}"
                        continue
                    there = now if isinstance(now, Grounded) else target
                    turned = self._face(there)
                    if turned:
                        attempt.detail["refaced_deg"] = turned
                    self.visited[phrase.strip().lower()] = there.id
                    self._tell("arrived", there)
                if attempt.ok:
                    break
                if "no path" in attempt.reason:
                    failed.add(target.id)  # unreachable: try the next best match
                elif attempt.detail.get("bump_xy") and stops < self.cfg.executor.stop_replans:
                    stops += 1  # a stop re-plans around the contact without using a try
                continue
            elif sub.action == PICK_UP:
                attempt = self.pick_up(target)
            else:
                attempt = self.place(target)
            entry.attempts.append(attempt)
            upd = self.observe(self._event(sub, attempt))
            if upd is not None:
                attempt.detail["memory_update"] = upd
            if attempt.ok:
                break
        return entry

    def run(self, subtasks: list[Subtask], replan: Replan | None = None) -> list[SubtaskLog]:
        """All subtasks in order; stops at the first that fails after its retries, unless
        ``replan`` (bounded by ``executor.max_replans``) gives a new rest of the plan."""
        queue = list(subtasks)
        self.completed = False
        while queue:
            sub = queue.pop(0)
            entry = self.run_subtask(sub)
            self.log.append(entry)
            if entry.ok:
                continue
            left = [sub, *queue]
            new = None
            if replan is not None and len(self.replans) < self.cfg.executor.max_replans:
                new = replan(self.log, left, self.memory)
            if not new:
                self.not_attempted = len(queue)
                return self.log
            self.replans.append(
                {
                    "after": len(self.log),
                    "failed": sub.to_dict(),
                    "reason": entry.attempts[-1].reason if entry.attempts else "",
                    "plan": [s.to_dict() for s in new],
                }
            )
            queue = list(new)
        self.completed, self.not_attempted = True, 0
        return self.log

    def episode(self) -> dict[str, Any]:
        return {
            # done when the last plan (the first, or a re-plan) ran to its end
            "ok": bool(self.log) and self.completed,
            "replans": self.replans,
            "not_attempted": self.not_attempted,
            "subtasks": [e.to_dict() for e in self.log],
            "observations": self.observations,
            "memory_version": self.memory.version,
            "path_xy": self.path_xy,
            "true_path_xy": self.true_path_xy,
            "stops_xy": self.stops_xy,
        }


def _horizontal(v: np.ndarray) -> np.ndarray:
    """The unit horizontal part of ``v`` (zero for a vertical ``v``)."""
    h = np.array([v[0], v[1], 0.0])
    n = float(np.linalg.norm(h))
    return h / n if n > 1e-6 else np.zeros(3)


def _reach_shortfall(reason: str) -> float:
    """The smallest excess over the arm's reach the robot reported ("(0.71 m > 0.7 m)"), 0
    when none was reported: how much closer the shoulder must come for the nearest pose."""
    import re

    gaps = [float(d) - float(r) for d, r in re.findall(r"\((\d+\.\d+) m > (\d+\.\d+) m\)", reason)]
    return max(0.0, min(gaps)) if gaps else 0.0


def _any_out_of_reach(reason: str) -> bool:
    """Some grasp candidate failed on the arm's reach (IK)."""
    return any(
        any(k in r for k in ("IK", "inverse-kinematics", "reach")) for r in reason.split("; ")
    )


def _out_of_reach(reason: str) -> bool:
    """Every grasp candidate failed on the arm's reach (IK), none on a collision or width."""
    parts = [r for r in reason.split("; ") if r]
    return bool(parts) and all(
        any(k in r for k in ("IK", "inverse-kinematics", "reach")) for r in parts
    )
