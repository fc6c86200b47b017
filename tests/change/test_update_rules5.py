"""Update rules: objects seen through in part, moves to places the scan never saw, fragments of
a moved object, drawers pulled out with little of them seen through, handles that lost voxels."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from dovsg.change.detect import MOVED, Change, detect_changes
from dovsg.change.part_motion import carry_parts
from dovsg.change.reid_pairs import found_elsewhere, partly_gone
from dovsg.change.removal import RemovalOutcome
from dovsg.change.update_rules import fold_fragments, join_partly_moved
from dovsg.config import Config
from dovsg.mapping.objects import MapObject, ObjectMap
from tests.change.test_update_rules import _box, drawer_with_handle
from tests.change.test_update_rules4 import _unit


def _thing(oid: str, label: str, at: tuple, size: float = 0.1, cos: float = 1.0, **kw) -> MapObject:
    lo = np.asarray(at, dtype=float)
    return MapObject(oid, label, _box(tuple(lo), tuple(lo + size)), _unit(cos), _unit(1.0), **kw)


def _map(*objs: MapObject) -> ObjectMap:
    m = ObjectMap()
    for o in objs:
        m.add(o)
    return m


def test_objects_seen_through_in_part_and_not_redetected_count_as_gone() -> None:
    cfg = Config().change
    banana = _thing("o1", "banana", (0, 0, 0), n_detections=4)
    cup = _thing("o2", "cup", (1, 0, 0), n_detections=4)
    bowl = _thing("o3", "bowl", (2, 0, 0), n_detections=4)
    knob = _thing("o4", "knob", (3, 0, 0), n_detections=4, is_part=True)
    table = _thing("o5", "table", (4, 0, 0), size=0.8, n_detections=4)
    old = _map(banana, cup, bowl, knob, table)
    new = _map(*(MapObject(o.id, o.label, o.voxels, n_detections=4) for o in old))
    new["o2"].n_detections = 5  # re-detected at its place: still there
    n = len(banana.voxels)
    removed = {"o1": int(0.44 * n), "o2": int(0.44 * n), "o3": int(0.1 * n), "o4": n // 2}
    removed["o5"] = int(0.44 * len(table.voxels))
    got = partly_gone(old, new, RemovalOutcome(new, removed), cfg)
    assert [o.id for o in got] == ["o1"]


def test_a_unique_unobserved_object_found_elsewhere_with_its_look_moved() -> None:
    cfg = Config().change
    plate = _thing("o1", "plate", (0, 0, 0))
    found = _thing("o9", "plate", (3, 0, 0), cos=0.94)
    opened = _thing("o4", "drawer", (5, 0, 0), size=0.4, is_part=True)
    new = _map(found, opened)
    removal = RemovalOutcome(new, {"o4": 100})
    assert found_elsewhere([plate], [found], new, removal, cfg) == {"o9": "o1"}
    # a weaker look, another label, or two candidates: nothing
    assert (
        found_elsewhere([plate], [_thing("o8", "plate", (3, 0, 0), cos=0.85)], new, removal, cfg)
        == {}
    )
    dish = _thing("o7", "dish", (3, 0, 0), cos=0.99)
    dish.text_feature = _unit(0.95)
    assert found_elsewhere([plate], [dish], new, removal, cfg) == {}
    twin = _thing("o6", "plate", (4, 0, 0), cos=0.95)
    assert found_elsewhere([plate], [found, twin], new, removal, cfg) == {}
    # contents of a part that opened now are new, whatever they look like
    inside = _thing("o5", "plate", (5.1, 0.1, 0.1), cos=0.99)
    assert found_elsewhere([plate], [inside], new, removal, cfg) == {}


def test_fragments_on_a_reidentified_object_fold_into_it() -> None:
    cfg = Config()
    banana = _thing("o1", "banana", (1, 0, 0), size=0.2)
    tip = _thing("o9", "plantain", (1.05, 0.05, 0.05), size=0.04)
    cup = _thing("o8", "cup", (1.5, 0, 0))
    new = _map(banana, tip, cup)
    n = len(banana.voxels)
    assert fold_fragments(new, ["o9", "o8"], {"o1"}, cfg) == ["o9"]
    assert "o9" not in new and "o8" in new and len(new["o1"].voxels) == n
    # an opened drawer re-identified keeps its new contents apart
    drawer = _thing("o2", "drawer", (3, 0, 0), size=0.4, is_part=True)
    pepper = _thing("o7", "pepper", (3.1, 0.1, 0.0), size=0.05)
    new2 = _map(drawer, pepper)
    assert fold_fragments(new2, ["o7"], {"o2"}, cfg) == [] and "o7" in new2


def _pulled_drawer() -> tuple[ObjectMap, ObjectMap, RemovalOutcome]:
    """A 0.4 m drawer pulled out that lost only 15 % of it, its front and sides seen 0.3 m out."""
    vis = _unit(1.0)
    old_drawer = MapObject("o1", "drawer", _box((0, 0, 0.1), (0.4, 0.4, 0.3)), vis, is_part=True)
    kept = MapObject("o1", "drawer", _box((0, 0.06, 0.1), (0.4, 0.4, 0.3)), vis, is_part=True)
    front = MapObject("o9", "drawer", _box((0, -0.32, 0.1), (0.4, -0.2, 0.3)), vis, is_part=True)
    old, new = _map(old_drawer), _map(kept, front)
    return old, new, RemovalOutcome(new, {"o1": len(old_drawer.voxels) - len(kept.voxels)})


def test_a_part_that_lost_a_little_takes_its_pulled_front_and_moved() -> None:
    cfg = Config()
    old, new, removal = _pulled_drawer()
    assert removal.voxels_removed["o1"] < cfg.change.moved_removed_fraction * len(old["o1"].voxels)
    joined = join_partly_moved(new, old, ["o9"], removal, cfg)
    assert joined == {"o9": "o1"}
    changes = detect_changes(old, new, removal.voxels_removed, set(), cfg.change, joined={"o1"})
    assert [(c.object, c.kind) for c in changes] == [("o1", MOVED)]
    assert changes[0].evidence["joined_piece"] is True
    # without the joined piece as evidence, the same map is no change
    assert detect_changes(old, new, removal.voxels_removed, set(), cfg.change) == []
    # a whole object (not a part) needs the usual share
    old2, new2, removal2 = _pulled_drawer()
    for m in (old2, new2):
        for o in m:
            o.is_part = False
    assert join_partly_moved(new2, old2, ["o9"], removal2, cfg) == {}


def test_a_handle_that_lost_some_voxels_moves_with_its_drawer() -> None:
    drawer = MapObject("o1", "drawer", _box((0, 0, 0.2), (0.4, 0.4, 0.3)), is_part=True)
    handle = MapObject("o2", "handle", _box((0.15, -0.02, 0.24), (0.25, 0, 0.26)), is_part=True)
    old, graph = drawer_with_handle(drawer, handle)
    move = np.eye(4)
    move[1, 3] = -0.2
    left = handle.voxels.select(handle.voxels.centres()[:, 0] < 0.22)  # 30 % seen through
    new = _map(
        MapObject("o1", "drawer", drawer.voxels.transformed(move), is_part=True),
        MapObject("o2", "handle", left, is_part=True),
    )
    changes = [Change("o1", "drawer", MOVED, [0.2, 0.2, 0.25], [0.2, 0.0, 0.25])]
    out = carry_parts(changes, new, old, graph)
    assert [(c.object, c.kind) for c in out] == [("o1", MOVED), ("o2", MOVED)]
    assert len(new["o2"].voxels) == len(handle.voxels)
    np.testing.assert_allclose(
        new["o2"].centroid(), handle.centroid() + np.array([0, -0.2, 0]), atol=0.01
    )
    # a handle that gained voxels elsewhere is not simply carried
    grown = left.union(_box((1, 1, 1), (1.02, 1.02, 1.02)))
    new["o2"].voxels = grown
    out = carry_parts(changes, new, old, graph)
    assert [c.object for c in out] == ["o1"]


def test_a_thin_object_that_left_its_table_is_not_measured_in_place_by_colour() -> None:
    from dovsg.change.update_rules import keep_measured_in_place, observed_in_place_shares
    from dovsg.geometry.voxels import VoxelSet
    from dovsg.types import Intrinsics, RGBDFrame

    intr = Intrinsics(100.0, 100.0, 32.0, 24.0, 64, 48)
    rgb = np.full((48, 64, 3), 200, np.uint8)  # the light table top the view sees now
    view = RGBDFrame(rgb, np.full((48, 64), 2.0, np.float32), intr, np.eye(4), "v", 0)
    vox = _box((-0.1, -0.05, 1.98), (0.1, 0.05, 1.995))  # 1.5 cm thick, 1 cm above it
    dark = VoxelSet.from_keys(vox.keys, size=vox.size, colours=np.full((len(vox), 3), 0.1))
    remote = MapObject("o1", "remote", dark, _unit(1.0), _unit(1.0))
    assert observed_in_place_shares([remote], [view], 0.03)["o1"] == 1.0
    assert observed_in_place_shares([remote], [view], 0.03, 0.15)["o1"] == 0.0
    # a move by partial removal survives: the table's colour is not the remote's
    cfg = Config()
    moved = Change("o1", "remote", MOVED, [0, 0, 2], [0.07, 0, 2], {"voxels_removed": 60})
    new = _map(MapObject("o1", "remote", dark.transformed(np.eye(4)), _unit(1.0), _unit(1.0)))
    kept = keep_measured_in_place([moved], new, _map(remote), [view], cfg)
    assert [c.kind for c in kept] == [MOVED] and kept[0].evidence["in_place"] == 0.0
    off = replace(cfg, change=replace(cfg.change, in_place_colour_max=0.0))
    assert keep_measured_in_place([moved], new, _map(remote), [view], off) == []
