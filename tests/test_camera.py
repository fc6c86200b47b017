from __future__ import annotations

import numpy as np

from dovsg.geometry.camera import backproject, project


def test_backproject_then_project_is_identity(synthetic):
    frames, _ = synthetic
    f = frames[2]
    pts, flat = backproject(f.depth, f.intrinsics, pose=f.pose)
    uv, z, inside = project(pts, f.intrinsics, f.pose)
    assert inside.all()
    v, u = np.divmod(flat, f.width)
    np.testing.assert_allclose(uv[:, 0], u, atol=1e-6)
    np.testing.assert_allclose(uv[:, 1], v, atol=1e-6)
    np.testing.assert_allclose(z, f.depth.reshape(-1)[flat], rtol=1e-6)


def test_backproject_respects_mask_and_invalid_depth(synthetic):
    f = synthetic[0][0]
    depth = f.depth.copy()
    depth[0, :] = 0
    depth[1, :] = np.nan
    mask = np.ones_like(depth, bool)
    mask[:, :10] = False
    pts, flat = backproject(depth, f.intrinsics, mask=mask)
    v, u = np.divmod(flat, f.width)
    assert (v >= 2).all() and (u >= 10).all()
    assert len(pts) == (f.height - 2) * (f.width - 10)


def test_points_behind_camera_are_outside(synthetic):
    f = synthetic[0][0]
    behind = f.pose[:3, 3] - 1.0 * f.pose[:3, 2]
    _, _, inside = project(behind[None], f.intrinsics, f.pose)
    assert not inside[0]


def test_project_to_pixels_keeps_the_image_points_with_rounded_pixels() -> None:
    from dovsg.geometry.camera import project_to_pixels
    from dovsg.types import Intrinsics

    intr = Intrinsics(10.0, 10.0, 1.5, 1.5, 4, 4)  # a 4 x 4 image, principal point at its centre
    pts = np.array(
        [
            [0.0, 0.0, 1.0],  # u = v = 1.5: rounds to the even pixel 2
            [-0.199, -0.199, 1.0],  # u = v = -0.49: inside, clipped to pixel 0
            [0.5, 0.0, 1.0],  # u = 6.5: outside
            [0.0, 0.0, -1.0],  # behind the camera
            [0.1, 0.0, 2.0],  # u = 2.0, z = 2
        ]
    )
    idx, u, v, z = project_to_pixels(pts, intr, np.eye(4))
    assert idx.tolist() == [0, 1, 4]
    assert u.tolist() == [2, 0, 2] and v.tolist() == [2, 0, 2]
    np.testing.assert_allclose(z, [1.0, 1.0, 2.0])


def test_sample_views_gives_the_measured_depth_at_each_posed_views_points() -> None:
    from dovsg.geometry.camera import sample_views
    from dovsg.types import Intrinsics, RGBDFrame

    intr = Intrinsics(10.0, 10.0, 1.5, 1.5, 4, 4)
    depth = np.arange(16, dtype=np.float32).reshape(4, 4)
    rgb = np.zeros((4, 4, 3), np.uint8)
    ahead = RGBDFrame(rgb, depth, intr, np.eye(4), "ahead", 0)
    unposed = RGBDFrame(rgb, depth, intr, None, "unposed", 1)
    back = np.diag([-1.0, 1.0, -1.0, 1.0])  # turned round: every point is behind it
    behind = RGBDFrame(rgb, depth, intr, back, "behind", 2)
    pts = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [0.1, 0.0, 2.0]])
    got = list(sample_views(pts, [unposed, behind, ahead]))
    assert len(got) == 1
    view, idx, u, v, z, d = got[0]
    assert view is ahead and idx.tolist() == [0, 2] and u.tolist() == v.tolist() == [2, 2]
    np.testing.assert_allclose(z, [1.0, 2.0])
    assert d.dtype == np.float64 and d.tolist() == [10.0, 10.0]  # depth[2, 2]
