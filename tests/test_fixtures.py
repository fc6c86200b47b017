"""The synthetic fixture must be geometrically exact: other tests rely on it."""

from __future__ import annotations

import numpy as np

from dovsg.fixtures import FLOOR_INSTANCE, synthetic_scan


def test_fixture_depth_back_projects_onto_known_surfaces():
    frames, masks = synthetic_scan(n_frames=3, width=80, height=60)
    for f, m in zip(frames, masks, strict=True):
        k = f.intrinsics
        v, u = np.nonzero(m == FLOOR_INSTANCE)
        z = f.depth[v, u].astype(np.float64)
        cam = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], 1)
        world = cam @ f.pose[:3, :3].T + f.pose[:3, 3]
        assert np.abs(world[:, 2]).max() < 1e-4  # floor pixels lie on z = 0
        assert f.valid_depth.all()


def test_fixture_is_deterministic():
    a, _ = synthetic_scan(n_frames=2, width=32, height=24)
    b, _ = synthetic_scan(n_frames=2, width=32, height=24)
    np.testing.assert_array_equal(a[1].rgb, b[1].rgb)
