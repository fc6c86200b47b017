"""A few real 7-Scenes queries against a handful of keyframes (skipped without the data)."""

from __future__ import annotations

from pathlib import Path

from dovsg.config import RelocConfig
from dovsg.io import open_dataset
from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase
from dovsg.slam.reloc.registration import SEVEN_SCENES_KINECT, register_colour_to_depth

from .conftest import pose_error


def test_real_queries_relocalise_within_5cm_5deg(redkitchen: Path) -> None:
    scan = open_dataset(redkitchen)
    cfg = RelocConfig()
    # as the benchmark does: the Kinect's colour registered to its depth camera first
    frames = [register_colour_to_depth(f, SEVEN_SCENES_KINECT) for f in scan.frames("260:300:8")]
    db = KeyframeDatabase.build(frames, cfg)
    reloc = FeatureRelocaliser(db, cfg)
    for index in (300, 306):
        query = register_colour_to_depth(scan.frame(index), SEVEN_SCENES_KINECT)
        assert query.pose is not None
        result = reloc.relocalise([query.with_pose(None)])
        assert result.ok, result.failure
        assert result.base_pose is not None and result.confidence is not None
        trans, rot = pose_error(result.base_pose, query.pose)
        assert trans < 0.05 and rot < 5.0, (index, trans, rot)
        assert result.confidence.inliers >= cfg.min_pnp_inliers
