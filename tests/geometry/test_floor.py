from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dovsg.config import FloorConfig
from dovsg.geometry.camera import frame_points
from dovsg.geometry.floor import FloorNotFoundError, find_floor
from dovsg.geometry.transforms import make_pose, transform_points

FAST = FloorConfig(sample_points=40000, ransac_iterations=300)


def tilted_scan(synthetic, seed=3):
    frames, masks = synthetic
    tilt = make_pose(
        Rotation.from_euler("xyz", [40, -25, 70], degrees=True).as_matrix(), [0.3, -1.2, 2.0]
    )
    pts, inst = [], []
    for f, m in zip(frames, masks, strict=True):
        p, flat = frame_points(f.depth, f.intrinsics, f.pose, 0.05, 10.0)
        pts.append(transform_points(tilt, p))
        inst.append(m.reshape(-1)[flat])
    poses = np.array([tilt @ f.pose for f in frames])
    return np.vstack(pts), np.concatenate(inst), poses, tilt


def test_floor_alignment_undoes_a_tilt(synthetic):
    pts, inst, poses, tilt = tilted_scan(synthetic)
    fa = find_floor(pts, poses, FAST)
    aligned = transform_points(fa.transform, pts)
    floor = aligned[inst == 1]
    floor = floor[np.abs(floor[:, 2]) < 0.1]  # instance 1 is the floor (walls are 2)
    assert len(floor) > 100
    assert np.abs(np.median(floor[:, 2])) < 0.005
    assert np.percentile(np.abs(floor[:, 2]), 95) < 0.01
    # +z is up: the table top (0.75 m) and the cameras (1.4 m) are above the floor
    table = aligned[inst == 3]
    assert np.percentile(table[:, 2], 95) == pytest.approx(0.75, abs=0.02)
    assert fa.camera_height_m == pytest.approx(1.4, abs=0.02)
    # the alignment equals the inverse tilt up to a rotation about z and an xy shift
    rel = fa.transform @ tilt
    np.testing.assert_allclose(rel[:3, 2], [0, 0, 1], atol=0.01)
    assert rel[2, 3] == pytest.approx(0.0, abs=0.01)
    np.testing.assert_allclose(fa.apply_to_poses(poses)[:, 2, 3], 1.4, atol=0.02)


def test_floor_from_mask_points(synthetic):
    pts, inst, poses, tilt = tilted_scan(synthetic)
    fa = find_floor(pts, poses, FAST, floor_points=pts[inst == 1])
    np.testing.assert_allclose(fa.transform[:3, :3] @ tilt[:3, 2], [0, 0, 1], atol=0.01)
    assert transform_points(fa.transform, transform_points(tilt, np.zeros((1, 3))))[0, 2] == (
        pytest.approx(0.0, abs=0.01)
    )
    assert fa.floor.support > 0.5  # fitted to the mask's points only


def test_no_floor_is_reported(synthetic):
    pts, inst, poses, _ = tilted_scan(synthetic)
    walls_only = pts[inst == 2]
    # cameras looking sideways: a "down" far from every wall normal, and the walls need support
    with pytest.raises(FloorNotFoundError, match="Pass the floor transform"):
        find_floor(
            walls_only,
            poses,
            FloorConfig(
                sample_points=20000, ransac_iterations=200, max_planes=2, max_angle_to_down_deg=10
            ),
        )
    with pytest.raises(FloorNotFoundError, match="too few"):
        find_floor(pts[:5], poses, FAST)


@pytest.mark.shared_data
def test_redkitchen_floor_and_table(redkitchen):
    import open3d as o3d

    from dovsg.io import open_dataset

    frames = list(open_dataset(redkitchen).frames("0:600:30"))
    pts = np.vstack(
        [frame_points(f.depth, f.intrinsics, f.pose, 0.1, 4.0, stride=6)[0] for f in frames]
    )
    poses = np.array([f.pose for f in frames])
    fa = find_floor(pts, poses, FloorConfig(sample_points=60000))
    a = transform_points(fa.transform, pts)
    o3d.utility.random.seed(0)
    for lo, hi, expect_height, tol in [(-0.05, 0.05, 0.0, 0.02), (0.6, 0.9, None, None)]:
        band = a[(a[:, 2] > lo) & (a[:, 2] < hi)]
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(band))
        model, idx = cloud.segment_plane(0.02, 3, 500)
        normal = np.asarray(model[:3]) / np.linalg.norm(model[:3])
        assert np.degrees(np.arccos(abs(normal[2]))) < 3.0
        assert len(idx) > 0.3 * len(band)
        if expect_height is not None:
            # the inliers' median height: RANSAC's own model can sit anywhere within its
            # 2 cm threshold of the surface
            height = float(np.median(band[np.asarray(idx), 2]))
            assert abs(height - expect_height) < tol
    assert 1.0 < fa.camera_height_m < 2.0
