"""bench update's second, CPU-timed map update takes the poses the first one found."""

from __future__ import annotations

import numpy as np

from dovsg.eval.update_bench import KnownPoses
from dovsg.types import Intrinsics, RGBDFrame


def _view(x: float) -> RGBDFrame:
    intr = Intrinsics(2.0, 2.0, 2.0, 1.5, 4, 3)
    lift = np.eye(4)
    lift[2, 3] = 1.2  # the camera 1.2 m above the base
    pose = np.eye(4)
    pose[0, 3] = x
    return RGBDFrame(
        np.zeros((3, 4, 3), np.uint8),
        np.ones((3, 4), np.float32),
        intr,
        pose @ lift,
        frame_id=f"x{x}",
        index=0,
        camera_to_base=lift,
    )


def test_poses_come_back_observation_by_observation() -> None:
    posed = [_view(0.0), _view(0.1), _view(2.0)]
    reloc = KnownPoses(posed)
    first = reloc.relocalise([v.with_pose(None) for v in posed[:2]])
    second = reloc.relocalise([posed[2].with_pose(None)])
    assert first.ok and second.ok
    np.testing.assert_allclose(first.camera_poses[1], posed[1].pose)
    np.testing.assert_allclose(second.camera_poses[0], posed[2].pose)
    # the base is the first view's camera pose less its mount
    np.testing.assert_allclose(second.base_pose[:3, 3], [2.0, 0.0, 0.0])
