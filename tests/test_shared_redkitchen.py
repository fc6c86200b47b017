"""The project's real-data fixture, read through the 7-Scenes reader."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.io import open_dataset

pytestmark = pytest.mark.shared_data


def test_redkitchen_reads_as_7scenes(redkitchen):
    reader = open_dataset(redkitchen)
    assert reader.format_name == "7scenes"
    assert len(reader) == 600
    intr = reader.intrinsics
    assert (intr.width, intr.height, intr.fx, intr.fy) == (640, 480, 585.0, 585.0)
    f = reader.frame(0)
    valid = f.depth[f.valid_depth]
    # a kitchen seen from a hand-held Kinect: metres, not millimetres
    assert 0.3 < np.median(valid) < 4.0
    assert f.pose is not None
    r = f.pose[:3, :3]
    assert np.abs(r.T @ r - np.eye(3)).max() < 1e-9  # re-orthonormalised
