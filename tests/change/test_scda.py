"""SCDA scoring: objects matched to simulator instances by voxel overlap, kinds compared."""

from __future__ import annotations

import numpy as np

from dovsg.eval.change_detection import (
    instance_voxels,
    match_objects,
    scda,
    score_update,
    truth_for_memory,
)
from dovsg.fixtures import synthetic_scan
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap


def _cube(lo: tuple[float, float, float], n: int = 5) -> VoxelSet:
    g = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return VoxelSet.from_points(np.asarray(lo) + (g + 0.5) * 0.01, size=0.01)


def test_match_by_overlap_not_by_id() -> None:
    truth = {"body:7": _cube((0, 0, 0)), "body:9": _cube((1, 0, 0))}
    omap = ObjectMap()
    omap.add(MapObject("o0", "mug", _cube((1.01, 0, 0))))  # overlaps body:9 mostly
    omap.add(MapObject("o1", "mug", _cube((3, 3, 3))))  # overlaps nothing
    assert match_objects(omap, truth) == {"o0": "body:9"}


def test_score_kinds_side_effects_and_false_changes() -> None:
    truth = [
        {"object": "body:5/link:drawer_0", "kind": "moved"},
        {"object": "body:30", "kind": "appeared"},
    ]
    old = {"o4": "body:5/link:drawer_0", "o8": "body:12"}
    new = {"o4": "body:5/link:drawer_0", "o40": "body:30"}
    reported = [
        {"object": "o4", "kind": "moved"},
        {"object": "o40", "kind": "moved"},  # right object, wrong kind: false and missed
        {"object": "o8", "kind": "removed"},  # nothing happened to body:12
    ]
    s = score_update(reported, truth, old, new)
    assert s.detected == [("body:5/link:drawer_0", "moved")]
    assert s.missed == [("body:30", "appeared")]
    assert [f["object"] for f in s.false] == ["o40", "o8"]
    assert score_update(reported, truth, old, new, one_to_one=True).to_dict() == s.to_dict()
    summary = scda([s, score_update([], [], {}, {})])
    assert summary["scda"] == 0.5 and summary["false_changes_per_update"] == 1.0


def test_instance_voxels_from_masks() -> None:
    frames, masks = synthetic_scan(n_frames=3, width=48, height=36)
    truth = instance_voxels(frames, masks, {3: "table", 4: "box"}, 0.02)
    assert set(truth) == {"table", "box"}
    lo, hi = truth["box"].bounds()
    assert np.all(lo >= np.array([1.8, 1.3, 0.75]) - 0.03)
    assert np.all(hi <= np.array([2.1, 1.6, 0.95]) + 0.03)


def test_reports_and_truth_pair_one_to_one() -> None:
    truth = [
        {"object": "body:5/link:drawer_0", "kind": "moved"},
        {"object": "body:5/link:handle_0", "kind": "moved"},
    ]
    old = {"o1": "body:5/link:drawer_0", "o2": "body:5/link:handle_0"}
    # the carried handle's new voxels lie on the drawer's: its first candidate is the drawer
    new = {"o1": "body:5/link:drawer_0", "o2": "body:5/link:drawer_0"}
    reported = [{"object": "o2", "kind": "moved"}, {"object": "o1", "kind": "moved"}]
    s = score_update(reported, truth, old, new, one_to_one=True)
    assert sorted(s.detected) == sorted((t["object"], t["kind"]) for t in truth) and not s.false
    first_fit = score_update(reported, truth, old, new)
    assert first_fit.detected == [("body:5/link:drawer_0", "moved")] and not first_fit.false
    # one report never counts for two changes
    alone = score_update(reported[:1], truth, old, new, one_to_one=True)
    assert len(alone.detected) == 1 and len(alone.missed) == 1


def test_a_handle_on_its_drawer_matches_the_handle_when_exact_overlap_counts() -> None:
    front = _cube((0, 0, 0))  # a 5 cm drawer front
    # a one-voxel-thick handle on it: all its voxels lie within one voxel of the front too
    g = np.stack(np.meshgrid(np.arange(2), np.arange(2), indexing="ij"), -1).reshape(-1, 2)
    slab = np.c_[(g + 1.5) * 0.01, np.full(len(g), 0.055)]
    handle = VoxelSet.from_points(slab, size=0.01)
    omap = ObjectMap()
    omap.add(MapObject("o2", "handle", handle))
    truth = {"handle": handle, "drawer": front}
    assert match_objects(omap, truth, prefer_exact=True) == {"o2": "handle"}
    assert match_objects(omap, truth, prefer_exact=True, neighbour_weight=0.25) == {"o2": "handle"}
    assert match_objects(omap, truth) == {"o2": "drawer"}  # a tie, the later instance wins


def test_a_pen_in_an_opened_drawer_matches_the_pen() -> None:
    size = 0.01
    xy = np.stack(np.meshgrid(np.arange(-10, 10), np.arange(-10, 10), indexing="ij"), -1)
    bottom = np.c_[xy.reshape(-1, 2), np.zeros(400)]
    drawer = VoxelSet.from_points((bottom + 0.5) * size, size=size)
    pen_truth = VoxelSet.from_points((np.c_[np.arange(6), np.zeros(6), np.ones(6)] + 0.5) * size)
    # the pen as mapped: its top in the pen's voxels, its underside in the drawer's bottom
    under = np.c_[np.arange(-3, 2), np.zeros(5), np.zeros(5)]
    pts = np.r_[np.c_[np.arange(6), np.zeros(6), np.ones(6)], under]
    omap = ObjectMap()
    omap.add(MapObject("o7", "pen", VoxelSet.from_points((pts + 0.5) * size, size=size)))
    truth = {"drawer": drawer, "pen": pen_truth}
    # within one voxel: 1.0 drawer, 0.82 pen; in it: 0.45 drawer, 0.55 pen
    assert match_objects(omap, truth, prefer_exact=True) == {"o7": "drawer"}
    assert match_objects(omap, truth, prefer_exact=True, neighbour_weight=0.25) == {"o7": "pen"}


def test_a_move_of_an_object_the_map_never_held_is_its_appearance_for_the_memory() -> None:
    scene = [
        {"object": "body:26", "kind": "moved"},  # never mapped: no old copy to move
        {"object": "body:22", "kind": "moved"},  # mapped: stays a move
        {"object": "body:30", "kind": "appeared"},
        {"object": "body:31", "kind": "removed"},  # never mapped: nothing to report
    ]
    truth = truth_for_memory(scene, {"body:22", "body:9"})
    assert [(t["object"], t["kind"]) for t in truth] == [
        ("body:26", "appeared"),
        ("body:22", "moved"),
        ("body:30", "appeared"),
    ]
    assert truth[0]["kind_in_scene"] == "moved" and "kind_in_scene" not in truth[1]
    assert scene[0]["kind"] == "moved"  # the input is not modified
    reported = [{"object": "o71", "kind": "appeared"}, {"object": "o0", "kind": "moved"}]
    new = {"o71": "body:26", "o0": "body:22"}
    old = {"o0": "body:22"}
    # against the memory's truth both reports are right; against the scene's the first is
    # a false change and the can's move is missed
    mem = score_update(reported, truth, old, new, one_to_one=True)
    assert mem.detected == [("body:26", "appeared"), ("body:22", "moved")] and not mem.false
    strict = score_update(reported, scene, old, new, one_to_one=True)
    assert ("body:26", "moved") in strict.missed and len(strict.false) == 1


def test_changes_no_view_shows_are_listed_and_left_out_of_the_shown_score() -> None:
    from dovsg.eval.change_detection import UpdateScore, observed_score, unobserved_changes
    from dovsg.types import Intrinsics, RGBDFrame

    # one view looking down +z from the origin onto a wall 2 m away
    intr = Intrinsics(50.0, 50.0, 15.5, 11.5, 32, 24)
    view = RGBDFrame(
        np.zeros((24, 32, 3), np.uint8), np.full((24, 32), 2.0, np.float32), intr, np.eye(4), "v", 0
    )
    before = {
        "body:1": _cube((-0.02, -0.02, 1.0)),  # on the axis, 1 m ahead: the view sees through
        "body:2": _cube((0.0, 0.0, 2.5)),  # behind the wall: hidden
        "body:4": _cube((0.0, 0.0, 2.5)),
    }
    seen_now = {"body:3": _cube((0.0, 0.0, 1.5))}
    truth = [
        {"object": "body:1", "kind": "removed"},  # old place seen through
        {"object": "body:2", "kind": "moved"},  # neither place shown
        {"object": "body:3", "kind": "appeared"},  # in a mask
        {"object": "body:5", "kind": "appeared"},  # inside a closed drawer
        {"object": "body:4", "kind": "moved"},
    ]
    seen_now["body:4"] = _cube((0.1, 0.0, 1.5))  # its new place is in a mask
    hidden = unobserved_changes(truth, seen_now, before, [view])
    assert hidden == [("body:2", "moved"), ("body:5", "appeared")]
    score = UpdateScore(
        [(str(t["object"]), str(t["kind"])) for t in truth],
        [("body:1", "removed"), ("body:3", "appeared")],
        [{"object": "o9"}],
    )
    shown = observed_score(score, hidden)
    assert shown.truth == [("body:1", "removed"), ("body:3", "appeared"), ("body:4", "moved")]
    assert shown.detected == score.detected and shown.false == score.false
    assert scda([shown])["scda"] == 2 / 3 and scda([score])["scda"] == 2 / 5
