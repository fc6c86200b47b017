"""Update rules: label kinds, objects measured in place, partly moved objects."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dovsg.change.removal import RemovalOutcome
from dovsg.change.update_rules import (
    join_partly_moved,
    merge_new_duplicates,
    observed_in_place_shares,
    same_label_kind,
)
from dovsg.config import Config
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import Intrinsics, RGBDFrame
from tests.change.test_update_rules import _box, _obj


def _feat(*v: float) -> np.ndarray:
    return np.asarray(v, dtype=np.float32)


def test_label_kinds_by_text_feature() -> None:
    cfg = Config().change
    a = MapObject("o1", "orange", _box((0, 0, 0), (0.05, 0.05, 0.05)), text_feature=_feat(1, 0.1))
    b = MapObject("o2", "tangerine", a.voxels, text_feature=_feat(1, 0.12))
    c = MapObject("o3", "bowl", a.voxels, text_feature=_feat(0, 1))
    assert same_label_kind(a, b, cfg) and not same_label_kind(a, c, cfg)
    assert same_label_kind(c, MapObject("o4", "bowl", a.voxels), cfg)  # same name, no features


def test_objects_measured_in_place() -> None:
    intr = Intrinsics(100.0, 100.0, 32.0, 24.0, 64, 48)
    depth = np.full((48, 64), 2.0, dtype=np.float32)
    view = RGBDFrame(np.zeros((48, 64, 3), np.uint8), depth, intr, np.eye(4), "v", 0)
    on_wall = _obj("o1", "picture", _box((-0.1, -0.1, 1.99), (0.1, 0.1, 2.0)))
    in_front = _obj("o2", "cup", _box((-0.05, -0.05, 1.5), (0.05, 0.05, 1.55)))
    behind = _obj("o3", "box", _box((-0.05, -0.05, 2.5), (0.05, 0.05, 2.55)))
    out = observed_in_place_shares([on_wall, in_front, behind], [view], 0.03)
    assert out["o1"] == 1.0 and out["o2"] == 0.0 and out["o3"] == 0.0


def test_opened_drawer_front_joins_its_drawer() -> None:
    cfg = Config()
    vis = _feat(1, 0, 0)
    old_drawer = MapObject("o1", "drawer", _box((0, 0, 0.1), (0.4, 0.4, 0.3)), vis)
    kept = MapObject("o1", "drawer", _box((0, 0.1, 0.1), (0.4, 0.4, 0.3)), vis)
    front = MapObject("o9", "drawer", _box((0, -0.32, 0.1), (0.4, -0.3, 0.3)), vis)
    far = MapObject("o8", "drawer", _box((2, 2, 0.1), (2.4, 2.02, 0.3)), vis)
    other = MapObject("o7", "cup", _box((0.1, -0.2, 0.1), (0.15, -0.15, 0.15)), vis)
    old, new = ObjectMap(), ObjectMap()
    old.add(old_drawer)
    for o in (kept, front, far, other):
        new.add(o)
    removal = RemovalOutcome(new, {"o1": len(old_drawer.voxels) - len(kept.voxels)})
    n_kept, n_front = len(kept.voxels), len(front.voxels)
    folded = join_partly_moved(new, old, ["o9", "o8", "o7"], removal, cfg)
    assert folded == {"o9": "o1"}
    assert "o9" not in new and len(new["o1"].voxels) == n_kept + n_front
    # an object that lost nothing takes no new piece
    new2 = ObjectMap()
    for o in (old_drawer, front):
        new2.add(MapObject(o.id, o.label, o.voxels, vis))
    assert join_partly_moved(new2, old, ["o9"], RemovalOutcome(new2, {"o1": 0}), cfg) == {}


def test_two_pieces_of_one_new_object_merge() -> None:
    cfg = Config()
    whole = _obj("o5", "crate", _box((0, 0, 0), (0.2, 0.2, 0.3)))
    edge = _obj("o4", "crate", _box((-0.02, 0.0, 0.0), (0.05, 0.2, 0.15)))
    apart = _obj("o6", "crate", _box((1.0, 0, 0), (1.2, 0.2, 0.3)))
    m = ObjectMap()
    for o in (whole, edge, apart):
        m.add(o)
    assert merge_new_duplicates(m, ["o4", "o5", "o6"], cfg) == ["o5", "o6"]
    assert "o4" not in m


def test_colour_rescues_a_same_label_pair_with_a_weak_crop_feature() -> None:
    from dovsg.change.detect import colour_similarity, same_kind
    from dovsg.geometry.voxels import VoxelSet

    cfg = Config().change
    pts = _box((0, 0, 0), (0.05, 0.05, 0.1)).centres()
    red = VoxelSet.from_points(pts, np.tile([200, 30, 30], (len(pts), 1)).astype(np.uint8))
    blue = VoxelSet.from_points(pts, np.tile([30, 30, 200], (len(pts), 1)).astype(np.uint8))
    weak = _feat(1.0, 0.0)
    old = MapObject("o1", "jar", red, weak)
    # a visual cosine of 0.75: below reid_visual_min, above the floor
    moved = MapObject("o2", "jar", red, _feat(0.75, float(np.sqrt(1 - 0.75**2))))
    recoloured = MapObject("o3", "jar", blue, moved.visual_feature)
    assert colour_similarity(old, moved) == 1.0 and colour_similarity(old, recoloured) == 0.0
    assert same_kind(old, moved, cfg) == 0.75
    assert same_kind(old, recoloured, cfg) is None
    other_label = MapObject("o4", "cup", red, moved.visual_feature)
    assert same_kind(old, other_label, cfg) is None


def test_an_object_of_another_label_folds_only_when_it_lies_on_the_small_one() -> None:
    from dovsg.change.update_rules import absorb_duplicate

    cfg = Config()
    text = {"orange": _feat(1, 0), "tangerine": _feat(0, 1), "bottle": _feat(0.6, 0.8)}

    def thing(oid: str, label: str, lo: tuple, hi: tuple) -> MapObject:
        return MapObject(oid, label, _box(lo, hi), text_feature=text[label])

    def objects(*objs: MapObject) -> ObjectMap:
        m = ObjectMap()
        for o in objs:
            m.add(o)
        return m

    # re-detected in place under another name (text cosine 0): folded into the stored one
    orange = thing("o1", "orange", (0, 0, 0), (0.06, 0.06, 0.06))
    m = objects(orange, thing("o9", "tangerine", (0.005, 0, 0), (0.065, 0.06, 0.06)))
    assert absorb_duplicate(m, "o9", {"o1"}, cfg) and "o9" not in m
    # a bottle put against a picture frame: within 2 voxels of it, not on it
    frame = thing("o2", "orange", (0, 0, 0), (0.2, 0.01, 0.25))
    bottle = thing("o8", "bottle", (0.05, 0.015, 0), (0.1, 0.034, 0.2))  # 2 layers
    m = objects(frame, bottle)
    reach = cfg.change.duplicate_radius_vox
    assert bottle.voxels.has_neighbour(frame.voxels, reach).mean() >= 0.5
    assert not absorb_duplicate(m, "o8", {"o2"}, cfg) and "o8" in m
    loose = replace(cfg, change=replace(cfg.change, in_place_fold_radius_vox=reach))
    assert absorb_duplicate(m, "o8", {"o2"}, loose) and "o8" not in m  # the rule before
