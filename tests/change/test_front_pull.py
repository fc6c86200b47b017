"""A pulled drawer's handle is carried by the pull measured on the drawer's front."""

from __future__ import annotations

import numpy as np

from dovsg.change.detect import MOVED, Change
from dovsg.change.part_motion import carry_parts, front_extent_pull, front_pull
from dovsg.config import Config
from dovsg.graph.scene_graph import Node, SceneGraph
from dovsg.mapping.objects import ObjectMap
from dovsg.types import Edge, Relation
from tests.change.test_update_rules import _box, _obj

PULL = np.array([0.0, -0.3, 0.0])


def _cabinet_map() -> tuple[ObjectMap, SceneGraph]:
    """A cabinet (o0) 0.5 m deep behind y = 0, its closed drawer (o1) mapped as its front, a
    0.6 m wide plate, and the handle (o2) on the front."""
    old = ObjectMap()
    old.add(_obj("o0", "cabinet", _box((-0.05, 0.0, 0.0), (0.65, 0.5, 0.6), step=0.02)))
    old.add(_obj("o1", "drawer", _box((0.0, -0.02, 0.2), (0.6, 0.0, 0.35)), part=True))
    old.add(_obj("o2", "handle", _box((0.25, -0.04, 0.26), (0.35, -0.02, 0.28)), part=True))
    graph = SceneGraph(
        {n: Node(n, n) for n in ("floor", "o0", "o1", "o2")},
        {
            "o0": Edge("o0", "floor", Relation.ON, "t"),
            "o1": Edge("o1", "o0", Relation.BELONG, "t"),
            "o2": Edge("o2", "o1", Relation.BELONG, "t"),
        },
    )
    return old, graph


def _pulled(front_seen: bool) -> ObjectMap:
    """The drawer (0.5 m deep) pulled 0.3 m out; the stop sees, from its left, the inside's
    bottom board of the left half, the left side panel (reaching back into the cabinet) and,
    when ``front_seen``, the left quarter of the front at its new place."""
    seen = _box((0.0, -0.28, 0.2), (0.3, 0.0, 0.21))
    seen = seen.union(_box((0.0, -0.3, 0.2), (0.02, 0.2, 0.35)))
    if front_seen:
        seen = seen.union(_box((0.0, -0.32, 0.2), (0.15, -0.3, 0.35)))
    new = ObjectMap()
    new.add(_obj("o0", "cabinet", _box((-0.05, 0.0, 0.0), (0.65, 0.5, 0.6), step=0.02)))
    new.add(_obj("o1", "drawer", seen, part=True))
    return new


def test_handle_follows_the_pull_measured_on_the_front() -> None:
    cfg = Config().change
    old, graph = _cabinet_map()
    new = _pulled(front_seen=True)
    drawer = old["o1"]
    owner = old["o0"].voxels.centres().mean(axis=0)
    pull = front_pull(drawer, new["o1"], owner, 0.8, cfg)
    assert pull is not None
    np.testing.assert_allclose(pull, PULL, atol=0.011)
    # the handle was seen through where the drawer left (reported removed): carried
    removed = Change("o2", "handle", "removed", old["o2"].centroid().tolist(), None)
    move = Change("o1", "drawer", MOVED, drawer.centroid().tolist(), new["o1"].centroid().tolist())
    out = carry_parts([move, removed], new, old, graph, cfg=cfg)
    assert [(c.object, c.kind, c.evidence.get("carried_by")) for c in out] == [
        ("o1", MOVED, None),
        ("o2", MOVED, "o1"),
    ]
    # on the front at its new place, not slid along the front (the centroid's direction
    # mixes the pull with the left half the views saw) nor left short of it
    np.testing.assert_allclose(new["o2"].centroid(), old["o2"].centroid() + PULL, atol=0.011)


def test_no_pull_is_measured_when_the_front_is_not_seen_again() -> None:
    cfg = Config().change
    old, _ = _cabinet_map()
    owner = old["o0"].voxels.centres().mean(axis=0)
    # only the inside seen from above: the slid front lies on it over a broad range of steps
    assert front_pull(old["o1"], _pulled(front_seen=False)["o1"], owner, 0.8, cfg) is None
    # no owner: no side to pull towards
    assert front_pull(old["o1"], _pulled(front_seen=True)["o1"], None, 0.8, cfg) is None
    # a compact object is no plate
    cube = _obj("o5", "drawer", _box((0.0, 0.0, 0.0), (0.1, 0.1, 0.1)), part=True)
    assert front_pull(cube, cube, owner, 0.8, cfg) is None


def test_the_outermost_voxels_give_the_pull_when_the_front_is_not_seen_again() -> None:
    cfg = Config().change
    old, graph = _cabinet_map()
    new = _pulled(front_seen=False)
    drawer = old["o1"]
    owner = old["o0"].voxels.centres().mean(axis=0)
    assert front_pull(drawer, new["o1"], owner, 0.8, cfg) is None
    # the side panel and the bottom reach out to the front: their outermost voxels moved out
    # along the front's normal by the pull (here exactly; in the simulator a few cm short)
    pull = front_extent_pull(drawer, new["o1"], owner, 0.8)
    assert pull is not None
    np.testing.assert_allclose(pull, PULL, atol=0.021)
    # the handle is carried out along the normal, not along the front towards the half seen
    removed = Change("o2", "handle", "removed", old["o2"].centroid().tolist(), None)
    move = Change("o1", "drawer", MOVED, drawer.centroid().tolist(), new["o1"].centroid().tolist())
    carry_parts([move, removed], new, old, graph, cfg=cfg)
    np.testing.assert_allclose(new["o2"].centroid(), old["o2"].centroid() + PULL, atol=0.021)
    # out of reach, or not out at all (the outermost voxels where the front was): no pull
    assert front_extent_pull(drawer, new["o1"], owner, 0.2) is None
    assert front_extent_pull(drawer, drawer, owner, 0.8) is None
    assert front_extent_pull(drawer, new["o1"], None, 0.8) is None
