from __future__ import annotations

import numpy as np
import pytest

from dovsg.io import open_dataset
from dovsg.robot import Robot, RobotError, Waypoint
from dovsg.robot.dummy import DummyRobot, Rect, floor_view
from dovsg.types import Intrinsics


def test_dummy_satisfies_the_protocol():
    assert isinstance(DummyRobot(), Robot)


def test_path_through_an_obstacle_is_refused_and_velocity_stops_short():
    table = Rect("table", 1.0, -0.4, 1.8, 0.4)
    robot = DummyRobot(obstacles=[table])
    result = robot.move_base([Waypoint(3.0, 0.0)])
    assert not result.ok and result.collision is not None
    assert result.collision.label == "table" and "table" in result.reason
    np.testing.assert_allclose(robot.base_pose(), np.eye(4))  # nothing moved
    around = robot.move_base([Waypoint(0.0, 1.0), Waypoint(3.0, 1.0)])
    assert around.ok and around.travelled_m == pytest.approx(4.0)
    robot = DummyRobot(obstacles=[table])
    stopped = robot.move_base_velocity(0.3, 0.0, 10.0)
    assert not stopped.ok
    x = robot.base_pose()[0, 3]
    r = robot.description.base_radius_m
    assert 1.0 - r - 0.03 < x < 1.0 - r  # stopped within one path step of the table
    assert stopped.travelled_m == pytest.approx(x, abs=1e-9)
    with pytest.raises(RobotError):
        robot.move_base_velocity(float("nan"), 0.0, 1.0)


def test_pick_and_place_moves_the_object():
    robot = DummyRobot(objects={"mug": (0.5, 0.0, 0.75)})
    tcp = np.eye(4)
    tcp[:3, 3] = (0.5, 0.0, 0.75)
    assert robot.move_arm_line(tcp).ok
    np.testing.assert_allclose(robot.tcp_pose(), tcp)
    assert robot.close_gripper() and robot.is_holding() and robot.held_object == "mug"
    assert robot.move_base([Waypoint(1.0, 1.0)]).ok
    robot.open_gripper()
    assert not robot.is_holding()
    expected = robot.base_pose() @ tcp
    np.testing.assert_allclose(robot.objects["mug"], expected[:3, 3])
    far = tcp.copy()
    far[:3, 3] = (3.0, 0.0, 0.0)
    assert not robot.move_arm_pose(far).ok
    assert not DummyRobot(objects={"mug": (2.0, 0.0, 0.0)}).close_gripper()
    with pytest.raises(RobotError):
        robot.move_arm_joints([0.0, 1.0])


def test_observations_load_through_the_readers(tmp_path):
    robot = DummyRobot(start=(1.0, 2.0, 0.5))
    obs = robot.capture_observations(tmp_path / "obs", "stop-0")
    ds = open_dataset(tmp_path / "obs")
    assert len(ds) == len(obs.frames) == 9
    f = ds.frame(4)
    assert f.observation_id == "stop-0" and f.pose is None
    np.testing.assert_allclose(f.base_pose_guess, robot.base_pose(), atol=1e-9)
    name = robot.description.observation_poses[4].name
    np.testing.assert_allclose(
        f.camera_to_base, robot.description.observation_pose(name).camera_to_base, atol=1e-5
    )
    assert f.robot_mask is not None and not f.robot_mask.any() and f.held_mask is None
    # floor pixels back-project onto z = 0 through base_pose_guess @ camera_to_base
    cam = f.base_pose_guess @ f.camera_to_base
    v, u = np.nonzero(f.depth > 0)
    z = f.depth[v, u]
    k = f.intrinsics
    pts = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z, np.ones_like(z)])
    world = cam @ pts
    assert len(z) > 100
    np.testing.assert_allclose(world[2], 0.0, atol=0.003)  # millimetre depth quantisation
    with pytest.raises(RobotError, match="already holds"):
        robot.capture_observations(tmp_path / "obs")


def test_floor_view_sees_nothing_looking_up():
    up = np.eye(4)
    # identity rotation: the optical axis is world +z
    up[2, 3] = 1.0
    rgb, depth = floor_view(up, Intrinsics(50, 50, 19.5, 14.5, 40, 30))
    assert rgb.shape == (30, 40, 3) and not (depth > 0).any()
