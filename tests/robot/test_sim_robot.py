"""The simulated mobile manipulator: pick-and-place, collisions, drift, observations."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pybullet")

from dovsg.config import Config
from dovsg.io import open_dataset
from dovsg.robot import Robot, RobotError, Waypoint
from dovsg.sim.gt_graph import ground_truth_graph, parent_map
from dovsg.sim.robot_demo import START, pick_and_place, pick_place_world
from dovsg.sim.sim_robot import SimRobot, gripper_down_pose, observation_camera_poses
from dovsg.sim.world import SimWorld


def small_cfg(drift: bool = True, noise: bool = True) -> Config:
    cfg = Config()
    cfg.robot.drift = drift
    cfg.robot.observation_width, cfg.robot.observation_height = 160, 120
    cfg.sim.depth_noise = noise
    return cfg


@pytest.fixture
def world():
    with SimWorld(pick_place_world()) as w:
        w.settle(240)
        yield w


def in_base(robot: SimRobot, point) -> np.ndarray:
    """A world point in the robot's true base frame: what wrist-camera perception would give."""
    return (np.linalg.inv(robot.true_base_pose()) @ np.append(point, 1.0))[:3]


def world_yaw_in_base(robot: SimRobot, yaw: float) -> float:
    t = robot.true_base_pose()
    return yaw - float(np.arctan2(t[1, 0], t[0, 0]))


def box_of(world: SimWorld, key: str) -> tuple[np.ndarray, np.ndarray]:
    return world.aabb(world.instance_by_key(key))


def test_sim_robot_satisfies_the_protocol(world):
    robot = SimRobot(world, cfg=small_cfg(), start=(0.0, 0.0, 0.0))
    assert isinstance(robot, Robot)
    np.testing.assert_allclose(robot.arm_joints(), robot.description.home_joints)


def test_scripted_pick_and_place_moves_the_mug_into_the_tray(world):
    cfg = small_cfg()
    robot = SimRobot(world, cfg=cfg, start=START)
    start_mug = world.object_pose("mug")[:3, 3].copy()
    report = pick_and_place(robot, world)
    assert report.ok, report.failed_step()
    names = [n for n, _ in report.steps]
    assert names[:4] == ["drive to the object", "approach", "descend", "grasp"]
    assert not robot.is_holding()
    mug = world.object_pose("mug")[:3, 3]
    tlo, thi = box_of(world, "tray")
    assert np.linalg.norm(mug[:2] - start_mug[:2]) > 1.0
    assert tlo[0] < mug[0] < thi[0] and tlo[1] < mug[1] < thi[1]
    assert abs(mug[2] - tlo[2]) < 0.03  # resting on the tray's bottom, not dropped beside it
    graph = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
    parent, relation = parent_map(graph)[world.instance_by_key("mug").gt_id]
    assert parent == world.instance_by_key("tray").gt_id and relation in ("on", "inside")
    # the odometry drifted on the way (on by default) but stayed within a few centimetres
    gap = np.linalg.norm(robot.base_pose()[:3, 3] - robot.true_base_pose()[:3, 3])
    assert 0.0 < gap < 0.2


def test_carried_object_follows_the_gripper(world):
    robot = SimRobot(world, cfg=small_cfg(drift=False), start=(0.40, 0.0, 0.0))
    lo, hi = box_of(world, "mug")
    c = (lo + hi) / 2
    above = in_base(robot, [c[0], c[1], hi[2] + 0.10])
    assert robot.move_arm_pose(gripper_down_pose(above, 0.0)).ok
    assert robot.move_arm_pose(gripper_down_pose(above - [0, 0, 0.13], 0.0)).ok
    assert robot.close_gripper()
    tcp_to_mug = np.linalg.inv(robot.true_base_pose() @ robot.tcp_pose()) @ world.object_pose("mug")
    assert robot.move_arm_pose(gripper_down_pose(above, 0.0)).ok
    assert robot.move_base([Waypoint(0.0, -0.5, -np.pi / 2)]).ok
    now = np.linalg.inv(robot.true_base_pose() @ robot.tcp_pose()) @ world.object_pose("mug")
    np.testing.assert_allclose(now, tcp_to_mug, atol=1e-4)
    robot.step_physics(120)  # the constraint and the kinematic arm hold it under gravity
    now = np.linalg.inv(robot.true_base_pose() @ robot.tcp_pose()) @ world.object_pose("mug")
    np.testing.assert_allclose(now[:3, 3], tcp_to_mug[:3, 3], atol=0.005)


def test_grasp_needs_the_object_between_the_fingers(world):
    robot = SimRobot(world, cfg=small_cfg(drift=False), start=(0.40, 0.0, 0.0))
    lo, hi = box_of(world, "mug")
    centre = (lo + hi) / 2
    before = world.object_pose("mug").copy()
    # closing in the air grasps nothing
    assert robot.move_arm_pose(
        gripper_down_pose(in_base(robot, [*centre[:2], hi[2] + 0.08]), 0.0)
    ).ok
    assert not robot.close_gripper() and not robot.is_holding()
    robot.open_gripper()
    # beside the mug (5.5 cm off across the finger travel): the closing fingers pass it by
    beside = in_base(robot, [centre[0], lo[1] + 0.036 - 0.055, hi[2] - 0.03])
    assert robot.move_arm_pose(gripper_down_pose(beside, 0.0)).ok
    assert not robot.close_gripper() and not robot.is_holding()
    robot.open_gripper()
    np.testing.assert_allclose(world.object_pose("mug"), before, atol=1e-6)


def test_path_through_the_table_is_refused(world):
    robot = SimRobot(world, cfg=small_cfg(), start=(0.0, 0.0, 0.0))
    result = robot.move_base([Waypoint(2.0, 0.0)])
    assert not result.ok and result.collision is not None
    assert result.collision.label == "table"
    assert result.collision.instance == world.instance_by_key("table").gt_id
    assert "table" in result.reason
    # the table front is at x = 0.75: the hit is there, not somewhere along the way
    assert 0.6 < result.collision.point[0] < 0.9
    np.testing.assert_allclose(robot.true_base_pose(), np.eye(4), atol=1e-12)  # nothing moved
    np.testing.assert_allclose(robot.base_pose(), np.eye(4), atol=1e-12)
    assert robot.move_base([Waypoint(0.0, -1.2), Waypoint(1.5, -1.2)]).ok  # around it is fine


def test_velocity_command_stops_before_the_table(world):
    robot = SimRobot(world, cfg=small_cfg(drift=False), start=(0.0, 0.0, 0.0))
    result = robot.move_base_velocity(0.3, 0.0, 6.0)
    assert not result.ok and result.collision is not None
    assert result.collision.label == "table"
    x = robot.true_base_pose()[0, 3]
    # the base (40 cm high) fits under the 72 cm table top; the arm above it stops the robot
    assert 0.3 < x < 0.75
    assert result.travelled_m == pytest.approx(x, abs=1e-6)
    assert robot._hit_at_current(arm_only=False) is None  # stopped clear of it
    again = robot.move_base_velocity(0.3, 0.0, 1.0)  # and it is right at the obstacle
    assert not again.ok and again.travelled_m < 2 * robot.cfg.robot.path_step_m
    with pytest.raises(RobotError):
        robot.move_base_velocity(0.1, 0.0, -1.0)


def test_odometry_drift_is_reproducible_from_a_seed():
    def run(seed: int, drift: bool = True) -> tuple[np.ndarray, np.ndarray]:
        with SimWorld(pick_place_world()) as w:
            r = SimRobot(w, cfg=small_cfg(drift), start=(-1.0, -1.0, 0.0), seed=seed)
            assert r.move_base([Waypoint(0.5, -1.2), Waypoint(0.5, -1.5, 0.0)]).ok
            assert r.move_base_velocity(0.2, 0.1, 3.0).ok
            return r.base_pose(), r.true_base_pose()

    est_a, true_a = run(4)
    est_b, true_b = run(4)
    est_c, true_c = run(5)
    np.testing.assert_array_equal(est_a, est_b)
    np.testing.assert_array_equal(true_a, true_b)
    np.testing.assert_allclose(est_a, est_c, atol=1e-12)  # the estimate is what was commanded
    assert not np.allclose(true_a, true_c)  # the truth depends on the seed
    gap = np.linalg.norm(est_a[:3, 3] - true_a[:3, 3])
    assert 0.002 < gap < 0.25  # ~2.6 m driven: a few cm per metre
    est_off, true_off = run(4, drift=False)
    np.testing.assert_allclose(est_off, true_off, atol=1e-9)


def test_observation_folder_loads_with_masks_and_kinematics(world, tmp_path):
    cfg = small_cfg(noise=False)
    robot = SimRobot(world, cfg=cfg, start=(0.40, 0.0, 0.0))
    obs = robot.capture_observations(tmp_path / "empty", "stop-0")
    assert not obs.skipped and len(obs.frames) == 9
    lo, hi = box_of(world, "mug")
    centre = (lo + hi) / 2
    above = in_base(robot, [centre[0], centre[1], hi[2] + 0.10])
    assert robot.move_arm_pose(gripper_down_pose(above, 0.0)).ok
    assert robot.move_arm_pose(gripper_down_pose(above - [0, 0, 0.13], 0.0)).ok
    assert robot.close_gripper()
    assert robot.move_arm_pose(gripper_down_pose(above, 0.0)).ok
    held_joints = robot.arm_joints()
    obs = robot.capture_observations(tmp_path / "held", "stop-1")
    np.testing.assert_allclose(robot.arm_joints(), held_joints)  # the arm went back
    ds = open_dataset(tmp_path / "held")
    assert len(ds) == 9 and ds.has_ground_truth and not ds.has_poses
    fk = observation_camera_poses(robot)
    held_uid = world.uid_of["mug"]
    for i in range(len(ds)):
        f = ds.frame(i)
        name = robot.description.observation_poses[i].name
        assert f.observation_id == "stop-1" and f.pose is None
        assert (f.width, f.height) == (160, 120)
        np.testing.assert_allclose(f.camera_to_base, fk[name], atol=1e-5)
        np.testing.assert_allclose(f.base_pose_guess, robot.base_pose(), atol=1e-6)
        assert f.robot_mask is not None and f.robot_mask.any()  # the fingers are in view
        assert f.held_mask is not None and f.held_mask.sum() > 50  # and the mug between them
        assert not (f.robot_mask & f.held_mask).any()
        gt = ds.gt_instance_mask(i)
        mug_id = world.instance_by_key("mug").instance_id
        np.testing.assert_array_equal(f.held_mask, gt == mug_id)
        # exact depth through the true base pose lands in the room, above the floor
        cam = robot.true_base_pose() @ f.camera_to_base
        v, u = np.nonzero((f.depth > 0) & ~f.robot_mask & ~f.held_mask)
        z = f.depth[v, u]
        k = f.intrinsics
        pts = cam @ np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z, np.ones_like(z)])
        assert pts[2].min() > -0.01 and np.abs(pts[:2]).max() < 2.0 + 0.11
    assert held_uid in world.uid_of.values()
    ds_empty = open_dataset(tmp_path / "empty")
    assert ds_empty.frame(0).held_mask is None
    with pytest.raises(RobotError, match="already holds"):
        robot.capture_observations(tmp_path / "held")


def test_shipped_camera_poses_match_the_urdf(world):
    robot = SimRobot(world, cfg=small_cfg(), start=(0.0, 0.0, 0.0))
    fk = observation_camera_poses(robot)
    for name, c2b in robot.description.camera_to_base_poses().items():
        np.testing.assert_allclose(c2b, fk[name], atol=1e-4)


def test_arm_motion_into_the_table_is_refused(world):
    robot = SimRobot(world, cfg=small_cfg(drift=False), start=(0.40, 0.0, 0.0))
    joints = robot.arm_joints()
    into = in_base(robot, [0.9, -0.2, 0.70])  # below the table top
    result = robot.move_arm_pose(gripper_down_pose(into, 0.0))
    assert not result.ok
    assert result.collision is not None and result.collision.label == "table"
    assert robot.arm_joints() == joints
    far = robot.move_arm_pose(gripper_down_pose(in_base(robot, [2.5, 0, 1.0]), 0.0))
    assert not far.ok and "beyond the arm's reach" in far.reason


def test_start_in_collision_is_an_error_and_estimates_can_be_corrected(world):
    bodies = world.p.getNumBodies(physicsClientId=world.client)
    with pytest.raises(RobotError, match="in collision"):
        SimRobot(world, cfg=small_cfg(), start=(1.2, 0.3, 0.0))  # in the table's legs
    assert world.p.getNumBodies(physicsClientId=world.client) == bodies  # nothing left behind
    robot = SimRobot(world, cfg=small_cfg(), start=(-1.0, 0.0, 0.0))
    assert robot.move_base([Waypoint(0.0, -1.0)]).ok
    assert not np.allclose(robot.base_pose(), robot.true_base_pose())
    robot.set_base_pose_estimate(robot.true_base_pose())  # what relocalisation would do
    np.testing.assert_allclose(robot.base_pose(), robot.true_base_pose(), atol=1e-12)
    with pytest.raises(RobotError):
        robot.set_base_pose_estimate(2 * np.eye(4))


def test_fingers_cannot_pass_through_a_mug_wider_than_the_gripper():
    spec = pick_place_world()
    spec.objects[0].mesh_scale = 1.0  # pybullet_data's mug: 8.8 cm, the gripper opens 8.3 cm
    with SimWorld(spec) as world:
        world.settle(240)
        robot = SimRobot(world, cfg=small_cfg(drift=False), start=(0.45, 0.0, 0.0))
        lo, hi = box_of(world, "mug")
        body = [(lo[0] + hi[0]) / 2, lo[1] + 0.044, hi[2]]  # the handle is along +y
        assert robot.move_arm_pose(
            gripper_down_pose(in_base(robot, body) + np.array([0, 0, 0.08]))
        ).ok
        down = robot.move_arm_pose(gripper_down_pose(in_base(robot, body) - np.array([0, 0, 0.03])))
        assert not down.ok and down.collision is not None and down.collision.label == "mug"
        assert not robot.close_gripper()


def test_teleport_moves_both_poses_and_refuses_collisions(world):
    robot = SimRobot(world, cfg=small_cfg(), start=(-1.0, 0.0, 0.0))
    robot.teleport((-0.5, -1.0, 1.0))
    np.testing.assert_allclose(robot.true_base_pose(), robot.base_pose())
    np.testing.assert_allclose(robot.true_base_pose()[:2, 3], (-0.5, -1.0))
    with pytest.raises(RobotError, match="cannot teleport"):
        robot.teleport((1.2, 0.0, 0.0))  # into the table
    np.testing.assert_allclose(robot.true_base_pose()[:2, 3], (-0.5, -1.0))


def test_line_moves_keep_the_tcp_on_the_segment(world, monkeypatch):
    cfg = small_cfg(drift=False)
    robot = SimRobot(world, cfg=cfg, start=(0.40, 0.0, 0.0))
    a = gripper_down_pose([0.45, -0.15, 0.95], 0.0)
    b = gripper_down_pose([0.45, 0.15, 0.80], 0.3)
    assert robot.move_arm_pose(a).ok
    seen: list[np.ndarray] = []
    check = robot._hit_at_current

    def record(arm_only: bool):
        seen.append(robot.tcp_pose()[:3, 3].copy())
        return check(arm_only)

    monkeypatch.setattr(robot, "_hit_at_current", record)
    assert robot.move_arm_line(b).ok
    pts = np.array(seen)
    assert len(pts) >= 30  # 34 cm in 1 cm steps
    ab = b[:3, 3] - a[:3, 3]
    s = (pts - a[:3, 3]) @ ab / (ab @ ab)
    off_line = np.linalg.norm(pts - (a[:3, 3] + s[:, None] * ab), axis=1)
    assert off_line.max() < 2 * cfg.robot.ik_position_tol_m
    assert np.all(np.diff(s) > 0)  # monotonic along the segment
    np.testing.assert_allclose(robot.tcp_pose()[:3, 3], b[:3, 3], atol=cfg.robot.ik_position_tol_m)
    monkeypatch.undo()
    through = robot.move_arm_line(gripper_down_pose(in_base(robot, [0.9, -0.2, 0.65]), 0.0))
    assert not through.ok  # through the table top: no IK on the far side, or a collision
