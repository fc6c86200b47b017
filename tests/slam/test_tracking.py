"""Tracking on a few frames: the synthetic room (exact poses) and the real redkitchen frames."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from dovsg.cli import main
from dovsg.config import OdometryConfig
from dovsg.fixtures import default_intrinsics, render
from dovsg.geometry.transforms import is_rigid, look_at
from dovsg.io import write_scan
from dovsg.slam.baseline import frame_to_frame_legacy
from dovsg.slam.evaluate import absolute_trajectory_error
from dovsg.slam.tracker import track
from dovsg.types import RGBDFrame


@pytest.fixture(scope="module")
def arc():
    """16 frames on a 45-degree arc around the synthetic room's table, 1.4 m high."""
    intr = default_intrinsics(160, 120)
    centre = np.array([2.0, 1.5, 0.5])
    frames = []
    for k in range(16):
        a = np.radians(3.0 * k)
        pose = look_at(centre + np.array([1.3 * np.cos(a), 1.3 * np.sin(a), 0.9]), centre)
        rgb, depth, _ = render(pose, intr)
        frames.append(RGBDFrame(rgb, depth, intr, pose, f"{k:06d}", k, timestamp=k / 10))
    return frames


def test_keyframe_tracking_on_synthetic_arc(arc):
    traj = track(arc, OdometryConfig(image_scale=1.0, chain_scale=0.5))
    gt = np.array([f.pose for f in arc])
    err = absolute_trajectory_error(traj.poses, gt)
    assert traj.poses.shape == (16, 4, 4)
    assert err.ate_rmse_m < 0.015
    assert traj.tracking_failures == 0
    assert traj.keyframes[0] == 0 and 2 <= len(traj.keyframes) < 16
    assert traj.loop_edges >= 1  # local edges to older keyframes were verified
    # the world is the first camera
    np.testing.assert_allclose(traj.poses[0], np.eye(4), atol=1e-6)
    # every frame is tracked against a keyframe at or before it
    kf_frames = np.array(traj.keyframes)[traj.keyframe_of]
    assert np.all(kf_frames <= np.arange(16))


def test_poses_command_writes_floor_aligned_scan(arc, tmp_path):
    src = tmp_path / "scan"
    write_scan(src, [dataclasses.replace(f, pose=None) for f in arc])
    out = tmp_path / "posed"
    rc = main(
        [
            *("--set", "odometry.image_scale=1.0", "--set", "odometry.chain_scale=0.5"),
            *("poses", str(src), "--out", str(out)),
        ]
    )
    assert rc == 0
    index = json.loads((out / "scan.json").read_text())
    poses = np.array([f["camera_to_world"] for f in index["frames"]])
    assert poses.shape == (16, 4, 4)
    # floor-aligned: cameras 1.4 m above the floor, +z up, camera image-down has -z
    np.testing.assert_allclose(poses[:, 2, 3], 1.4, atol=0.03)
    assert np.all(poses[:, 2, 1] < -0.3)
    # the relative motion matches the ground truth
    gt = np.array([f.pose for f in arc])
    assert absolute_trajectory_error(poses, gt).ate_rmse_m < 0.015
    assert index["meta"]["keyframes"][0] == 0


def test_poses_command_errors(tmp_path):
    assert main(["poses", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    bad = tmp_path / "t.txt"
    bad.write_text("1 2 3\n")
    scan = tmp_path / "s"
    scan.mkdir()
    (scan / "x").write_text("")
    assert (
        main(["poses", str(scan), "--out", str(tmp_path / "o"), "--floor-transform", str(bad)]) == 2
    )


@pytest.mark.shared_data
def test_legacy_frame_to_frame_baseline_on_synthetic_arc(arc):
    traj = frame_to_frame_legacy(arc, OdometryConfig())
    err = absolute_trajectory_error(traj.poses, np.array([f.pose for f in arc]))
    assert err.ate_rmse_m < 0.015
    assert traj.tracking_failures == 0 and len(traj.keyframes) == 16
    assert all(is_rigid(p, atol=1e-9) for p in traj.poses)


def test_redkitchen_sequence_through_the_old_divergence(redkitchen):
    """Frames 50-130: the segment where the tracker used to diverge (non-rigid chaining)."""
    from dovsg.io import open_dataset

    frames = list(open_dataset(redkitchen).frames("50:130:2"))
    traj = track(frames, OdometryConfig())
    err = absolute_trajectory_error(traj.poses, np.array([f.pose for f in frames]))
    assert err.ate_rmse_m < 0.03
    assert traj.tracking_failures == 0
    assert 2 <= len(traj.keyframes) < 20
    assert all(is_rigid(p, atol=1e-9) for p in traj.poses)
