"""Exact rigidity of chained registrations, and the appearance (ORB + RANSAC) loop candidates."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dovsg.config import OdometryConfig
from dovsg.geometry.transforms import invert, is_rigid, make_pose, transform_points
from dovsg.slam.odometry import disagreement, rigid
from dovsg.slam.place_recognition import PlaceDatabase, describe, rigid_ransac


def test_rigid_stops_the_inverse_chain_from_blowing_up():
    """invert() transposes: a rotation off by 1e-6 grows ~2x per keyframe-relative step."""
    rng = np.random.default_rng(0)
    step = make_pose(Rotation.from_rotvec([0.0, 0.02, 0.0]).as_matrix(), [0.01, 0, 0])

    def noisy(m):
        return m + np.pad(rng.normal(0, 1e-6, (3, 3)), ((0, 1), (0, 1)))

    raw, fixed = np.eye(4), np.eye(4)
    for _ in range(40):  # pose_k = pose_{k-1} @ (inv(pose_{k-1}) @ pose_{k-1} @ step)
        with np.errstate(all="ignore"):  # the unfixed chain overflows
            raw = raw @ noisy(invert(raw) @ raw @ step)
        fixed = rigid(fixed @ rigid(noisy(invert(fixed) @ fixed @ step)))
    assert not is_rigid(raw, atol=1e-3)
    assert is_rigid(fixed, atol=1e-9)
    expected = np.linalg.matrix_power(step, 40)
    t, deg = disagreement(fixed, expected)
    assert t < 1e-3 and deg < 0.01


def test_rigid_ransac_recovers_a_transform_among_outliers():
    rng = np.random.default_rng(1)
    truth = make_pose(
        Rotation.from_euler("xyz", [5, -20, 10], degrees=True).as_matrix(), [0.3, -0.1, 0.5]
    )
    src = rng.uniform(-1, 1, (200, 3)) + np.array([0.0, 0.0, 2.0])
    dst = transform_points(truth, src) + rng.normal(0, 0.005, (200, 3))
    dst[:60] = rng.uniform(-1, 1, (60, 3))  # 30 % wrong matches
    est, inliers = rigid_ransac(src, dst, 0.03, 200, seed=0)
    t, deg = disagreement(est, truth)
    assert t < 0.01 and deg < 0.5
    assert inliers[60:].mean() > 0.95 and inliers[:60].mean() < 0.1
    same, _ = rigid_ransac(src, dst, 0.03, 200, seed=0)
    np.testing.assert_array_equal(same, est)  # seeded
    assert rigid_ransac(src[:2], dst[:2], 0.03, 10, seed=0)[1].sum() == 0


def test_place_candidates_on_redkitchen(redkitchen):
    from dovsg.io import open_dataset

    reader = open_dataset(redkitchen)
    cfg = OdometryConfig(loop_min_separation=1)
    db = PlaceDatabase(cfg)
    frames = [reader.frame(i) for i in (0, 300, 8)]  # 8 revisits 0; 300 looks elsewhere
    for f in frames:
        db.add(describe(f, cfg))
    assert len(db.features[0]) > 100 and db.features[0].descriptors.shape[1] == 32
    found = db.candidates(2)
    assert [m.keyframe for m in found] == [0]
    truth = invert(frames[0].pose) @ frames[2].pose
    t, deg = disagreement(found[0].transform, truth)
    assert found[0].inliers >= cfg.place_min_inliers
    assert t < 0.05 and deg < 3.0
    assert db.candidates(0) == []  # nothing older
