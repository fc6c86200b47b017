"""ICP from the odometry prior when the PnP pose is a look-alike place (issue 9)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

import dovsg.slam.reloc.relocaliser as reloc_mod
from dovsg.config import RelocConfig
from dovsg.geometry.transforms import make_pose
from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase

from .conftest import pose_error, query_poses, rendered


def _yaw(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


@pytest.fixture()
def wrong_pnp(monkeypatch: pytest.MonkeyPatch) -> None:
    real = reloc_mod.solve_base_pose

    def far_off(*args, **kwargs):  # type: ignore[no-untyped-def]
        est = real(*args, **kwargs)
        if est is None:
            return None
        bad = est.base_pose.copy()
        bad[:3, :3] = _yaw(140.0) @ bad[:3, :3]
        bad[:3, 3] += [1.6, -0.8, 0.0]
        return replace(est, base_pose=bad)

    monkeypatch.setattr(reloc_mod, "solve_base_pose", far_off)


def test_icp_from_the_prior_rescues_a_wrong_pnp_pose(
    wrong_pnp: None, synthetic_db: KeyframeDatabase, reloc_cfg: RelocConfig
) -> None:
    truth = query_poses(1)[0]
    guess = make_pose(_yaw(2.0) @ truth[:3, :3], truth[:3, 3] + [0.05, -0.04, 0.0])
    view = replace(rendered(truth).with_pose(None), base_pose_guess=guess)
    off = FeatureRelocaliser(synthetic_db, replace(reloc_cfg, icp_retry_from_prior=False))
    assert not off.relocalise([view]).ok
    result = FeatureRelocaliser(synthetic_db, reloc_cfg).relocalise([view])
    assert result.ok, result.failure
    assert result.base_pose is not None
    trans, rot = pose_error(result.base_pose, truth)
    assert trans < 0.01 and rot < 0.5, (trans, rot)
    assert "icp_prior" in result.timings_s
