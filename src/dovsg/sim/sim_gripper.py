"""The parallel gripper of the simulated arm: finger state, grasp detection and the held object.

The fingers are kinematic (``resetJointState``): they close increment by increment, and an
object touched by both fingers, each from its own side, is grasped with a fixed constraint
and carried with the gripper link. A finger that presses on an object before the other one
reaches it slides the object towards the middle, as a real closing gripper centres what it
grasps (kinematic fingers would otherwise pass into it).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dovsg.config import RobotConfig
from dovsg.robot.description import RobotDescription
from dovsg.sim.kinematics import matrix_to_quat, pos_quat_matrix
from dovsg.sim.world import SimWorld
from dovsg.types import Pose


@dataclass
class Grasp:
    key: str  # world key of the held object
    uid: int
    constraint: int
    object_in_gripper: Pose  # object base frame in the gripper link's (COM) frame


class SimGripper:
    """The gripper on ``arm_uid``; knows nothing of the base or the arm's motion."""

    def __init__(
        self,
        world: SimWorld,
        arm_uid: int,
        desc: RobotDescription,
        rc: RobotConfig,
        *,
        finger_joints: Sequence[int],
        finger_links: Sequence[int],
        gripper_link: int,
        arm_links: Sequence[int],
    ) -> None:
        assert desc.sim is not None
        self.world, self.arm_uid, self.desc, self.rc = world, arm_uid, desc, rc
        self.finger_joints = list(finger_joints)
        self.finger_links = list(finger_links)
        self.gripper_link = gripper_link
        self.arm_links = list(arm_links)
        self.fingers = float(desc.sim.finger_open)
        self.grasp: Grasp | None = None

    # ---- state -------------------------------------------------------------------------
    def link_world(self) -> Pose:
        """The gripper link's frame in the world (forward kinematics of the arm as placed)."""
        st = self.world.p.getLinkState(
            self.arm_uid,
            self.gripper_link,
            computeForwardKinematics=True,
            physicsClientId=self.world.client,
        )
        return pos_quat_matrix(st[4], st[5])

    def tcp_world(self) -> Pose:
        return self.link_world() @ self.desc.tcp_to_gripper

    def reset_fingers(self) -> None:
        """Put the finger joints where the finger state says (after the arm was re-placed)."""
        for j in self.finger_joints:
            self.world.p.resetJointState(
                self.arm_uid, j, self.fingers, 0.0, physicsClientId=self.world.client
            )

    def set_fingers(self, value: float) -> None:
        self.fingers = float(value)
        self.reset_fingers()

    def carry(self) -> None:
        """Move a held object with the gripper (kinematic carry; the constraint agrees)."""
        g = self.grasp
        if g is None:
            return
        p, c = self.world.p, self.world.client
        st = p.getLinkState(self.arm_uid, self.gripper_link, physicsClientId=c)
        m = pos_quat_matrix(st[0], st[1]) @ g.object_in_gripper
        p.resetBasePositionAndOrientation(
            g.uid, m[:3, 3].tolist(), matrix_to_quat(m), physicsClientId=c
        )
        p.resetBaseVelocity(g.uid, [0, 0, 0], [0, 0, 0], physicsClientId=c)

    # ---- closing and opening -----------------------------------------------------------
    def close(self, objects: Mapping[int, str]) -> bool:
        """Close until an object of ``objects`` (body uid -> world key) is grasped, or shut."""
        if self.grasp is not None:
            return True
        p, c, rc = self.world.p, self.world.client, self.rc
        s = self.desc.sim
        assert s is not None
        steps = np.linspace(self.fingers, s.finger_closed, rc.gripper_close_steps + 1)
        pushed: dict[int, float] = {}  # how far each object was slid by a finger
        for value in steps[1:]:
            self.set_fingers(value)
            boxes = [p.getAABB(self.arm_uid, link, physicsClientId=c) for link in self.finger_links]
            lo = np.min([b[0] for b in boxes], axis=0) - rc.grasp_contact_m
            hi = np.max([b[1] for b in boxes], axis=0) + rc.grasp_contact_m
            near = {
                u
                for u, _ in p.getOverlappingObjects(lo.tolist(), hi.tolist(), physicsClientId=c)
                or []
            }
            for uid in sorted(near & set(objects)):
                if self._between_fingers(uid):
                    self._attach(uid, objects[uid])
                    return True
                pushed[uid] = pushed.get(uid, 0.0) + self._push_centre(uid, pushed.get(uid, 0.0))
        return False

    def release(self) -> bool:
        """Open the fingers; True when that let go of a held object (physics should settle)."""
        p, c = self.world.p, self.world.client
        s = self.desc.sim
        assert s is not None
        g, self.grasp = self.grasp, None
        self.set_fingers(s.finger_open)
        if g is None:
            return False
        p.removeConstraint(g.constraint, physicsClientId=c)
        for link in self.arm_links:
            p.setCollisionFilterPair(self.arm_uid, g.uid, link, -1, 1, physicsClientId=c)
        return True

    def drop_constraint(self) -> None:
        """Forget the held object without moving anything (the robot leaves the world)."""
        if self.grasp is not None:
            self.world.p.removeConstraint(self.grasp.constraint, physicsClientId=self.world.client)
            self.grasp = None

    # ---- contact tests -----------------------------------------------------------------
    def _between_fingers(self, uid: int) -> bool:
        """Both fingers touch ``uid``, each from its own side (the object is between them)."""
        p, c, tol = self.world.p, self.world.client, self.rc.grasp_contact_m
        to_tcp = np.linalg.inv(self.tcp_world())
        sides = []
        for link in self.finger_links:
            pts = p.getClosestPoints(self.arm_uid, uid, tol, linkIndexA=link, physicsClientId=c)
            if not pts:
                return False
            finger_pt = to_tcp @ np.append(pts[0][5], 1.0)
            object_pt = to_tcp @ np.append(pts[0][6], 1.0)
            st = p.getLinkState(self.arm_uid, link, physicsClientId=c)
            side = np.sign((to_tcp @ np.append(st[4], 1.0))[1])  # which side the finger is on
            # the finger must be outside the object on its own side (tolerance: interpenetration)
            if side * (finger_pt[1] - object_pt[1]) < -tol:
                return False
            sides.append(side)
        return len(set(sides)) == len(sides) == len(self.finger_links)

    def _push_centre(self, uid: int, so_far: float) -> float:
        """One finger presses on the side of ``uid`` before the other reaches it: slide the
        object along the finger travel out of that finger, at most ``robot.grasp_push_max_m``
        in all; returns how far it moved."""
        p, c, rc = self.world.p, self.world.client, self.rc
        tcp = self.tcp_world()
        travel = tcp[:3, 1]
        to_tcp = np.linalg.inv(tcp)
        pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=c)
        if abs(float((to_tcp @ np.append(pos, 1.0))[1])) > self.desc.gripper_width_m / 2:
            return 0.0  # not between the fingers
        depth: list[float] = []
        sides: list[float] = []
        for link in self.finger_links:
            pts = p.getClosestPoints(
                self.arm_uid, uid, rc.grasp_contact_m, linkIndexA=link, physicsClientId=c
            )
            st = p.getLinkState(self.arm_uid, link, physicsClientId=c)
            sides.append(float(np.sign((to_tcp @ np.append(st[4], 1.0))[1])))
            # pressing from the side: the contact normal along the finger travel
            side_on = [q for q in pts or [] if abs(float(np.dot(q[7], travel))) > 0.7]
            depth.append(min((float(q[8]) for q in side_on), default=np.inf))
        touching = [i for i, d in enumerate(depth) if d <= rc.grasp_contact_m]
        if len(touching) != 1:
            return 0.0
        i = touching[0]
        move = min(max(0.0, -depth[i]) + 0.001, rc.grasp_push_max_m - so_far)
        if move <= 0.0:
            return 0.0
        shift = -sides[i] * travel * move
        shift[2] = 0.0  # slides on its support
        p.resetBasePositionAndOrientation(
            uid, (np.asarray(pos) + shift).tolist(), orn, physicsClientId=c
        )
        return move

    def _attach(self, uid: int, key: str) -> None:
        p, c = self.world.p, self.world.client
        st = p.getLinkState(self.arm_uid, self.gripper_link, physicsClientId=c)
        com = pos_quat_matrix(st[0], st[1])
        pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=c)
        rel = np.linalg.inv(com) @ pos_quat_matrix(pos, orn)
        cid = p.createConstraint(
            self.arm_uid,
            self.gripper_link,
            uid,
            -1,
            p.JOINT_FIXED,
            [0, 0, 0],
            rel[:3, 3].tolist(),
            [0, 0, 0],
            parentFrameOrientation=matrix_to_quat(rel),
            physicsClientId=c,
        )
        p.changeConstraint(cid, maxForce=1e4, physicsClientId=c)
        for link in self.arm_links:
            p.setCollisionFilterPair(self.arm_uid, uid, link, -1, 0, physicsClientId=c)
        self.grasp = Grasp(key, uid, cid, rel)
