from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import MappingConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.fusion import (
    filter_objects,
    fuse,
    merge_similar,
    new_object,
    pair_score,
    resolve_ownership,
    top_label,
)
from dovsg.mapping.lifting import LiftedDetection
from dovsg.mapping.objects import MapObject, ObjectMap


def _cube(lo: tuple[float, float, float], n: int = 6, size: float = 0.01) -> VoxelSet:
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return VoxelSet.from_points(np.asarray(lo) + (g + 0.5) * size, size=size)


def _unit(v: list[float]) -> np.ndarray:
    a = np.asarray(v, np.float32)
    return a / np.linalg.norm(a)


def test_fuse_weights_features_by_detection_count() -> None:
    a, b = _unit([1, 0]), _unit([0, 1])
    obj = new_object("o0", LiftedDetection.of(_cube((0, 0, 0)), "mug", 0.9, a, a))
    obj.n_detections = 3
    fuse(obj, LiftedDetection.of(_cube((0.03, 0, 0)), "cup", 0.5, b, b))
    expected = _unit([3, 1])
    assert np.allclose(obj.visual_feature, expected, atol=1e-6)
    assert np.allclose(obj.text_feature, expected, atol=1e-6)
    assert obj.n_detections == 4
    assert obj.label == "mug" and obj.label_votes == pytest.approx({"mug": 0.9, "cup": 0.5})
    # union: 6^3 + the 3 new x-slabs
    assert len(obj.voxels) == 6 * 6 * 9
    assert obj.voxels.counts.max() == 2


def test_top_label_ties_are_deterministic() -> None:
    assert top_label({"b": 1.0, "a": 1.0}, "x") == "a"
    assert top_label({}, "x") == "x"


def _map(*objs: MapObject) -> ObjectMap:
    m = ObjectMap()
    for o in objs:
        m.add(o)
    return m


def test_merge_loop_continues_past_a_failing_pair() -> None:
    cfg = MappingConfig()
    f, g = _unit([1, 0, 0]), _unit([0, 1, 0])
    # A, B identical (merge); B-C touch but differ (fail); C, D identical (merge)
    a = MapObject("o0", "mug", _cube((0, 0, 0)), f, f, 5)
    b = MapObject("o1", "mug", _cube((0, 0, 0)), f, f, 2)
    c = MapObject("o2", "box", _cube((0.06, 0, 0)), g, g, 4)
    d = MapObject("o3", "box", _cube((0.06, 0, 0)), g, g, 1)
    assert pair_score(b, c, cfg) < cfg.merge_threshold
    m = _map(a, b, c, d)
    assert merge_similar(m, cfg) == 2
    assert sorted(m.ids()) == ["o0", "o2"]
    assert m["o0"].n_detections == 7 and m["o2"].n_detections == 5


def test_merge_runs_until_nothing_changes() -> None:
    cfg = MappingConfig()
    f = _unit([1, 0])
    # a chain: each neighbour pair overlaps fully in one direction
    objs = [MapObject(f"o{i}", "shelf", _cube((0, 0, 0), n=6), f, f, 3) for i in range(5)]
    m = _map(*objs)
    assert merge_similar(m, cfg) == 4
    assert len(m) == 1 and m.ids()[0] in {o.id for o in objs}
    assert merge_similar(m, cfg) == 0


def test_parts_do_not_merge_with_their_parent() -> None:
    cfg = MappingConfig()
    f = _unit([1, 0])
    m = _map(
        MapObject("o0", "cabinet", _cube((0, 0, 0), n=10), f, f, 9),
        MapObject("o1", "handle", _cube((0.02, 0.02, 0.1), n=2), f, f, 4, is_part=True),
    )
    assert merge_similar(m, cfg) == 0
    assert len(m) == 2


def test_each_voxel_goes_to_the_object_that_saw_it_most() -> None:
    shared = _cube((0, 0, 0), n=4)
    seen_twice = VoxelSet.from_keys(shared.keys, counts=np.full(len(shared), 2), size=0.01)
    table = MapObject("o0", "table", seen_twice.union(_cube((0.04, 0, 0), n=4)), n_detections=2)
    mug = MapObject("o1", "mug", shared.union(_cube((0, 0.04, 0), n=4)), n_detections=9)
    m = _map(table, mug)
    assert resolve_ownership(m) == len(shared)
    assert len(m["o0"].voxels) == 128 and len(m["o1"].voxels) == 64
    assert not m["o1"].voxels.contains_keys(shared.keys).any()
    assert resolve_ownership(m) == 0


def test_ownership_ties_go_to_more_detections_and_include_parts() -> None:
    shared = _cube((0, 0, 0), n=2)
    drawer = MapObject(
        "o0", "drawer", shared.union(_cube((0.02, 0, 0), n=2)), n_detections=3, is_part=True
    )
    handle = MapObject("o1", "handle", shared, n_detections=5, is_part=True)
    m = _map(drawer, handle)
    assert resolve_ownership(m) == len(shared)
    assert len(m["o1"].voxels) == 8 and len(m["o0"].voxels) == 8


def test_filter_objects() -> None:
    m = _map(
        MapObject("o0", "a", _cube((0, 0, 0), n=3), n_detections=3),
        MapObject("o1", "b", _cube((0, 0, 0), n=2), n_detections=5),
        MapObject("o2", "c", _cube((0, 0, 0), n=3), n_detections=2),
    )
    assert filter_objects(m, 10, 3) == ["o1", "o2"]
    assert m.ids() == ["o0"]


def _slab(lo: tuple[float, float, float], shape: tuple[int, int, int]) -> VoxelSet:
    g = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3)
    return VoxelSet.from_points(np.asarray(lo) + (g + 0.5) * 0.01, size=0.01)


def test_a_piece_inside_the_whole_box_merges_with_containment() -> None:
    f = _unit([1, 0])
    # a bed top and one of its sides seen apart: they share no voxel, but the side's box lies
    # inside the box of the bed (top + the other side)
    top = _slab((0, 0, 0.4), (100, 60, 1)).union(_slab((0, 0, 0), (100, 1, 40)))
    side = _slab((0, 0.59, 0), (100, 1, 39))
    whole = MapObject("o0", "bed", top, f, f, 9)
    piece = MapObject("o1", "bed", side, f, f, 3)
    keys = MapObject("o2", "keys", _slab((0.2, 0.2, 0.41), (6, 3, 1)), f, _unit([0, 1]), 3)
    paper = MappingConfig(merge_containment=0.0)
    ours = MappingConfig(merge_containment=0.9)
    assert pair_score(whole, piece, paper) < paper.merge_threshold
    assert pair_score(whole, piece, ours) > ours.merge_threshold
    # different labels stay apart however contained (the label gate)
    assert pair_score(whole, keys, ours) == -np.inf
    m = _map(whole, piece, keys)
    assert merge_similar(m, ours) == 1 and sorted(m.ids()) == ["o0", "o2"]
    assert len(m["o0"].voxels) == len(top) + len(side)


def test_ownership_tie_rules_differ_when_the_smaller_object_has_fewer_detections() -> None:
    # a bottle in front of a shelf, each voxel seen once by both: the shelf has more
    # detections, the bottle is smaller
    bottle_vox = _cube((0, 0, 0), n=3)
    for ties, winner in (("detections", "o0"), ("smaller", "o1")):
        shelf = MapObject("o0", "shelf", bottle_vox.union(_cube((0.03, 0, 0), n=6)), n_detections=6)
        bottle = MapObject("o1", "bottle", bottle_vox, n_detections=2)
        m = _map(shelf, bottle)
        assert resolve_ownership(m, ties) == len(bottle_vox)
        assert m[winner].voxels.contains_keys(bottle_vox.keys).all()
    with pytest.raises(ValueError):
        resolve_ownership(_map(), "largest")


def test_add_view_equals_the_voxel_union() -> None:
    from dovsg.mapping.fusion import add_view

    rng = np.random.default_rng(9)
    obj = VoxelSet.from_points(rng.uniform(0, 0.3, (3000, 3)), rng.uniform(0, 1, (3000, 3)))
    view = VoxelSet.from_points(rng.uniform(0.2, 0.4, (2000, 3)), rng.uniform(0, 1, (2000, 3)))
    for a, b in ((obj, view), (obj, obj), (VoxelSet.empty(0.01), view), (obj, obj.select([0]))):
        got, want = add_view(a, b), a.union(b)
        assert np.array_equal(got.keys, want.keys)
        assert np.array_equal(got.counts, want.counts)
        assert np.allclose(got.colours, want.colours, atol=1e-5)
        assert not got.keys.flags.writeable


def test_a_mapped_spoon_is_not_merged_into_the_table_it_lies_on() -> None:
    f = _unit([1, 0])
    c = 2.0 * 0.75 - 1.0  # label similarity 0.75: above the plain gate (0.7)
    table = MapObject("o0", "table", _slab((0, 0, 0), (40, 40, 2)), f, f, 20)
    spoon = MapObject(
        "o1", "spoon", _slab((0.1, 0.1, 0.02), (10, 2, 1)), f, _unit([c, (1 - c * c) ** 0.5]), 4
    )
    cfg = MappingConfig()
    assert pair_score(table, spoon, cfg) == -np.inf
    m = _map(table, spoon)
    assert merge_similar(m, cfg) == 0 and sorted(m.ids()) == ["o0", "o1"]
    # the plain gate alone lets the table swallow it
    off = MappingConfig(small_beside_large_ratio=0.0)
    assert pair_score(table, spoon, off) > off.merge_threshold
