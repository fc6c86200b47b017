"""The simulated gripper centres what it closes on: a grasp a few millimetres off centre (IK
tolerance, a partial view) still holds the object, which slides along the finger travel."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from dovsg.config import Config
from dovsg.sim.robot_demo import pick_place_world
from dovsg.sim.sim_robot import SimRobot, gripper_down_pose
from dovsg.sim.world import SimWorld


def _grasp_off_centre(offset_m: float, push_max_m: float) -> tuple[bool, float]:
    cfg = Config()
    cfg.robot.drift = False
    cfg.robot.grasp_push_max_m = push_max_m
    with SimWorld(pick_place_world()) as world:
        world.settle(240)
        robot = SimRobot(world, cfg=cfg, start=(0.40, 0.0, 0.0))
        lo, hi = world.aabb(world.instance_by_key("mug"))
        body = [(lo[0] + hi[0]) / 2 + offset_m, lo[1] + 0.036, hi[2] - 0.02]
        inv = np.linalg.inv(robot.true_base_pose())
        target = inv[:3, :3] @ np.asarray(body) + inv[:3, 3]
        # fingers along the base x (yaw 0), across the mug's body (its handle is along +y)
        assert robot.move_arm_pose(gripper_down_pose(target + np.array([0.0, 0.0, 0.1]), 0.0)).ok
        assert robot.move_arm_line(gripper_down_pose(target, 0.0)).ok
        before = world.object_pose("mug")[:3, 3].copy()
        held = robot.close_gripper()
        moved = float(np.linalg.norm(world.object_pose("mug")[:3, 3] - before))
        robot.remove()
    return held, moved


def test_an_off_centre_grasp_slides_the_object_and_holds_it() -> None:
    held, moved = _grasp_off_centre(0.009, 0.015)
    assert held
    assert 0.001 < moved <= 0.015 + 1e-6
    # without the centring the first finger passes into the mug and nothing is grasped
    held, moved = _grasp_off_centre(0.009, 0.0)
    assert not held and moved == pytest.approx(0.0, abs=1e-9)
