from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from dovsg.robot.description import (
    RobotDescriptionError,
    description_to_dict,
    load_description,
    parse_description,
    shipped_descriptions,
)


def test_shipped_sim_description_is_complete():
    d = load_description()
    assert "sim_xarm6.yaml" in shipped_descriptions()
    assert d.name == "sim-xarm6-mobile"
    assert len(d.observation_poses) == 9  # the paper's nine wrist poses
    assert (d.camera.width, d.camera.height) == (640, 480)
    assert d.camera_to_gripper is not None and d.camera_to_base is None
    assert d.dof == 6 and all(o.joints is not None for o in d.observation_poses)
    assert 0 < d.gripper_width_m < 0.2 and 0.3 < d.reach_m < 1.5 and d.base_radius_m > 0
    assert d.sim is not None and d.sim.urdf == "xarm/xarm6_with_gripper.urdf"
    # every observation camera looks forward (+x of the base) and down, image-down ~ world-down
    for name, c2b in d.camera_to_base_poses().items():
        assert c2b[0, 2] > 0.3, name
        assert c2b[2, 2] < 0.1, name
        assert c2b[2, 1] < -0.4, name


def test_cameras_at_composes_base_and_camera_to_base():
    d = load_description()
    base = np.eye(4)
    base[:3, 3] = [1.0, 2.0, 0.0]
    cams = dict(d.cameras_at(base))
    name = d.observation_poses[0].name
    np.testing.assert_allclose(cams[name], base @ d.observation_pose(name).camera_to_base)
    with pytest.raises(RobotDescriptionError, match="no observation pose 'nope'"):
        d.observation_pose("nope")


def test_intrinsics_resample_to_small_images():
    d = load_description()
    small = d.intrinsics_at(160, 120)
    assert (small.width, small.height) == (160, 120)
    assert small.fx == pytest.approx(d.camera.fx / 4)
    assert d.intrinsics_at() == d.camera


def test_round_trip_through_json(tmp_path):
    d = load_description()
    path = tmp_path / "robot.json"
    path.write_text(json.dumps(description_to_dict(d)))
    back = load_description(path)
    assert back.name == d.name and back.camera == d.camera
    np.testing.assert_allclose(back.camera_to_gripper, d.camera_to_gripper, atol=1e-6)
    assert [o.joints for o in back.observation_poses] == [o.joints for o in d.observation_poses]
    assert back.sim == d.sim and back.source == str(path)


def _valid() -> dict:
    return description_to_dict(load_description())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("base_radius_m"), "missing key 'base_radius_m'"),
        (lambda d: d.update(base_radius_m=-1), "base_radius_m: must be a positive"),
        (lambda d: d.update(schema="other"), "not a robot description"),
        (lambda d: d.update(version=99), "newer than this dovsg reads"),
        (lambda d: d.update(camera_to_base=np.eye(4).tolist()), "exactly one of"),
        (lambda d: d.pop("camera_to_gripper"), "exactly one of"),
        (lambda d: d.update(camera_to_gripper=[[1, 0], [0, 1]]), "camera_to_gripper: must be"),
        (
            lambda d: d.update(camera_to_gripper=(2 * np.eye(4)).tolist()),
            "camera_to_gripper: last row",
        ),
        (lambda d: d["camera"].pop("fx"), "camera: invalid intrinsics"),
        (lambda d: d["observation_poses"][2].update(joints=[0, 1]), r"observation_poses\[2\]"),
        (lambda d: d.update(observation_poses=[]), "observation_poses: must be a non-empty"),
        (
            lambda d: d["observation_poses"][1].update(name=d["observation_poses"][0]["name"]),
            "names must be unique",
        ),
        (lambda d: d["sim"].update(arm_joints=["a", "b"]), "sim.arm_joints"),
        (lambda d: d["arm"].pop("home_joints"), "missing key 'arm.home_joints'"),
    ],
)
def test_invalid_descriptions_name_the_file_and_key(tmp_path, edit, message):
    data = _valid()
    edit(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(RobotDescriptionError, match=message) as info:
        load_description(path)
    assert str(path) in str(info.value)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(RobotDescriptionError, match="cannot read"):
        load_description(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(RobotDescriptionError, match="not valid JSON"):
        load_description(bad)
    with pytest.raises(RobotDescriptionError, match="top level must be a mapping"):
        parse_description([1, 2], "inline")


def test_pose_given_by_camera_to_base_only_is_accepted():
    data = _valid()
    data["observation_poses"] = [{"name": "a", "camera_to_base": np.eye(4).tolist()}]
    d = parse_description(data, "inline")
    assert d.observation_poses[0].joints is None
    assert list(d.camera_to_base_poses()) == ["a"]


def test_the_simulator_loader_delegates_to_the_description():
    from importlib import resources

    from dovsg.sim.robot import load_robot

    sim_view = load_robot()
    d = load_description()
    assert sim_view.name == d.name and sim_view.standoff_m == d.standoff_m
    assert sim_view.observation_poses.keys() == d.camera_to_base_poses().keys()
    old = load_robot(str(resources.files("dovsg.sim").joinpath("provisional_robot.json")))
    assert len(old.observation_poses) == 4  # the older provisional shape is still read
