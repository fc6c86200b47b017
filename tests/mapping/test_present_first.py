"""A memory update's clean-ups weigh the update's own views above the stored ones; a scan's
clean-ups are unchanged."""

from __future__ import annotations

import numpy as np

from dovsg.config import Config, MappingConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.fusion import merge_similar, pair_score, present_counts, resolve_ownership
from dovsg.mapping.mapper import Mapper
from dovsg.mapping.objects import MapObject, ObjectMap


def _cube(lo: tuple[float, float, float], n: int, count: int) -> VoxelSet:
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pts = np.asarray(lo) + (g + 0.5) * 0.01
    vox = VoxelSet.from_points(pts, size=0.01)
    return VoxelSet(vox.keys, vox.colours, np.full(len(vox), count, np.int64), vox.size)


def _slab(lo: tuple[float, float, float], n: tuple[int, int, int]) -> VoxelSet:
    axes = [np.arange(k) for k in n]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return VoxelSet.from_points(np.asarray(lo) + (g + 0.5) * 0.01, size=0.01)


def _unit(v: list[float]) -> np.ndarray:
    a = np.asarray(v, np.float32)
    return a / np.linalg.norm(a)


def _map(*objs: MapObject) -> ObjectMap:
    m = ObjectMap()
    for o in objs:
        m.add(o)
    return m


def _moved_phone() -> tuple[MapObject, MapObject]:
    """A stored phone seen by 9 scan views per voxel, and its new copy 3 cm over, seen by the
    stop's 2 views, overlapping half of the stored voxels."""
    f = _unit([1, 0])
    stored = MapObject("o0", "phone", _cube((0, 0, 0), 6, 9), f, f, 9)
    new = MapObject("o1", "phone", _cube((0.03, 0, 0), 6, 2), f, f, 2)
    return stored, new


def test_stored_counts_outvote_the_stop_without_present_first() -> None:
    stored, new = _moved_phone()
    m = _map(stored, new)
    shared = int(stored.voxels.contains_keys(new.voxels.keys).sum())
    assert resolve_ownership(m, "smaller") == shared
    assert len(m["o0"].voxels) == 216 and len(m["o1"].voxels) == 216 - shared


def test_the_present_views_own_what_they_saw_in_an_update() -> None:
    stored, new = _moved_phone()
    m = _map(stored, new)
    shared = int(stored.voxels.contains_keys(new.voxels.keys).sum())
    assert shared == 108
    assert resolve_ownership(m, "smaller", {"o0": stored.voxels}) == shared
    assert len(m["o1"].voxels) == 216  # the new copy keeps all it saw
    assert len(m["o0"].voxels) == 216 - shared


def test_a_stored_object_seen_again_keeps_its_voxels_on_a_present_tie() -> None:
    stored, new = _moved_phone()
    base = stored.voxels
    # the stop's 2 views also saw the stored phone where it is: equal present counts, the
    # stored ones break the tie
    seen = VoxelSet(base.keys, base.colours, base.counts + 2, base.size)
    m = _map(MapObject("o0", "phone", seen, n_detections=11), new)
    np.testing.assert_array_equal(present_counts(m["o0"], base), np.full(216, 2))
    resolve_ownership(m, "smaller", {"o0": base})
    assert len(m["o0"].voxels) == 216


def _bed_and_piece() -> tuple[MapObject, MapObject]:
    """Two pieces whose boxes contain one another but share few voxels (a bed's top + side and
    its other side; or a clock moved inside its old box)."""
    f = _unit([1, 0])
    top = _slab((0, 0, 0.4), (100, 60, 1)).union(_slab((0, 0, 0), (100, 1, 40)))
    side = _slab((0, 0.59, 0), (100, 1, 39))
    return MapObject("o0", "bed", top, f, f, 9), MapObject("o1", "bed", side, f, f, 3)


def test_containment_never_joins_a_stored_object_with_a_new_one() -> None:
    cfg = MappingConfig(merge_containment=0.9)
    whole, piece = _bed_and_piece()
    assert pair_score(whole, piece, cfg) > cfg.merge_threshold
    assert pair_score(whole, piece, cfg, containment=False) < cfg.merge_threshold
    # a scan: they merge (unchanged)
    m = _map(*_bed_and_piece())
    assert merge_similar(m, cfg) == 1
    # an update with the whole stored and the piece from the current views: apart
    m = _map(*_bed_and_piece())
    assert merge_similar(m, cfg, {"o0": whole.voxels}) == 0
    assert sorted(m.ids()) == ["o0", "o1"]
    # two objects of the current views (none stored) still merge by containment
    m = _map(*_bed_and_piece())
    assert merge_similar(m, cfg, {"o9": whole.voxels}) == 1


def test_merged_stored_counts_follow_the_kept_object() -> None:
    cfg = MappingConfig()
    f = _unit([1, 0])
    stored = MapObject("o0", "mug", _cube((0, 0, 0), 6, 3), f, f, 2)
    new = MapObject("o1", "mug", _cube((0, 0, 0), 6, 1), f, f, 4)
    counts = {"o0": stored.voxels}
    m = _map(stored, new)
    assert merge_similar(m, cfg, counts) == 1
    assert list(m.ids()) == ["o1"]  # more detections: the new one is kept
    assert list(counts) == ["o1"] and counts["o1"] is stored.voxels
    np.testing.assert_array_equal(present_counts(m["o1"], counts["o1"]), np.ones(216))


def _finalized(present_first: bool) -> ObjectMap:
    stored, new = _moved_phone()
    cfg = Config()
    mapper = Mapper(cfg, object_map=_map(stored), present_first=present_first)
    mapper.map.add(new)  # what integrate() makes of the stop's views
    out, _ = mapper.finalize(min_detections=1)
    return out


def test_the_mapper_weighs_the_present_only_when_told() -> None:
    scan, update = _finalized(False), _finalized(True)
    assert len(scan["o1"].voxels) < 150 and len(scan["o0"].voxels) == 216
    assert len(update["o1"].voxels) == 216 and len(update["o0"].voxels) < 150


def test_other_objects_claim_with_all_their_views() -> None:
    # a remote found now on a stored bed: its mask bled onto 27 of the bed's voxels, seen by
    # the scan's 9 views and the stop's 2; no other bed or remote is there, so the scan's rule
    f = _unit([1, 0])
    bed = MapObject("o0", "bed", _cube((0, 0, 0), 10, 9), f, f, 9)
    remote = MapObject("o1", "remote", _cube((0.07, 0.07, 0.07), 6, 2), f, f, 2)
    m = _map(bed, remote)
    resolve_ownership(m, "smaller", {"o0": bed.voxels})
    assert len(m["o0"].voxels) == 1000 and len(m["o1"].voxels) == 216 - 27


def test_furniture_keeps_containment_in_an_update() -> None:
    cfg = MappingConfig(merge_containment=0.9)
    whole, _ = _bed_and_piece()  # a 1 m bed: it does not wander, its unseen side joins it
    m = _map(*_bed_and_piece())
    assert merge_similar(m, cfg, {"o0": whole.voxels}, movable_extent_m=0.6) == 1
    m = _map(*_bed_and_piece())
    assert merge_similar(m, cfg, {"o0": whole.voxels}, movable_extent_m=1.5) == 0
