from __future__ import annotations

import json

import numpy as np
import pytest

from dovsg.config import RelocConfig
from dovsg.slam.reloc import KeyframeDatabase, KeyframeDatabaseError
from dovsg.slam.reloc.features import ratio_matches, root_sift, vlad

from .conftest import N_KEYFRAMES, rendered


def test_database_holds_every_keyframe(synthetic_db: KeyframeDatabase) -> None:
    db = synthetic_db
    assert len(db) == N_KEYFRAMES
    assert db.ids[0] == "kf00"
    assert db.poses.shape == (N_KEYFRAMES, 4, 4)
    assert db.vlad_descriptors.shape == (N_KEYFRAMES, db.vocabulary.size)
    np.testing.assert_allclose(np.linalg.norm(db.vlad_descriptors, axis=1), 1.0, atol=1e-5)
    for k in range(len(db)):
        uv, desc, xyz = db.keypoints(k)
        assert len(uv) == len(desc) == len(xyz) > 50
        np.testing.assert_allclose(np.linalg.norm(desc, axis=1), 1.0, atol=1e-5)
    # keyframe points lie on the room's surfaces: inside the 4 x 3 x 2.5 m box
    xyz = db.keypoints(0)[2]
    assert np.all(xyz > -0.01) and np.all(xyz < [4.01, 3.01, 2.51])
    # coarser ICP scales hold fewer points, all with unit normals
    sizes = [len(db.cloud([0], s).xyz) for s in range(3)]
    assert sizes[0] < sizes[1] < sizes[2]
    np.testing.assert_allclose(np.linalg.norm(db.cloud([0, 1], 1).normals, axis=1), 1.0, atol=1e-4)


def test_to_arrays_round_trip_is_exact_and_json_able(synthetic_db: KeyframeDatabase) -> None:
    arrays, meta = synthetic_db.to_arrays()
    json.dumps(meta)  # plain metadata, no pickles
    assert all(isinstance(v, np.ndarray) and v.dtype != object for v in arrays.values())
    again = KeyframeDatabase.from_arrays(arrays, json.loads(json.dumps(meta)))
    arrays2, meta2 = again.to_arrays()
    assert meta2 == meta
    assert arrays2.keys() == arrays.keys()
    for key in arrays:
        assert arrays2[key].tobytes() == arrays[key].tobytes(), key


def test_arrays_are_read_only(synthetic_db: KeyframeDatabase) -> None:
    with pytest.raises(ValueError):
        synthetic_db.poses[0, 0, 0] = 5.0
    arrays, _ = synthetic_db.to_arrays()
    arrays["poses"][0, 0, 0] = 5.0  # a copy: the memory is unchanged
    assert synthetic_db.poses[0, 0, 0] != 5.0


def test_from_arrays_rejects_inconsistent_input(synthetic_db: KeyframeDatabase) -> None:
    arrays, meta = synthetic_db.to_arrays()
    broken = dict(arrays)
    del broken["kp_xyz"]
    with pytest.raises(KeyframeDatabaseError, match="kp_xyz"):
        KeyframeDatabase.from_arrays(broken, meta)
    with pytest.raises(KeyframeDatabaseError, match="keyframes"):
        KeyframeDatabase.from_arrays(arrays, {**meta, "ids": meta["ids"][:-1]})
    bad_offsets = dict(arrays, kp_offsets=arrays["kp_offsets"] + 1)
    with pytest.raises(KeyframeDatabaseError, match="offsets"):
        KeyframeDatabase.from_arrays(bad_offsets, meta)
    with pytest.raises(KeyframeDatabaseError, match="version"):
        KeyframeDatabase.from_arrays(arrays, {**meta, "version": 99})


def test_build_refuses_frames_without_pose_or_depth(synthetic_db: KeyframeDatabase) -> None:
    frame = rendered(synthetic_db.pose(0))
    with pytest.raises(KeyframeDatabaseError, match="no pose"):
        KeyframeDatabase.build([frame.with_pose(None)], RelocConfig())
    frame.depth = np.zeros_like(frame.depth)
    with pytest.raises(KeyframeDatabaseError, match="no valid depth"):
        KeyframeDatabase.build([frame], RelocConfig())
    with pytest.raises(KeyframeDatabaseError, match="no keyframes"):
        KeyframeDatabase.build([], RelocConfig())


def test_ratio_matches_find_the_true_pairs() -> None:
    rng = np.random.default_rng(0)
    train = root_sift(rng.random((200, 128)) ** 4)
    perm = rng.permutation(200)[:50]
    query = root_sift(train[perm] + 0.01 * rng.random((50, 128)))
    qi, ti = ratio_matches(query, train, 0.8)
    assert len(qi) == 50
    np.testing.assert_array_equal(ti, perm[qi])
    # a descriptor equidistant to two training ones fails the ratio test
    twins = np.stack([train[0], train[0]])
    qi, _ = ratio_matches(train[:1], twins, 0.8)
    assert len(qi) == 0


def test_vlad_ranks_the_same_place_first(synthetic_db: KeyframeDatabase) -> None:
    db = synthetic_db
    _, desc, _ = db.keypoints(3)
    sims = db.vlad_descriptors @ vlad(desc, db.vocabulary)
    assert int(np.argmax(sims)) == 3


def test_cloud_sizes_and_the_keyframes_in_a_box(synthetic_db: KeyframeDatabase) -> None:
    from dovsg.change.pose_check import keyframes_in_box

    db = synthetic_db
    for scale in range(len(db.voxel_sizes_m)):
        sizes = db.cloud_sizes(scale)
        assert sizes.tolist() == [len(db.cloud([k], scale).xyz) for k in range(len(db))]
    joined = KeyframeDatabase.joined(db, [db])  # two segments: sizes follow the cloud order
    assert joined.cloud_sizes(0).tolist() == 2 * db.cloud_sizes(0).tolist()

    class OneByOne:  # an index without cloud_sizes: keyframes tested one at a time
        voxel_sizes_m = db.voxel_sizes_m

        def __len__(self) -> int:
            return len(db)

        def cloud(self, keyframes, scale):  # type: ignore[no-untyped-def]
            return db.cloud(keyframes, scale)

    for lo, hi, need in (([0, 0, 0], [1.5, 1.5, 1.0], 20), ([1, 1, 0], [3, 2, 2.5], 200)):
        lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
        got = keyframes_in_box(db, 0, lo_a, hi_a, need)
        assert got == keyframes_in_box(OneByOne(), 0, lo_a, hi_a, need)
        assert got and got == sorted(got)
        assert keyframes_in_box(db, 0, lo_a, hi_a, 10**9) == []
    assert keyframes_in_box(db, 0, np.full(3, 10.0), np.full(3, 11.0), 1) == []
