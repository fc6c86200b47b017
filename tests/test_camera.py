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
