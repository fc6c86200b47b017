"""Minor moves: a new copy overlapping the stored object is that object moved, not a duplicate
to fold back, when the views saw the stored one leave."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dovsg import fixtures
from dovsg.change.minor_moves import moved_copies
from dovsg.change.removal import RemovalOutcome
from dovsg.change.update_rules import join_partly_moved
from dovsg.config import Config
from dovsg.geometry.camera import backproject
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import RGBDFrame
from tests.change.test_update import _ids, _update, initial  # noqa: F401

W, H = 128, 96


def _shift(x: float) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = x
    return t


def _view_of_the_box() -> tuple[RGBDFrame, VoxelSet]:
    """One fixture view and the box's voxels as that view saw them (its colours)."""
    intr = fixtures.default_intrinsics(W, H)
    pose = fixtures.orbit_poses(12)[0]
    rgb, depth, inst = fixtures.render(pose, intr)
    frame = RGBDFrame(rgb, depth, intr, pose, "v0", 0)
    pts, flat = backproject(depth, intr, mask=inst == 4, pose=pose)
    return frame, VoxelSet.from_points(pts, rgb.reshape(-1, 3)[flat], size=0.01)


def _pair(redetected: bool = False, removed: int = 28) -> tuple[ObjectMap, ObjectMap, str]:
    """(the stored map, the map after fusion, the new copy's id): a stored box and a new copy of
    it 5 cm over, touching it; the stored one lost ``removed`` voxels to seeing through."""
    _, vox = _view_of_the_box()
    old = ObjectMap()
    old.add(MapObject("o1", "box", vox, n_detections=9))
    new_map = ObjectMap()
    new_map.add(MapObject("o1", "box", vox, n_detections=10 if redetected else 9))
    new_map.add(MapObject("o7", "box", vox.transformed(_shift(0.05)), n_detections=2))
    return old, new_map, "o7"


def _removal(old: ObjectMap, removed: int) -> RemovalOutcome:
    return RemovalOutcome(old, {"o1": removed}, {"o1": len(old["o1"].voxels)})


def test_a_copy_beside_a_stored_object_seen_leaving_is_that_object_moved() -> None:
    old, new_map, cid = _pair()
    got = moved_copies(new_map, [cid], old, _removal(old, 28), [], Config())
    assert got == {"o7": "o1"}
    assert "o1" not in new_map and "o7" in new_map  # the stale copy left


def test_a_stored_object_the_views_measure_in_place_stays() -> None:
    view, _ = _view_of_the_box()  # sees the box where the memory holds it
    old, new_map, cid = _pair()
    assert moved_copies(new_map, [cid], old, _removal(old, 28), [view], Config()) == {}
    assert "o1" in new_map


@pytest.mark.parametrize(("redetected", "removed"), [(True, 28), (False, 3)])
def test_no_move_without_the_views_evidence(redetected: bool, removed: int) -> None:
    # re-detected now (a detection joined it where it is), or a few voxels lost to noise
    old, new_map, cid = _pair(redetected)
    assert moved_copies(new_map, [cid], old, _removal(old, removed), [], Config()) == {}


def test_a_mask_fragment_beside_it_is_not_its_copy() -> None:
    old, new_map, cid = _pair()
    piece = new_map[cid].voxels
    keep = np.zeros(len(piece), dtype=bool)
    keep[: max(1, int(0.1 * len(old["o1"].voxels)))] = True  # 10 % of the stored voxels
    new_map[cid].voxels = piece.select(keep)
    cfg = Config()
    assert moved_copies(new_map, [cid], old, _removal(old, 28), [], cfg) == {}
    assert "o1" in new_map
    loose = replace(cfg, change=replace(cfg.change, moved_copy_min_share=0.0))
    assert moved_copies(new_map, [cid], old, _removal(old, 28), [], loose) == {cid: "o1"}


def test_another_kind_beside_it_is_not_its_copy() -> None:
    old, new_map, cid = _pair()
    new_map[cid].label = "lamp"
    assert moved_copies(new_map, [cid], old, _removal(old, 28), [], Config()) == {}


def test_objects_kept_apart_take_no_piece() -> None:
    old, new_map, cid = _pair()
    removal = _removal(old, 300)
    assert join_partly_moved(new_map, old, [cid], removal, Config(), {"o1"}) == {}
    assert join_partly_moved(new_map, old, [cid], removal, Config()) == {"o7": "o1"}


def test_a_box_moved_7_cm_is_reported_moved_with_its_id(
    monkeypatch: pytest.MonkeyPatch,
    initial,  # noqa: F811
) -> None:
    # the views see through 23 % of the old box and re-detect it only as a new copy beside
    # it: before, the copy was folded back into the stale box and nothing was reported
    table, box, cabinet = fixtures.SOLIDS
    lo, hi = np.subtract(box.lo, (0.07, 0, 0)), np.subtract(box.hi, (0.07, 0, 0))
    moved = fixtures.Box("box", 4, tuple(lo), tuple(hi), box.colour)
    upd = _update(monkeypatch, initial, (table, moved, cabinet))
    ids = _ids(initial[0])
    assert [(c.object, c.kind) for c in upd.changes] == [(ids["box"], "moved")]
    # the box keeps the new copy's voxels (inside the moved box), not the stale ones
    pts = upd.objects[ids["box"]].voxels.centres()
    inside = np.all((pts >= np.subtract(lo, 0.02)) & (pts <= np.add(hi, 0.02)), axis=1)
    assert inside.mean() > 0.95


def _nudged(shifts: list[tuple[float, float, float]]) -> tuple[ObjectMap, ObjectMap, dict]:
    """Stored small objects and their new copies shifted by ``shifts``, re-identified."""
    from tests.change.test_update_rules import _box

    old, new_map, renames = ObjectMap(), ObjectMap(), {}
    for k, s in enumerate(shifts):
        vox = _box((0.3 * k, 0, 0.7), (0.3 * k + 0.1, 0.1, 0.8))
        old.add(MapObject(f"o{k}", "vase", vox, n_detections=5))
        t = np.eye(4)
        t[:3, 3] = s
        new_map.add(MapObject(f"o{k + 10}", "vase", vox.transformed(t), n_detections=4))
        renames[f"o{k + 10}"] = f"o{k}"
    return old, new_map, renames


def test_copies_shifted_by_one_translation_are_a_pose_error() -> None:
    from dovsg.change.minor_moves import undo_coherent_nudges

    old, new_map, renames = _nudged([(0.02, 0.05, 0), (0.03, 0.06, 0), (0.01, 0.05, 0.01)])
    got = undo_coherent_nudges(new_map, renames, {"o0", "o1", "o2"}, old, Config())
    assert sorted(got) == ["o0", "o1", "o2"] and renames == {}
    assert sorted(new_map.ids()) == ["o0", "o1", "o2"]
    assert new_map["o1"].voxels is old["o1"].voxels  # as stored
    # opposite shifts are two moves; one nudge alone is a move; other renames are not judged
    for shifts, cands in (
        ([(0.05, 0, 0), (-0.05, 0, 0)], {"o0", "o1"}),
        ([(0.05, 0, 0)], {"o0"}),
        ([(0.02, 0.05, 0), (0.03, 0.06, 0)], {"o0"}),
    ):
        old, new_map, renames = _nudged(shifts)
        assert undo_coherent_nudges(new_map, renames, cands, old, Config()) == []
        assert len(renames) == len(shifts)
