"""Item 6's success criteria on the simulator's truth (the small two-table room)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from dovsg.config import Config
from dovsg.eval.criteria import (
    navigation_success,
    nearest_surface_point,
    pick_success,
    place_success,
)
from dovsg.sim.robot_demo import PICK_STOP, START, pick_and_place, pick_place_world
from dovsg.sim.sim_robot import SimRobot, gripper_down_pose
from dovsg.sim.world import SimWorld


@pytest.fixture
def world():
    with SimWorld(pick_place_world()) as w:
        w.settle(240)
        yield w


def _cfg() -> Config:
    cfg = Config()
    cfg.robot.drift = False
    cfg.robot.observation_width, cfg.robot.observation_height = 160, 120
    return cfg


def test_nearest_surface_point_is_on_the_body_not_its_box(world) -> None:
    lo, hi = world.aabb(world.instance_by_key("table"))
    point, dist = nearest_surface_point(world, "table", (-0.6, 0.0))
    assert dist == pytest.approx(lo[0] + 0.6, abs=0.005)  # the table top's near edge
    assert point[0] == pytest.approx(lo[0], abs=0.005) and lo[2] <= point[2] <= hi[2]
    # a line through the table: distance 0
    _, inside = nearest_surface_point(world, "table", (1.2, 0.0))
    assert inside == 0.0


def test_navigation_needs_distance_facing_and_no_collision(world) -> None:
    robot = SimRobot(world, cfg=_cfg(), start=START)
    lo, _ = world.aabb(world.instance_by_key("table"))
    far = navigation_success(robot, world, "table")
    assert not far.ok and far.values["distance_m"] > 0.6 and "stopped" in far.reason
    robot.teleport((float(lo[0]) - 0.45, 0.0, 0.0))
    near = navigation_success(robot, world, "table")
    assert near.ok and near.values["distance_m"] == pytest.approx(0.45, abs=0.01)
    assert near.values["yaw_error_deg"] < 1.0
    robot.teleport((float(lo[0]) - 0.45, 0.0, np.deg2rad(20.0)))
    turned = navigation_success(robot, world, "table")
    assert not turned.ok and turned.values["yaw_error_deg"] == pytest.approx(20.0, abs=1.0)
    robot.teleport((float(lo[0]) - 0.45, 0.0, 0.0))
    assert not navigation_success(robot, world, "table", collided=True).ok


def test_pick_is_judged_by_holding_and_clearance_place_by_resting_on_the_target(world) -> None:
    robot = SimRobot(world, cfg=_cfg(), start=START)
    mug = world.instance_by_key("mug")
    support = float(world.aabb(mug)[0][2])
    assert not pick_success(robot, world, "mug", support).ok  # not held yet
    assert robot.move_base(PICK_STOP).ok
    lo, hi = world.aabb(mug)
    c = (lo + hi) / 2
    inv = np.linalg.inv(robot.true_base_pose())

    def at(z: float) -> np.ndarray:
        return gripper_down_pose((inv @ np.array([c[0], c[1], z, 1.0]))[:3], 0.0)

    assert robot.move_arm_pose(at(hi[2] + 0.08)).ok
    assert robot.move_arm_line(at(hi[2] - 0.03)).ok and robot.close_gripper()
    assert robot.move_arm_line(at(hi[2] + 0.01)).ok  # 4 cm up: held, but too low
    low = pick_success(robot, world, "mug", support)
    assert not low.ok and low.values["clearance_m"] == pytest.approx(0.04, abs=0.01)
    assert robot.move_arm_line(at(hi[2] + 0.08)).ok  # 11 cm up
    high = pick_success(robot, world, "mug", support)
    assert high.ok, high.reason
    robot.open_gripper()
    robot.remove()
    world.settle(240)
    # a fresh robot carries the mug from the table into the tray (the scripted demo)
    robot = SimRobot(world, cfg=_cfg(), start=START)
    assert pick_and_place(robot, world).ok
    world.settle(240)
    into = place_success(robot, world, "mug", "tray")
    assert into.ok, into.reason
    assert into.values["target_contacts"] >= 1 and into.values["floor_contacts"] == 0
    wrong = place_success(robot, world, "mug", "table")
    assert not wrong.ok and "not resting on table" in wrong.reason
    # dropped on the floor: not placed, whatever it touches
    world.set_object_pose("mug", [0.0, -1.0, 0.2], [0.0, 0.0, 0.0, 1.0])
    world.settle(240)
    floor = place_success(robot, world, "mug", "tray")
    assert not floor.ok and floor.values["floor_contacts"] >= 1
