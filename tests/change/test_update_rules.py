"""Update rules on hand-made objects: parts follow their owner, re-sighted objects fold in."""

from __future__ import annotations

import numpy as np

from dovsg.change.detect import MOVED, REMOVED, Change
from dovsg.change.part_motion import carry_parts
from dovsg.change.update_rules import absorb_resighted
from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.graph.scene_graph import Node, SceneGraph
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import Edge, Relation


def _box(lo: tuple, hi: tuple, step: float = 0.01) -> VoxelSet:
    axes = [np.arange(a, b, step) + step / 2 for a, b in zip(lo, hi, strict=True)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return VoxelSet.from_points(pts, size=step)


def _obj(oid: str, label: str, vox: VoxelSet, part: bool = False) -> MapObject:
    return MapObject(oid, label, vox, is_part=part)


def drawer_with_handle(drawer: MapObject, handle: MapObject) -> tuple[ObjectMap, SceneGraph]:
    """The map of drawer o1 on the floor and handle o2 belonging to it, with its graph."""
    old = ObjectMap()
    for o in (drawer, handle):
        old.add(o)
    graph = SceneGraph(
        {n: Node(n, n) for n in ("floor", "o1", "o2")},
        {
            "o1": Edge("o1", "floor", Relation.ON, "t"),
            "o2": Edge("o2", "o1", Relation.BELONG, "t"),
        },
    )
    return old, graph


def test_handle_of_a_moved_drawer_moves_with_it() -> None:
    drawer = _obj("o1", "drawer", _box((0, 0, 0.2), (0.4, 0.4, 0.3)), part=True)
    handle = _obj("o2", "handle", _box((0.15, -0.02, 0.24), (0.25, 0, 0.26)), part=True)
    old, graph = drawer_with_handle(drawer, handle)
    new = ObjectMap()
    new.add(_obj("o1", "drawer", drawer.voxels.transformed(_shift(0, -0.2, 0)), part=True))
    changes = [
        Change("o1", "drawer", MOVED, [0.2, 0.2, 0.25], [0.2, 0.0, 0.25]),
        Change("o2", "handle", REMOVED, handle.centroid().tolist(), None),
    ]
    out = carry_parts(changes, new, old, graph)
    assert [c.kind for c in out] == [MOVED, MOVED]
    assert out[1].evidence["carried_by"] == "o1"
    np.testing.assert_allclose(
        new["o2"].centroid(), handle.centroid() + np.array([0, -0.2, 0]), atol=0.01
    )
    # a removed part whose owner stayed is still removed
    still = carry_parts([changes[1]], ObjectMap(), old, graph)
    assert still[0].kind == REMOVED


def _shift(x: float, y: float, z: float) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def test_resighted_object_folds_into_the_same_kind_not_another() -> None:
    cfg = Config()
    objects = ObjectMap()
    objects.add(_obj("o1", "fridge", _box((0, 0, 0), (0.6, 0.6, 0.3), step=0.02)))
    objects.add(_obj("o2", "cup", _box((1, 1, 0.8), (1.08, 1.08, 0.9))))
    # the fridge's far side, seen for the first time: inside the old box, same label
    objects.add(_obj("o3", "fridge", _box((0.5, 0, 0), (0.6, 0.6, 0.3), step=0.02)))
    # a cup inside the fridge's box is not the fridge
    objects.add(_obj("o4", "cup", _box((0.2, 0.2, 0.1), (0.28, 0.28, 0.2))))
    existing = {"o1", "o2"}
    assert absorb_resighted(objects, "o3", existing, cfg)
    assert "o3" not in objects and objects["o1"].n_detections == 2
    assert not absorb_resighted(objects, "o4", existing, cfg)
    assert "o4" in objects


def test_stored_objects_merged_by_the_mapper_come_back() -> None:
    from dovsg.change.update_rules import restore_merged

    spoon = _obj("o1", "spoon", _box((0.5, 0.5, 0.75), (0.6, 0.52, 0.77)))
    table = _obj("o2", "table", _box((0, 0, 0.7), (1, 1, 0.72)))
    survivors = ObjectMap()
    for o in (spoon, table):
        survivors.add(o)
    after = ObjectMap()  # the mapper merged the spoon into the table
    after.add(_obj("o2", "table", table.voxels.union(spoon.voxels)))
    after.add(_obj("o3", "spoon", spoon.voxels.select(np.arange(5))))  # made of its voxels only
    assert restore_merged(after, {"o1", "o2"}, survivors) == ["o1"]
    assert len(after["o1"].voxels) == len(spoon.voxels)
    assert len(after["o2"].voxels) == len(table.voxels)
    assert "o3" not in after
