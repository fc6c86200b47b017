from __future__ import annotations

import numpy as np

from dovsg.geometry.transforms import invert, make_pose
from dovsg.slam.reloc.pnp import ViewMatches, kabsch, rigid_ransac, solve_base_pose


def random_pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    return make_pose(q, rng.normal(size=3))


def test_kabsch_recovers_a_batch_of_rigid_transforms() -> None:
    rng = np.random.default_rng(0)
    poses = np.stack([random_pose(rng) for _ in range(4)])
    src = rng.normal(size=(4, 10, 3))
    dst = np.einsum("bij,bnj->bni", poses[:, :3, :3], src) + poses[:, None, :3, 3]
    np.testing.assert_allclose(kabsch(src, dst), poses, atol=1e-9)


def test_rigid_ransac_ignores_half_outliers() -> None:
    rng = np.random.default_rng(1)
    pose = random_pose(rng)
    src = rng.uniform(-2, 2, size=(80, 3))
    dst = src @ pose[:3, :3].T + pose[:3, 3] + rng.normal(scale=0.005, size=(80, 3))
    dst[40:] = rng.uniform(-3, 3, size=(40, 3))
    found = rigid_ransac(src, dst, 0.05, 200)
    assert found is not None
    est, inliers = found
    assert inliers[:40].all() and inliers[40:].sum() <= 2
    assert np.linalg.norm(est[:3, 3] - pose[:3, 3]) < 0.01


def test_joint_pnp_with_camera_to_base_and_outliers() -> None:
    rng = np.random.default_rng(2)
    base = make_pose(np.eye(3), [1.0, 2.0, 0.5])
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    views = []
    for c2b in (make_pose(np.eye(3), [0, 0, 0.3]), make_pose(np.eye(3), [0.2, 0, 0])):
        cam = rng.uniform([-1, -1, 1.5], [1, 1, 3.0], size=(60, 3))
        world = cam @ (base @ c2b)[:3, :3].T + (base @ c2b)[:3, 3]
        uv = cam[:, :2] / cam[:, 2:] * 500 + [320, 240]
        uv[45:] = rng.uniform(0, 480, size=(15, 2))  # a quarter are wrong matches
        views.append(ViewMatches(k, c2b, uv, world, np.zeros(60, np.int64), cam))
    est = solve_base_pose(views, 3.0, 300, 30, 0.05, 12)
    assert est is not None and est.inliers >= 90
    np.testing.assert_allclose(est.base_pose, base, atol=1e-4)
    assert invert(est.base_pose).shape == (4, 4)
