"""A simulated mobile manipulator in a :class:`~dovsg.sim.world.SimWorld` (the Robot protocol).

* Base: a kinematic unicycle, a cylinder of the description's footprint. Every motion is swept
  (poses every few centimetres / degrees) against the walls, furniture and objects with
  ``getClosestPoints``; a waypoint path that would hit something is refused before the robot
  moves, a velocity command stops short of the hit; both report what was hit.
* Odometry: the pose the robot reports integrates what it commanded, while the world executes
  the command with drift (:mod:`dovsg.robot.base_motion`); the true pose is only for metrics.
* Arm: the description's URDF (xArm6 with gripper from pybullet_data) mounted on the base and
  moved kinematically (``resetJointState``) through IK; motor-driven joints drop held objects.
* Gripper (:mod:`dovsg.sim.sim_gripper`): closes finger increment by finger increment; an
  object touched by both fingers from between them is grasped with a fixed constraint and
  carried with the gripper.
* Camera: on the wrist (``camera_to_gripper``); observations are native observation folders
  with ``camera_to_base`` from the arm's kinematics, ``base_pose_guess`` from odometry, and
  masks of the robot's own body and of the held object from the segmentation image.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.io.native import NativeScanWriter
from dovsg.robot.base_motion import (
    DriftModel,
    DriftParams,
    Motion,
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
from dovsg.sim.kinematics import matrix_to_quat
from dovsg.sim.noise import noisy_depth
from dovsg.sim.render import View, render
from dovsg.sim.sim_gripper import SimGripper
from dovsg.sim.world import Instance, SimWorld
from dovsg.types import Intrinsics, Pose, RGBDFrame

XYYaw = tuple[float, float, float]


class SimRobot:
    """The simulated robot; implements :class:`dovsg.robot.protocol.Robot`."""

    def __init__(
        self,
        world: SimWorld,
        description: RobotDescription | None = None,
        cfg: Config | None = None,
        *,
        start: XYYaw = (0.0, 0.0, 0.0),
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.cfg = cfg or Config()
        rc = self.cfg.robot
        self._desc = description or load_description(rc.description or None)
        if self._desc.sim is None:
            raise RobotError(f"{self._desc.source}: no 'sim' section; SimRobot needs one")
        if self._desc.camera_to_gripper is None and self._desc.camera_to_base is None:
            raise RobotError(f"{self._desc.source}: no camera extrinsics")
        self.seed = rc.seed if seed is None else seed
        params = (
            DriftParams(
                rc.drift_translation_per_m,
                rc.drift_heading_deg_per_m,
                rc.drift_turn_fraction,
                rc.drift_systematic_share,
            )
            if rc.drift
            else None
        )
        self.drift = DriftModel(params, self.seed)
        self._true: XYYaw = (float(start[0]), float(start[1]), wrap(float(start[2])))
        self._estimate: XYYaw = self._true
        self._captures = 0
        self._build()
        self._joints = tuple(self._desc.home_joints)
        self._apply_pose()
        hit = self._hit_at_current(arm_only=False)
        if hit is not None:
            self.remove()
            raise RobotError(f"start pose {start} is in collision: {hit.describe()}")

    def remove(self) -> None:
        """Take the robot's bodies out of the world (a held object stays where it is)."""
        p, c = self.world.p, self.world.client
        self.gripper.drop_constraint()
        for uid in (self.arm_uid, self.base_uid):
            p.removeBody(uid, physicsClientId=c)
        self._robot_uids.clear()

    # ---- construction ------------------------------------------------------------------
    def _build(self) -> None:
        import pybullet_data

        p, c, d = self.world.p, self.world.client, self._desc
        assert d.sim is not None
        r, h = d.base_radius_m, d.base_height_m
        col = p.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=h, physicsClientId=c)
        vis = p.createVisualShape(
            p.GEOM_CYLINDER, radius=r, length=h, rgbaColor=list(d.sim.base_rgba), physicsClientId=c
        )
        self.base_uid = p.createMultiBody(0, col, vis, [0, 0, h / 2], physicsClientId=c)
        urdf = Path(pybullet_data.getDataPath()) / d.sim.urdf
        if not urdf.is_file():
            raise RobotError(f"{d.source}: sim.urdf {d.sim.urdf!r} is not in pybullet_data")
        self.arm_uid = p.loadURDF(str(urdf), useFixedBase=True, physicsClientId=c)
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        self._limits: dict[int, tuple[float, float]] = {}
        self._movable: list[int] = []
        for j in range(p.getNumJoints(self.arm_uid, physicsClientId=c)):
            info = p.getJointInfo(self.arm_uid, j, physicsClientId=c)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
            if info[2] != p.JOINT_FIXED:
                self._movable.append(j)
                self._limits[j] = (float(info[8]), float(info[9]))

        def lookup(table: dict[str, int], names: Sequence[str], what: str) -> list[int]:
            missing = [n for n in names if n not in table]
            if missing:
                raise RobotError(f"{d.source}: {d.sim.urdf} has no {what} {missing}")  # type: ignore[union-attr]
            return [table[n] for n in names]

        self._arm_j = lookup(joints, d.sim.arm_joints, "joint")
        self._finger_j = lookup(joints, d.sim.finger_joints, "joint")
        (self._gripper_l,) = lookup(links, [d.sim.gripper_link], "link")
        self._arm_links = [-1, *range(p.getNumJoints(self.arm_uid, physicsClientId=c))]
        self.gripper = SimGripper(
            self.world,
            self.arm_uid,
            d,
            self.cfg.robot,
            finger_joints=self._finger_j,
            finger_links=lookup(links, d.sim.finger_links, "link"),
            gripper_link=self._gripper_l,
            arm_links=self._arm_links,
        )
        for link in self._arm_links:  # the arm sits on the base: never a collision
            p.setCollisionFilterPair(self.base_uid, self.arm_uid, -1, link, 0, physicsClientId=c)
        self._robot_uids: set[int] = {self.base_uid, self.arm_uid}
        self._by_uid: dict[int, Instance] = {}
        self._by_link: dict[tuple[int, int], Instance] = {}
        self._refresh_instances()

    def _refresh_instances(self) -> None:
        """Index the world's instances by body and link (again when objects came or went)."""
        floor = self.world.uid_of.get("floor")
        self._by_uid = {i.uid: i for i in self.world.instances if i.link < 0 and i.uid != floor}
        self._by_link = {(i.uid, i.link): i for i in self.world.instances if i.link >= 0}
        self._indexed = len(self.world.instances)

    # ---- protocol: state ---------------------------------------------------------------
    @property
    def description(self) -> RobotDescription:
        return self._desc

    def base_pose(self) -> Pose:
        return pose_to_matrix(*self._estimate)

    def set_base_pose_estimate(self, base_to_world: Pose) -> None:
        """Replace the odometry estimate (after relocalisation)."""
        self._estimate = matrix_to_pose(check_pose(base_to_world, "base_to_world"))

    def teleport(self, pose: XYYaw) -> None:
        """Simulator only: put the robot at ``(x, y, yaw)`` and make the estimate agree
        (setting up scenarios, mapping passes). Refused where the robot would collide."""
        before = self._true, self._estimate
        self._true = self._estimate = (float(pose[0]), float(pose[1]), wrap(float(pose[2])))
        self._apply_pose()
        hit = self._hit_at_current(arm_only=False)
        if hit is not None:
            self._true, self._estimate = before
            self._apply_pose()
            raise RobotError(f"cannot teleport to {pose}: {hit.describe()}")

    def true_base_pose(self) -> Pose:
        """The ground-truth base pose: for metrics and tests only, never for the method."""
        return pose_to_matrix(*self._true)

    def arm_joints(self) -> tuple[float, ...]:
        return self._joints

    def tcp_pose(self) -> Pose:
        return (
            np.linalg.inv(self.true_base_pose()) @ self._gripper_world() @ self._desc.tcp_to_gripper
        )

    def is_holding(self) -> bool:
        return self.gripper.grasp is not None

    @property
    def held_object(self) -> str | None:
        """World key of the held object (simulator-side knowledge, for metrics and tests)."""
        g = self.gripper.grasp
        return None if g is None else g.key

    # ---- placing the bodies ------------------------------------------------------------
    def _apply_pose(self, pose: XYYaw | None = None, joints: Sequence[float] | None = None) -> None:
        p, c = self.world.p, self.world.client
        x, y, yaw = self._true if pose is None else pose
        h = self._desc.base_height_m
        q = [0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))]
        p.resetBasePositionAndOrientation(self.base_uid, [x, y, h / 2], q, physicsClientId=c)
        mount = pose_to_matrix(x, y, yaw) @ self._desc.arm_mount
        p.resetBasePositionAndOrientation(
            self.arm_uid, mount[:3, 3].tolist(), matrix_to_quat(mount), physicsClientId=c
        )
        for j, v in zip(self._arm_j, self._joints if joints is None else joints, strict=True):
            p.resetJointState(self.arm_uid, j, float(v), 0.0, physicsClientId=c)
        self.gripper.reset_fingers()
        if joints is None:
            # stiff position motors at the pose, so a world.settle() by someone else does not
            # let the arm sag; our own physics steps reset the joints after every step anyway
            targets = [*self._joints, *([self.gripper.fingers] * len(self._finger_j))]
            p.setJointMotorControlArray(
                self.arm_uid,
                [*self._arm_j, *self._finger_j],
                p.POSITION_CONTROL,
                targetPositions=targets,
                forces=[1e4] * len(targets),
                physicsClientId=c,
            )
        self.gripper.carry()

    def _gripper_world(self) -> Pose:
        return self.gripper.link_world()

    def camera_to_world(self) -> Pose:
        if self._desc.camera_to_gripper is not None:
            return self._gripper_world() @ self._desc.camera_to_gripper
        assert self._desc.camera_to_base is not None
        return self.true_base_pose() @ self._desc.camera_to_base

    def camera_to_base(self) -> Pose:
        """Camera in the base frame from the arm's kinematics (exact: no drift in the arm)."""
        return np.linalg.inv(self.true_base_pose()) @ self.camera_to_world()

    # ---- collisions --------------------------------------------------------------------
    def _instance_of(self, uid: int, link: int) -> Instance | None:
        if self._indexed != len(self.world.instances):
            self._refresh_instances()  # objects were added or removed after the robot came
        return self._by_link.get((uid, link)) or self._by_uid.get(uid)

    def _parts(self, arm_only: bool) -> list[tuple[str, int]]:
        parts = (
            [("arm", self.arm_uid)]
            if arm_only
            else [("base", self.base_uid), ("arm", self.arm_uid)]
        )
        if self.gripper.grasp is not None:
            parts.append(("held object", self.gripper.grasp.uid))
        return parts

    def _hit_at_current(self, arm_only: bool) -> Collision | None:
        """The first obstacle the robot (as placed now) touches, or None.

        Walls and furniture count within ``collision_margin_m``. Objects do too for base
        motions; an arm may touch objects (that is how it grasps) but not pass into them, and
        a held object may rest on a surface but not be pushed into it.
        """
        p, c, rc = self.world.p, self.world.client, self.cfg.robot
        margin = rc.collision_margin_m
        held = None if self.gripper.grasp is None else self.gripper.grasp.uid
        for part, uid in self._parts(arm_only):
            links = self._arm_links if uid == self.arm_uid else [-1]
            boxes = [p.getAABB(uid, link, physicsClientId=c) for link in links]
            lo = np.min([b[0] for b in boxes], axis=0) - margin
            hi = np.max([b[1] for b in boxes], axis=0) + margin
            near = p.getOverlappingObjects(lo.tolist(), hi.tolist(), physicsClientId=c) or []
            for other in sorted({u for u, _ in near}):
                if other in self._robot_uids or other == held:
                    continue
                inst = self._instance_of(other, -1)
                if inst is None:
                    continue
                if part == "held object":
                    allowed = -rc.held_contact_m
                elif arm_only and inst.category == "object":
                    allowed = -rc.arm_object_contact_m
                else:
                    allowed = margin
                pts = p.getClosestPoints(uid, other, max(allowed, 0.0), physicsClientId=c)
                for pt in pts or []:
                    if pt[8] >= allowed:
                        continue
                    hit = self._instance_of(other, pt[4]) or inst
                    return Collision(hit.label, hit.gt_id, tuple(float(v) for v in pt[6]), part)  # type: ignore[arg-type]
        return None

    def _sweep(
        self, poses: NDArray[np.float64], arm_only: bool = False
    ) -> tuple[int, Collision] | None:
        """First sample of a base path (N, 3) where the robot hits something."""
        try:
            for i, (x, y, yaw) in enumerate(poses):
                self._apply_pose((float(x), float(y), float(yaw)))
                hit = self._hit_at_current(arm_only)
                if hit is not None:
                    return i, hit
            return None
        finally:
            self._apply_pose()

    # ---- protocol: base ----------------------------------------------------------------
    def move_base(self, waypoints: Sequence[Waypoint]) -> MotionResult:
        """Drive through the waypoints; refused (nothing moves) if the path would hit anything."""
        rc = self.cfg.robot
        commanded = plan_waypoints(self._estimate, list(waypoints))
        executed = [self.drift.executed(m) for m in commanded]
        true, samples = self._true, []
        for m in executed:
            samples.append(integrate(true, m, rc.path_step_m, np.deg2rad(rc.path_step_deg)))
            true = end_pose(true, m)
        if samples:
            hit = self._sweep(np.concatenate(samples))
            if hit is not None:
                return MotionResult(False, f"path refused: {hit[1].describe()}", hit[1], 0.0)
        est = self._estimate
        for m in commanded:
            est = end_pose(est, m)
        self._true, self._estimate = true, est
        self._apply_pose()
        return MotionResult(True, travelled_m=_distance(commanded))

    def move_base_velocity(
        self, linear_mps: float, angular_rps: float, duration_s: float
    ) -> MotionResult:
        """Drive at a constant velocity; a collision stops the base at the last free pose."""
        if not all(np.isfinite([linear_mps, angular_rps, duration_s])) or duration_s < 0:
            raise RobotError("velocity command must be finite with a non-negative duration")
        rc = self.cfg.robot
        commanded = velocity_motion(linear_mps, angular_rps, duration_s)
        executed = self.drift.executed(commanded)
        n = max(1, int(np.ceil(duration_s / rc.velocity_dt_s)))
        step_m = max(abs(executed.amount) / n, 1e-6) if executed.kind != "turn" else 1e9
        step_m = min(step_m, rc.path_step_m)
        samples = integrate(self._true, executed, step_m, np.deg2rad(rc.path_step_deg))
        hit = self._sweep(samples)
        done = 1.0 if hit is None else hit[0] / len(samples)
        if hit is not None and hit[0] > 0:
            last = samples[hit[0] - 1]
            self._true = (float(last[0]), float(last[1]), wrap(float(last[2])))
        elif hit is None:
            self._true = end_pose(self._true, executed)
        partial = Motion(commanded.kind, commanded.amount * done, commanded.curvature)
        self._estimate = end_pose(self._estimate, partial)
        self._apply_pose()
        travelled = abs(partial.amount) if partial.kind != "turn" else 0.0
        if hit is None:
            return MotionResult(True, travelled_m=travelled)
        return MotionResult(False, f"stopped: {hit[1].describe()}", hit[1], travelled)

    # ---- protocol: arm -----------------------------------------------------------------
    def move_arm_joints(self, joints: Sequence[float]) -> MotionResult:
        target = check_joints(joints, self._desc.dof)
        for j, v in zip(self._arm_j, target, strict=True):
            lo, hi = self._limits[j]
            if lo < hi and not lo - 1e-6 <= v <= hi + 1e-6:
                return MotionResult(False, f"joint {j} target {v:.3f} outside [{lo:.3f}, {hi:.3f}]")
        start = np.asarray(self._joints)
        steps = max(1, self.cfg.robot.arm_path_steps)
        try:
            for t in np.arange(1, steps + 1) / steps:
                self._apply_pose(joints=start + t * (np.asarray(target) - start))
                hit = self._hit_at_current(arm_only=True)
                if hit is not None:
                    return MotionResult(False, f"arm motion refused: {hit.describe()}", hit)
        finally:
            self._apply_pose()
        self._joints = target
        self._apply_pose()
        return MotionResult(True)

    def solve_ik(
        self, tcp_to_base: Pose, seed: Sequence[float] | None = None
    ) -> tuple[float, ...] | None:
        """Joint values that put the TCP at ``tcp_to_base``, or None (within the tolerances).

        The first attempt starts from ``seed`` (default: where the arm is).
        """
        p, c, rc = self.world.p, self.world.client, self.cfg.robot
        target_tcp = self.true_base_pose() @ check_pose(tcp_to_base, "tcp_to_base")
        target = target_tcp @ np.linalg.inv(self._desc.tcp_to_gripper)
        lower = [self._limits[j][0] for j in self._movable]
        upper = [self._limits[j][1] for j in self._movable]
        ranges = [hi - lo for lo, hi in zip(lower, upper, strict=True)]
        index = {j: k for k, j in enumerate(self._movable)}
        best: tuple[float, tuple[float, ...]] = (np.inf, self._joints)
        # seeds: the given one (where the arm is), the home pose, then jittered copies of the
        # best so far (PyBullet's IK is local; a deterministic jitter keeps runs reproducible)
        jitter = np.random.default_rng([self.seed, 77])
        first = tuple(self._joints if seed is None else (float(v) for v in seed))
        try:
            for attempt in range(rc.ik_attempts):
                if attempt == 0:
                    start = first
                elif attempt == 1:
                    start = tuple(self._desc.home_joints)
                else:
                    start = tuple(np.asarray(best[1]) + jitter.normal(0.0, 0.3, self._desc.dof))
                self._apply_pose(joints=start)
                rest = [0.0] * len(self._movable)
                for j, v in zip(self._arm_j, start, strict=True):
                    rest[index[j]] = float(v)
                joints = start
                for _ in range(2):  # a second pass from the first answer tightens it
                    sol = p.calculateInverseKinematics(
                        self.arm_uid,
                        self._gripper_l,
                        target[:3, 3].tolist(),
                        matrix_to_quat(target),
                        lowerLimits=lower,
                        upperLimits=upper,
                        jointRanges=ranges,
                        restPoses=rest,
                        maxNumIterations=rc.ik_iterations,
                        residualThreshold=1e-6,
                        physicsClientId=c,
                    )
                    joints = tuple(
                        float(np.clip(sol[index[j]], *self._limits[j])) for j in self._arm_j
                    )
                    self._apply_pose(joints=joints)
                reached = self._gripper_world()
                err_p = float(np.linalg.norm(reached[:3, 3] - target[:3, 3]))
                cos = (np.trace(reached[:3, :3].T @ target[:3, :3]) - 1) / 2
                err_r = float(np.degrees(np.arccos(np.clip(cos, -1, 1))))
                if err_p <= rc.ik_position_tol_m and err_r <= rc.ik_rotation_tol_deg:
                    return joints
                score = err_p + err_r * 1e-3
                if score < best[0]:
                    best = (score, joints)
        finally:
            self._apply_pose()
        return None

    def move_arm_pose(self, tcp_to_base: Pose) -> MotionResult:
        target = check_pose(tcp_to_base, "tcp_to_base")
        joints = self.solve_ik(target)
        if joints is None:
            # say why when it is plain: the flange farther from the shoulder than the reach
            st = self.world.p.getLinkState(
                self.arm_uid, self._arm_j[1], physicsClientId=self.world.client
            )
            shoulder = (np.linalg.inv(self.true_base_pose()) @ np.append(st[4], 1.0))[:3]
            flange = (target @ np.linalg.inv(self._desc.tcp_to_gripper))[:3, 3]
            dist = float(np.linalg.norm(flange - shoulder))
            if dist > self._desc.reach_m:
                return MotionResult(
                    False, f"target beyond the arm's reach ({dist:.2f} m > {self._desc.reach_m} m)"
                )
            return MotionResult(False, "no inverse-kinematics solution within tolerance")
        return self.move_arm_joints(joints)

    def move_arm_line(self, tcp_to_base: Pose) -> MotionResult:
        """Move the TCP along a straight line (and a slerp of its orientation) to the target.

        IK every ``robot.arm_line_step_m`` / ``arm_line_step_deg``, each solution seeded with
        the previous one; a joint jump above ``arm_line_max_joint_step_rad`` between samples
        (the arm flipping configuration) or a collision refuses the motion before it starts.
        """
        from scipy.spatial.transform import Rotation, Slerp

        rc = self.cfg.robot
        target = check_pose(tcp_to_base, "tcp_to_base")
        start = self.tcp_pose()
        dist = float(np.linalg.norm(target[:3, 3] - start[:3, 3]))
        cos = (np.trace(start[:3, :3].T @ target[:3, :3]) - 1) / 2
        angle = float(np.degrees(np.arccos(np.clip(cos, -1, 1))))
        n = max(1, int(np.ceil(max(dist / rc.arm_line_step_m, angle / rc.arm_line_step_deg))))
        slerp = Slerp([0.0, 1.0], Rotation.from_matrix([start[:3, :3], target[:3, :3]]))
        path: list[tuple[float, ...]] = []
        previous = self._joints
        for k, s in enumerate(np.arange(1, n + 1) / n):
            pose = np.eye(4)
            pose[:3, :3] = slerp([s]).as_matrix()[0]
            pose[:3, 3] = (1 - s) * start[:3, 3] + s * target[:3, 3]
            joints = self.solve_ik(pose, seed=previous)
            if joints is None:
                return MotionResult(False, f"no IK solution along the line at {k + 1}/{n}")
            jump = float(np.max(np.abs(np.subtract(joints, previous))))
            if jump > rc.arm_line_max_joint_step_rad:
                return MotionResult(False, f"the arm would flip along the line ({jump:.2f} rad)")
            path.append(joints)
            previous = joints
        try:
            for joints in path:
                self._apply_pose(joints=joints)
                hit = self._hit_at_current(arm_only=True)
                if hit is not None:
                    return MotionResult(False, f"arm motion refused: {hit.describe()}", hit)
        finally:
            self._apply_pose()
        self._joints = path[-1]
        self._apply_pose()
        return MotionResult(True)

    # ---- protocol: gripper -------------------------------------------------------------
    def close_gripper(self) -> bool:
        self._refresh_instances()
        objects = {u: i.key for u, i in self._by_uid.items() if i.category == "object"}
        return self.gripper.close(objects)

    def open_gripper(self) -> None:
        if self.gripper.release():
            self.step_physics(self.cfg.robot.release_settle_steps)

    def step_physics(self, steps: int) -> None:
        """Step the world's physics with the robot held where it is (kinematic bodies)."""
        p, c = self.world.p, self.world.client
        for _ in range(steps):
            p.stepSimulation(physicsClientId=c)
            self._apply_pose()
        self.world.sync_spec()

    # ---- protocol: observations --------------------------------------------------------
    def render(self, intr: Intrinsics) -> View:
        """What the wrist camera sees now, with PyBullet's body segmentation kept."""
        s = self.cfg.sim
        return render(self.world, self.camera_to_world(), intr, s.near_m, s.far_m)

    def capture_observations(self, out: Path, observation_id: str | None = None) -> Observation:
        """Views from every observation pose, as a native observation folder at ``out``.

        ``camera_to_world`` is left unknown (null): the relocaliser estimates it from
        ``base_pose_guess`` (odometry) and ``camera_to_base`` (arm kinematics).
        """
        out = Path(out)
        if (out / "scan.json").exists():
            raise RobotError(f"{out}: already holds an observation; choose a new folder")
        rc, d = self.cfg.robot, self._desc
        intr = d.intrinsics_at(rc.observation_width or None, rc.observation_height or None)
        obs_id = observation_id or f"obs-{self._captures}"
        capture = self._captures
        self._captures += 1
        saved = self._joints
        frames: list[RGBDFrame] = []
        skipped: list[str] = []
        guess = self.base_pose()
        held = None if self.gripper.grasp is None else self.gripper.grasp.uid
        meta = {"source": "dovsg.sim.sim_robot", "robot": d.name, "observation_id": obs_id}
        try:
            with NativeScanWriter(out, meta=meta) as writer:
                for i, pose in enumerate(d.observation_poses):
                    moved = self._to_observation_pose(pose.joints, pose.camera_to_base)
                    if not moved.ok:
                        skipped.append(f"{pose.name}: {moved.reason}")
                        continue
                    view = self.render(intr)
                    depth = view.depth
                    if self.cfg.sim.depth_noise:
                        rng = np.random.default_rng([self.seed, capture, i, 31])
                        depth = noisy_depth(depth, intr.fx, self.cfg.sim, rng)
                    frame = RGBDFrame(
                        view.rgb,
                        depth,
                        intr,
                        None,
                        f"{obs_id}-{pose.name}",
                        len(frames),
                        timestamp=float(len(frames)),
                        observation_id=obs_id,
                        camera_to_base=self.camera_to_base(),
                        base_pose_guess=guess,
                        robot_mask=np.isin(view.bodies, list(self._robot_uids)),
                        held_mask=(view.bodies == held) if held is not None else None,
                    )
                    writer.add(frame, gt_mask=view.instances)
                    frames.append(frame)
                if not frames:
                    raise RobotError(f"{out}: no observation pose was reachable ({skipped})")
                writer.set_gt_instances(self.world.instance_records())
        finally:
            self.move_arm_joints(saved)
        return Observation(out, obs_id, frames, skipped)

    def _to_observation_pose(
        self, joints: tuple[float, ...] | None, camera_to_base: Pose | None
    ) -> MotionResult:
        if joints is not None:
            return self.move_arm_joints(joints)
        assert camera_to_base is not None
        d = self._desc
        if d.camera_to_gripper is None:  # a body camera does not move with the arm
            return MotionResult(True)
        tcp = camera_to_base @ np.linalg.inv(d.camera_to_gripper) @ d.tcp_to_gripper
        return self.move_arm_pose(tcp)


def _distance(motions: Sequence[Motion]) -> float:
    return float(sum(abs(m.amount) for m in motions if m.kind != "turn"))


def gripper_down_pose(position: Sequence[float] | NDArray[np.float64], yaw: float = 0.0) -> Pose:
    """A TCP pose (base frame) pointing straight down, fingers closing along ``yaw``.

    The gripper's z (approach) is world -z; its y (finger travel) is at ``yaw`` in the base's
    xy-plane, so a top-down grasp closes along that direction.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    y_axis = np.array([c, s, 0.0])
    z_axis = np.array([0.0, 0.0, -1.0])
    x_axis = np.cross(y_axis, z_axis)
    m = np.eye(4)
    m[:3, :3] = np.stack([x_axis, y_axis, z_axis], axis=1)
    m[:3, 3] = position
    return m


def observation_camera_poses(robot: SimRobot) -> dict[str, Pose]:
    """camera_to_base of every observation pose given by joints, from the arm's kinematics.

    This is how the shipped description's ``camera_to_base`` entries were computed (and a
    test checks they still agree with the URDF).
    """
    saved = robot.arm_joints()
    out: dict[str, Pose] = {}
    try:
        for o in robot.description.observation_poses:
            if o.joints is not None:
                robot._joints = o.joints
                robot._apply_pose()
                out[o.name] = robot.camera_to_base()
    finally:
        robot._joints = saved
        robot._apply_pose()
    return out
