from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dovsg.config import RelocConfig
from dovsg.geometry.transforms import invert, make_pose
from dovsg.slam.reloc import FailureReason, FeatureRelocaliser, KeyframeDatabase, RelocResult
from dovsg.types import Intrinsics, RGBDFrame

from .conftest import HEIGHT, memory_digest, pose_error, query_poses, rendered


def yaw(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def assert_located(result: RelocResult, truth: np.ndarray, cm: float = 1.0) -> None:
    assert result.ok, result.failure
    assert result.base_pose is not None and result.confidence is not None
    trans, rot = pose_error(result.base_pose, truth)
    assert trans < cm / 100 and rot < 0.5, (trans, rot)
    assert result.confidence.inliers >= 15
    assert 0.5 < result.confidence.fitness <= 1.0
    assert 0 < result.confidence.rmse < 0.01


def test_relocalises_unseen_viewpoints_exactly(relocaliser: FeatureRelocaliser) -> None:
    for k, truth in enumerate(query_poses(3)):
        result = relocaliser.relocalise([rendered(truth, f"q{k}").with_pose(None)])
        assert_located(result, truth)
        assert len(result.camera_poses) == 1
        np.testing.assert_allclose(result.camera_poses[0], result.base_pose)
        doc = result.to_dict()
        assert doc["ok"] and doc["keyframes"] and "failure" not in doc


def test_views_of_one_observation_are_solved_jointly(relocaliser: FeatureRelocaliser) -> None:
    p1, p2 = query_poses(2)
    c1 = make_pose(yaw(10.0), [0.0, -0.3, 0.1])  # camera_to_base of the first camera
    base = p1 @ invert(c1)
    c2 = invert(base) @ p2
    v1 = replace(rendered(p1, "a").with_pose(None), camera_to_base=c1, observation_id="obs")
    v2 = replace(rendered(p2, "b").with_pose(None), camera_to_base=c2, observation_id="obs")
    # the second camera alone sees nothing to match (a blank image): only the pair locates it
    v2.rgb = np.full_like(v2.rgb, 128)
    alone = relocaliser.relocalise([v2])
    assert not alone.ok and alone.failure is not None
    assert alone.failure.reason is FailureReason.TOO_FEW_MATCHES
    result = relocaliser.relocalise([v1, v2])
    assert_located(result, base)
    assert pose_error(result.camera_poses[0], p1)[0] < 0.01
    assert pose_error(result.camera_poses[1], p2)[0] < 0.01


def test_a_wrong_base_pose_guess_is_not_trusted(relocaliser: FeatureRelocaliser) -> None:
    truth = query_poses(1)[0]
    guess = make_pose(yaw(15.0) @ truth[:3, :3], truth[:3, 3] + [0.3, -0.2, 0.1])
    view = replace(rendered(truth).with_pose(None), base_pose_guess=guess)
    assert_located(relocaliser.relocalise([view]), truth)
    assert_located(relocaliser.relocalise([view.with_pose(None)], prior=guess), truth)


def test_memory_is_byte_identical_after_success(
    relocaliser: FeatureRelocaliser, synthetic_db: KeyframeDatabase
) -> None:
    before = memory_digest(synthetic_db)
    assert relocaliser.relocalise([rendered(query_poses(1)[0]).with_pose(None)]).ok
    assert memory_digest(synthetic_db) == before


def _bad_views() -> dict[FailureReason, list[RGBDFrame]]:
    truth = query_poses(1)[0]
    no_intr = rendered(truth).with_pose(None)
    no_intr.intrinsics = None  # type: ignore[assignment]
    mismatch = rendered(truth).with_pose(None)
    mismatch.rgb = mismatch.rgb[: HEIGHT // 2]
    wrong_intr = rendered(truth).with_pose(None)
    wrong_intr.intrinsics = Intrinsics(100, 100, 50, 40, 100, 80)
    empty = rendered(truth).with_pose(None)
    empty.depth = np.zeros_like(empty.depth)
    nan_depth = rendered(truth).with_pose(None)
    nan_depth.depth = np.full_like(nan_depth.depth, np.nan)
    a, b = (replace(rendered(truth), observation_id=o) for o in ("o1", "o2"))
    skew = replace(rendered(truth), camera_to_base=np.diag([2.0, 1.0, 1.0, 1.0]))
    return {
        FailureReason.MISSING_INTRINSICS: [no_intr],
        FailureReason.SIZE_MISMATCH: [mismatch, wrong_intr],
        FailureReason.EMPTY_DEPTH: [empty, nan_depth],
        FailureReason.MIXED_OBSERVATIONS: [a, b],
        FailureReason.BAD_CAMERA_TO_BASE: [skew],
    }


@pytest.mark.parametrize("reason", list(_bad_views()))
def test_bad_input_fails_with_its_reason_and_leaves_the_memory(
    reason: FailureReason, relocaliser: FeatureRelocaliser, synthetic_db: KeyframeDatabase
) -> None:
    before = memory_digest(synthetic_db)
    views = _bad_views()[reason]
    if reason in (FailureReason.MIXED_OBSERVATIONS,):
        results = [relocaliser.relocalise(views)]
    else:
        results = [relocaliser.relocalise([v]) for v in views]
    for result in results:
        assert not result.ok and result.base_pose is None and result.camera_poses == ()
        assert result.failure is not None and result.failure.reason is reason
        assert result.failure.message
    assert memory_digest(synthetic_db) == before


def test_no_views_is_a_failure(relocaliser: FeatureRelocaliser) -> None:
    result = relocaliser.relocalise([])
    assert result.failure is not None and result.failure.reason is FailureReason.NO_VIEWS


def test_a_place_the_map_never_saw_gets_no_pose(
    relocaliser: FeatureRelocaliser, synthetic_db: KeyframeDatabase
) -> None:
    before = memory_digest(synthetic_db)
    rng = np.random.default_rng(1)
    elsewhere = rendered(query_poses(1)[0]).with_pose(None)
    elsewhere.rgb = rng.integers(0, 256, elsewhere.rgb.shape, dtype=np.uint8)
    elsewhere.depth = np.full_like(elsewhere.depth, 1.0)  # a wall where the room has none
    result = relocaliser.relocalise([elsewhere])
    assert result.failure is not None and result.failure.reason is FailureReason.TOO_FEW_MATCHES
    # even with a prior to start ICP from, the geometry must convince: it does not
    result = relocaliser.relocalise([elsewhere], prior=synthetic_db.pose(2))
    assert not result.ok and result.base_pose is None
    assert result.failure is not None and result.failure.reason in (
        FailureReason.ICP_FITNESS_LOW,
        FailureReason.ICP_NOT_CONVERGED,
        FailureReason.DEGENERATE,  # a flat wall: ICP slides along it, nothing to check
    )
    assert memory_digest(synthetic_db) == before


def test_coverage_choice_prefers_keyframes_that_see_the_view(
    synthetic_db: KeyframeDatabase, reloc_cfg: RelocConfig
) -> None:
    cfg = replace(reloc_cfg, icp_keyframe_choice="coverage", icp_keyframes=2)
    reloc = FeatureRelocaliser(synthetic_db, cfg)
    truth = query_poses(1)[0]  # halfway between keyframes 0 and 1 of a 12-keyframe orbit
    view = rendered(truth).with_pose(None)
    # keyframe 6 looks from the opposite side of the orbit: it covers less of the view than
    # the two neighbours, so those are the two chosen although 6 is offered first
    chosen = reloc.covering_keyframes([6, 0, 1], [view], truth)
    assert sorted(chosen) == [0, 1]
    assert_located(reloc.relocalise([view]), truth)


def test_without_feature_matches_a_close_prior_is_refined_on_covering_keyframes(
    relocaliser: FeatureRelocaliser, monkeypatch: pytest.MonkeyPatch
) -> None:
    truth = query_poses(1)[0]  # between keyframes 0 and 1 of the orbit
    view = rendered(truth).with_pose(None)
    view.rgb = np.full_like(view.rgb, 128)  # nothing for SIFT: PnP finds no pose
    # place recognition gets a blank image wrong: it ranks the far side of the orbit first
    sims = np.zeros(len(relocaliser.database))
    sims[[6, 7, 5]] = [3.0, 2.0, 1.0]
    monkeypatch.setattr(relocaliser, "similarities", lambda views, feats: sims)
    prior = truth.copy()
    prior[:3, 3] += [0.02, -0.015, 0.0]  # odometry a couple of centimetres off
    result = relocaliser.relocalise([view], prior=prior)
    assert result.ok, result.failure
    assert result.confidence is not None and result.confidence.inliers == 0
    # the ICP target is the keyframes that see the view under the prior, not the top ranked
    assert {"kf00", "kf01"} <= set(result.confidence.keyframes)
    assert result.confidence.fitness > 0.5
    assert result.base_pose is not None and pose_error(result.base_pose, truth)[0] < 0.01
