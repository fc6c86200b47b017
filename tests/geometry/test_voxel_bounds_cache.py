from __future__ import annotations

import numpy as np
import pytest

from dovsg.geometry.voxels import VoxelError, VoxelSet


def test_bounds_are_computed_once_and_read_only() -> None:
    rng = np.random.default_rng(0)
    pts = rng.uniform(-1.0, 2.0, (500, 3))
    vs = VoxelSet.from_points(pts, size=0.05)
    c = vs.centres()
    lo, hi = vs.bounds()
    np.testing.assert_array_equal(lo, c.min(axis=0))
    np.testing.assert_array_equal(hi, c.max(axis=0))
    again = vs.bounds()
    assert again[0] is lo and again[1] is hi  # memoised: the arrays never change
    with pytest.raises(ValueError):
        lo += 1.0  # a caller cannot corrupt the memo
    sub = vs.select(c[:, 0] < 0.5)  # a new set has its own bounds
    np.testing.assert_array_equal(sub.bounds()[1], sub.centres().max(axis=0))
    assert sub.bounds()[1][0] < hi[0]
    with pytest.raises(VoxelError):
        VoxelSet.empty(0.05).bounds()
