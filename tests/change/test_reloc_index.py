"""The relocalisation database grows with an update's views (stored vocabulary kept)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.observations import RELOC_EXTRA, relocaliser_for
from dovsg.change.reloc_index import extend_database
from dovsg.change.update import update_memory
from dovsg.config import Config
from dovsg.memory import Keyframe, load_memory, save_memory
from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase, RelocResult
from dovsg.slam.reloc.features import extract_sift, vlad
from dovsg.types import RGBDFrame

W, H = 128, 96


def _frames(indices: list[int], tag: str) -> list[RGBDFrame]:
    intr = fixtures.default_intrinsics(W, H)
    poses = fixtures.orbit_poses(12)
    out = []
    for k in indices:
        rgb, depth, _ = fixtures.render(poses[k], intr)
        out.append(RGBDFrame(rgb, depth, intr, poses[k], f"{tag}{k:03d}", k))
    return out


@pytest.fixture(scope="module")
def base() -> tuple[KeyframeDatabase, list[RGBDFrame]]:
    frames = _frames([0, 4, 8], "scan")
    return KeyframeDatabase.build(frames, Config().reloc), frames


@pytest.fixture(scope="module")
def extended(base) -> tuple[KeyframeDatabase, list[RGBDFrame]]:
    new = _frames([1, 7], "stop")
    return extend_database(base[0], new, Config().reloc, ["v2-a", "v2-b"]), new


def test_extend_appends_new_keyframes_with_the_stored_vocabulary(base, extended) -> None:
    db, _ = base
    out, new = extended
    cfg = Config().reloc
    fresh = KeyframeDatabase.build(new, cfg)
    assert len(db) == 3 and len(out) == 5
    assert out.ids == [*db.ids, "v2-a", "v2-b"]
    np.testing.assert_array_equal(out.vocabulary, db.vocabulary)
    np.testing.assert_allclose(out.poses[3:], np.stack([f.pose for f in new]))
    for k in range(3):  # the stored keyframes are untouched
        for a, b in zip(out.keypoints(k), db.keypoints(k), strict=True):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(out.cloud([k], 0).xyz, db.cloud([k], 0).xyz)
    for j in range(2):  # the new ones hold what a fresh build computes for them
        for a, b in zip(out.keypoints(3 + j), fresh.keypoints(j), strict=True):
            np.testing.assert_array_equal(a, b)
        for s in range(len(cfg.icp_voxel_sizes_m)):
            np.testing.assert_array_equal(out.cloud([3 + j], s).xyz, fresh.cloud([j], s).xyz)
        want = vlad(extract_sift(new[j].rgb, cfg).desc, db.vocabulary)
        np.testing.assert_allclose(out.vlad_descriptors[3 + j], want, atol=1e-6)
    # round trip through the store's array contract
    again = KeyframeDatabase.from_arrays(*out.to_arrays())
    assert again.ids == out.ids


def test_new_view_is_retrieved_first_after_extension(extended) -> None:
    out, new = extended
    cfg = Config().reloc
    for j, view in enumerate(new):
        feats = [extract_sift(view.rgb, cfg)]
        assert FeatureRelocaliser(out, cfg).candidates([view.with_pose(None)], feats, None)[0] == (
            3 + j
        )


def test_views_without_depth_are_skipped(base) -> None:
    db, _ = base
    empty = base[1][0]
    empty = RGBDFrame(empty.rgb, np.zeros_like(empty.depth), empty.intrinsics, empty.pose, "e", 0)
    assert extend_database(db, [empty], Config().reloc, ["x"]) is db


class _Reloc:
    """True poses, and a real database the update must extend."""

    def __init__(self, db: KeyframeDatabase, poses: list) -> None:
        self.database, self.poses = db, poses

    def relocalise(self, views, prior=None) -> RelocResult:
        return RelocResult(np.eye(4), tuple(self.poses[: len(views)]))


def test_update_stores_the_extended_index(tmp_path: Path, base, monkeypatch) -> None:
    from tests.change.test_update import VIEW_POSES, _cfg, _observation

    db, frames = base
    cfg = _cfg()
    from dovsg.graph import build_graph
    from dovsg.mapping.objects import ObjectMap

    mem = tmp_path / "mem"
    objects = ObjectMap()
    save_memory(
        mem,
        objects,
        build_graph(objects, cfg, version=1),
        keyframes=[Keyframe.from_frame(f) for f in frames],
        extras={RELOC_EXTRA: db.to_arrays()},
    )
    obs = _observation(tmp_path, monkeypatch, fixtures.SOLIDS)
    res = update_memory(mem, obs, cfg, relocaliser=_Reloc(db, VIEW_POSES))
    assert len(res.relocaliser.database) == len(db) + 3  # a long-lived caller's next one
    snap = load_memory(mem)
    # the base index is shared with version 1; version 2 adds only its part
    np.testing.assert_array_equal(snap.extras[RELOC_EXTRA][0]["poses"], db.poses)
    part = KeyframeDatabase.from_arrays(*snap.extras[f"{RELOC_EXTRA}.2"])
    assert part.ids == [k.id for k in snap.keyframes[len(frames) :]]
    stored = relocaliser_for(snap, cfg).database
    assert len(stored) == len(db) + 3
    assert stored.ids[len(db) :] == part.ids
    np.testing.assert_allclose(stored.poses[len(db) :], np.stack(VIEW_POSES))


def test_joined_database_equals_its_materialised_arrays(base, extended) -> None:
    """A joined index (segments) answers as the flat index its arrays describe, also joined
    again (a memory after several updates)."""
    out, _ = extended
    more = extend_database(out, _frames([5], "late"), Config().reloc, ["v3-a"])
    assert len(more) == 6 and more.ids[-1] == "v3-a"
    flat = KeyframeDatabase.from_arrays(*more.to_arrays())
    np.testing.assert_array_equal(flat.vlad_descriptors, more.vlad_descriptors)
    np.testing.assert_array_equal(flat.poses, more.poses)
    for k in range(len(more)):
        for a, b in zip(flat.keypoints(k), more.keypoints(k), strict=True):
            np.testing.assert_array_equal(a, b)
    kfs = [5, 0, 3]
    for s in range(len(Config().reloc.icp_voxel_sizes_m)):
        a, b = flat.cloud(kfs, s), more.cloud(kfs, s)
        np.testing.assert_array_equal(a.xyz, b.xyz)
        np.testing.assert_array_equal(a.normals, b.normals)
    # the same arrays, but one offset table per segment
    assert more.nbytes() == pytest.approx(flat.nbytes(), rel=1e-3)
    with pytest.raises(IndexError):
        more.keypoints(6)
    # the stored base's arrays are not copied into the joined index
    assert np.shares_memory(more.keypoints(0)[2], base[0].keypoints(0)[2])
    assert not np.shares_memory(flat.keypoints(0)[2], base[0].keypoints(0)[2])
