"""A scripted pick-and-place with the simulated robot, in a small two-table room.

The script plays the part of perception with the simulator's object boxes, expressed in the
robot's true base frame, which is what a wrist camera with exact arm kinematics measures (it
does not depend on the odometry). Base targets are in the world frame as the robot estimates
it, so odometry drift shows up as it would on a real robot. Used by ``dovsg robot demo`` and
the robot tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.robot.base_motion import Waypoint
from dovsg.robot.protocol import MotionResult
from dovsg.sim import furniture as fu
from dovsg.sim.objects import container_interior
from dovsg.sim.sim_robot import SimRobot, gripper_down_pose
from dovsg.sim.spec import ObjectSpec, RoomSpec, TextureSpec, WorldSpec
from dovsg.sim.world import SimWorld

TABLE_HEIGHT = 0.72
# pybullet_data's mug is 8.8 cm wide, more than the xArm gripper opens (8.3 cm)
MUG_SCALE = 0.8
START = (-0.6, 0.0, 0.0)
PICK_STOP = [Waypoint(0.45, 0.0, 0.0)]
PLACE_STOPS = [Waypoint(0.0, 0.3), Waypoint(-0.2, 0.64, float(np.pi / 2))]


def pick_place_world() -> WorldSpec:
    """A 4 m x 4 m room: a mug on a table, a tray on a side table."""
    rng = np.random.default_rng(3)
    textures = [
        TextureSpec("floor", "wood", 1, [[150, 110, 70], [210, 180, 140]], 128),
        TextureSpec("wall", "plaster", 2, [[225, 222, 210], [180, 175, 165]], 128),
        TextureSpec("wood_a", "wood", 3, [[120, 80, 45], [200, 160, 110]], 64),
    ]
    table = fu.table("table", rng, 0.9, 0.6, TABLE_HEIGHT, "wood_a")
    table.position = [1.2, 0.0]
    side = fu.table("side_table", rng, 0.6, 0.6, TABLE_HEIGHT, "wood_a", label="side table")
    side.position = [-0.2, 1.3]
    top = TABLE_HEIGHT
    mug = ObjectSpec(
        "mug",
        "mug",
        "mesh",
        [],
        [0.8, 0.2, 0.2, 1.0],
        0.3,
        [0.88, 0.0, top + 0.01],
        mesh="objects/mug.urdf",
        mesh_scale=MUG_SCALE,
        drop_z=top,
    )
    tray_size = [0.13, 0.11, 0.02]
    tray = ObjectSpec(
        "tray",
        "tray",
        "open_box",
        tray_size,
        [0.3, 0.5, 0.7, 1.0],
        0.4,
        [-0.2, 1.12, top + 0.01],
        drop_z=top,
        interior=container_interior("open_box", tray_size),
    )
    return WorldSpec(RoomSpec("kitchen", 0, 4.0, 4.0), textures, [table, side], [mug, tray])


@dataclass
class ScriptReport:
    ok: bool = True
    steps: list[tuple[str, MotionResult]] = field(default_factory=list)

    def record(self, name: str, result: MotionResult | bool) -> bool:
        r = result if isinstance(result, MotionResult) else MotionResult(bool(result))
        self.steps.append((name, r))
        self.ok = self.ok and r.ok
        return r.ok

    def failed_step(self) -> str | None:
        return next((f"{n}: {r.reason}" for n, r in self.steps if not r.ok), None)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "steps": [{"step": n, "ok": r.ok, "reason": r.reason} for n, r in self.steps],
        }


def _in_base(robot: SimRobot, point: NDArray[np.float64] | list[float]) -> NDArray[np.float64]:
    return (np.linalg.inv(robot.true_base_pose()) @ np.append(point, 1.0))[:3]


def _base_yaw(robot: SimRobot, world_yaw: float) -> float:
    t = robot.true_base_pose()
    return world_yaw - float(np.arctan2(t[1, 0], t[0, 0]))


def pick_and_place(
    robot: SimRobot,
    world: SimWorld,
    obj: str = "mug",
    container: str = "tray",
    pick_stop: list[Waypoint] = PICK_STOP,
    place_stops: list[Waypoint] = PLACE_STOPS,
    *,
    approach_m: float = 0.08,
    grasp_depth_m: float = 0.03,
    release_above_m: float = 0.09,
) -> ScriptReport:
    """Drive to ``obj``, grasp it top-down, carry it to ``container`` and release it there.

    Fingers close along world x (the mug's handle points along y). Stops at the first step
    that fails.
    """
    rep = ScriptReport()
    if not rep.record("drive to the object", robot.move_base(pick_stop)):
        return rep
    lo, hi = world.aabb(world.instance_by_key(obj))
    c = (lo + hi) / 2
    yaw = _base_yaw(robot, 0.0)
    above = gripper_down_pose(_in_base(robot, [c[0], c[1], hi[2] + approach_m]), yaw)
    grasp = gripper_down_pose(_in_base(robot, [c[0], c[1], hi[2] - grasp_depth_m]), yaw)
    for name, result in (
        ("approach", lambda: robot.move_arm_pose(above)),
        ("descend", lambda: robot.move_arm_line(grasp)),
        ("grasp", robot.close_gripper),
        ("lift", lambda: robot.move_arm_line(above)),
        ("stow", lambda: robot.move_arm_joints(robot.description.home_joints)),
        ("drive to the container", lambda: robot.move_base(place_stops)),
    ):
        if not rep.record(name, result()):
            return rep
    lo, hi = world.aabb(world.instance_by_key(container))
    c = (lo + hi) / 2
    yaw = _base_yaw(robot, 0.0)
    over = gripper_down_pose(_in_base(robot, [c[0], c[1], hi[2] + approach_m + 0.04]), yaw)
    low = gripper_down_pose(_in_base(robot, [c[0], c[1], hi[2] + release_above_m]), yaw)
    for name, result in (
        ("over the container", lambda: robot.move_arm_pose(over)),
        ("lower", lambda: robot.move_arm_line(low)),
    ):
        if not rep.record(name, result()):
            return rep
    robot.open_gripper()
    rep.record("release", not robot.is_holding())
    rep.record("retract", robot.move_arm_pose(over))
    return rep
