from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import MappingConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.association import (
    ObjectTable,
    bruteforce_geometric,
    combine,
    feature_similarity,
    greedy_assign,
    hash_geometric,
    labels_compatible,
    score_matrix,
)
from dovsg.mapping.lifting import LiftedDetection, voxel_extent
from dovsg.mapping.objects import MapObject


def _cube(lo: tuple[float, float, float], n: int = 6, size: float = 0.01) -> VoxelSet:
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return VoxelSet.from_points(np.asarray(lo) + (g + 0.5) * size, size=size)


def _unit(v: list[float]) -> np.ndarray:
    a = np.asarray(v, np.float32)
    return a / np.linalg.norm(a)


def _obj(
    oid: str, vs: VoxelSet, vis: np.ndarray | None, text: np.ndarray | None, part: bool = False
) -> MapObject:
    return MapObject(oid, "thing", vs, vis, text, n_detections=3, is_part=part)


def _table(objs: list[MapObject]) -> ObjectTable:
    return ObjectTable.build(objs, [voxel_extent(o.voxels) for o in objs])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hash_and_kdtree_geometric_scores_agree(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a = VoxelSet.from_points(rng.uniform(0, 0.2, (400, 3)), size=0.01)
    b = VoxelSet.from_points(rng.uniform(0.1, 0.3, (400, 3)), size=0.01)
    for r in (1, 2):
        h = hash_geometric(a, b, r)
        k = bruteforce_geometric(a, b, r)
        assert h == pytest.approx(k)
    assert 0 < hash_geometric(a, b, 1) < 1
    assert hash_geometric(a, a, 1) == 1.0
    assert hash_geometric(VoxelSet.empty(0.01), a, 1) == 0.0


def test_feature_similarity_and_renormalised_weights() -> None:
    cfg = MappingConfig()
    x, y = _unit([1, 0]), _unit([-1, 0])
    assert feature_similarity(x, x) == pytest.approx(1.0)
    assert feature_similarity(x, y) == pytest.approx(0.0)
    assert feature_similarity(x, None) is None
    assert feature_similarity(x, _unit([1, 0, 0])) is None
    assert combine(1.0, 1.0, 1.0, cfg) == pytest.approx(1.0)
    assert combine(1.0, 0.5, 0.0, cfg) == pytest.approx(0.5 + 0.2)
    # no features: the geometric term alone decides
    assert combine(0.8, None, None, cfg) == pytest.approx(0.8)
    assert combine(1.0, 0.0, None, cfg) == pytest.approx(0.5 / 0.9)


def test_score_matrix_candidates_and_parts() -> None:
    cfg = MappingConfig()
    v, t = _unit([1, 0, 0]), _unit([0, 1, 0])
    near = _obj("o0", _cube((0, 0, 0)), v, t)
    far = _obj("o1", _cube((1, 1, 1)), v, t)
    part = _obj("o2", _cube((0, 0, 0)), v, t, part=True)
    table = _table([near, far, part])
    det = LiftedDetection.of(_cube((0.01, 0, 0)), "thing", 0.9, v, t)
    for method in ("hash", "kdtree"):
        s = score_matrix([det], table, cfg, method)
        assert s.shape == (1, 3)
        assert s[0, 0] == pytest.approx(1.0)  # every detection voxel touches o0
        assert s[0, 2] == -np.inf  # a non-part never joins a part
    assert score_matrix([det], table, cfg, "hash")[0, 1] == -np.inf  # boxes apart
    assert score_matrix([det], table, cfg, "kdtree")[0, 1] == pytest.approx(0.5)  # geo 0
    with pytest.raises(ValueError, match="unknown association"):
        score_matrix([det], table, cfg, "faiss")


def test_greedy_assign() -> None:
    s = np.array([[0.9, 0.8], [0.7, 0.74], [-np.inf, 0.76]])
    assert greedy_assign(s, 0.75).tolist() == [0, -1, 1]
    assert greedy_assign(np.zeros((2, 0)), 0.75).tolist() == [-1, -1]


def test_text_gate_keeps_small_objects_off_their_support() -> None:
    v = _unit([1, 0, 0])
    keys_text, table_text = _unit([1, 0, 0]), _unit([0, 1, 0])
    table = _obj("o0", _cube((0, 0, 0), n=10), v, table_text)
    keys = LiftedDetection.of(_cube((0.02, 0.02, 0.09), n=2), "keys", 0.9, v, keys_text)
    gated = score_matrix([keys], _table([table]), MappingConfig(), "hash")
    assert gated[0, 0] == -np.inf  # labels too different: the keys start their own object
    open_cfg = MappingConfig(min_text_similarity=0.0, small_beside_large_ratio=0.0)
    s = score_matrix([keys], _table([table]), open_cfg, "hash")[0, 0]
    assert s == pytest.approx(0.5 * 1.0 + 0.4 * 1.0 + 0.1 * 0.5)  # the paper's rule joins them


def test_box_prefilter_does_not_change_the_geometric_score() -> None:
    from dovsg.mapping.association import hash_geometric

    rng = np.random.default_rng(5)
    for _ in range(20):
        det = VoxelSet.from_points(rng.uniform(0, 0.3, size=(400, 3)), size=0.01)
        obj = VoxelSet.from_points(rng.uniform(0.2, 0.4, size=(300, 3)), size=0.01)
        plain = hash_geometric(det, obj, 1)
        fast = hash_geometric(det, obj, 1, det.centres(), voxel_extent(obj))
        assert fast == pytest.approx(plain, abs=1e-12)
    far = VoxelSet.from_points(np.full((5, 3), 2.0), size=0.01)
    assert hash_geometric(det, far, 1, det.centres(), voxel_extent(far)) == 0.0


def test_any_neighbour_equals_the_neighbour_counts() -> None:
    from dovsg.mapping.association import any_neighbour

    rng = np.random.default_rng(7)
    a = VoxelSet.from_points(rng.uniform(0, 0.3, (2000, 3)), size=0.01)
    b = VoxelSet.from_points(rng.uniform(0.2, 0.5, (2000, 3)), size=0.01)
    for r in (1, 2):
        assert np.array_equal(any_neighbour(a.keys, b.keys, r), a.has_neighbour(b, r))
    assert not any_neighbour(a.keys, np.zeros(0, np.int64), 1).any()


def test_sampled_geometric_score_is_close_to_the_full_one() -> None:
    from dovsg.mapping.association import geometry_sample

    rng = np.random.default_rng(8)
    det = VoxelSet.from_points(rng.uniform(0, 0.6, (40000, 3)), size=0.01)
    obj = VoxelSet.from_points(rng.uniform(0.3, 0.9, (40000, 3)), size=0.01)
    probe = geometry_sample(det, 2048)
    assert len(probe) == 2048 and np.isin(probe.keys, det.keys).all()
    assert geometry_sample(det, 0) is det and geometry_sample(probe, 4096) is probe
    full = hash_geometric(det, obj, 1)
    box = voxel_extent(obj)
    sampled = hash_geometric(probe, obj, 1, probe.centres(), box)
    assert 0.05 < full < 0.95
    assert abs(sampled - full) < 0.03


def _text_pair(similarity: float) -> tuple[np.ndarray, np.ndarray]:
    """Two unit label features whose (cos + 1) / 2 is ``similarity``."""
    c = 2.0 * similarity - 1.0
    return _unit([1, 0]), _unit([c, float(np.sqrt(1.0 - c * c))])


def test_small_beside_large_needs_closer_labels() -> None:
    cfg = MappingConfig()
    assert labels_compatible(None, 10, 10_000, cfg)  # no text feature: no gate
    assert labels_compatible(0.75, 900, 1000, cfg)  # alike in size: the plain 0.7 gate
    assert not labels_compatible(0.69, 900, 1000, cfg)
    assert not labels_compatible(0.75, 100, 1000, cfg)  # a spoon beside its table
    assert not labels_compatible(0.75, 1000, 100, cfg)  # whichever side is the small one
    assert labels_compatible(0.84, 100, 1000, cfg)  # table / dining table
    assert labels_compatible(0.75, 100, 1000, MappingConfig(small_beside_large_ratio=0.0))


def test_a_spoon_detection_on_a_table_does_not_join_the_table() -> None:
    v = _unit([1, 0])
    table_text, spoon_text = _text_pair(0.75)  # above the plain gate, as MiniLM's pairs are
    table = _obj("o0", _cube((0, 0, 0), n=10), v, table_text)
    spoon = LiftedDetection.of(_cube((0.02, 0.02, 0.09), n=2), "spoon", 0.9, v, spoon_text)
    view = LiftedDetection.of(_cube((0, 0, 0), n=4), "dining table", 0.9, v, _text_pair(0.84)[1])
    scores = score_matrix([spoon, view], _table([table]), MappingConfig(), "hash")
    assert scores[0, 0] == -np.inf  # the spoon starts its own object
    assert scores[1, 0] > MappingConfig().sim_threshold  # a partial view under a synonym joins
    off = MappingConfig(small_beside_large_ratio=0.0)
    assert score_matrix([spoon], _table([table]), off, "hash")[0, 0] > off.sim_threshold
