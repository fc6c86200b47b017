"""Local update == full rebuild, after any sequence of changes (hypothesis)."""

from __future__ import annotations

import os

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dovsg.graph import SceneGraph, build_graph, changed_object_ids, update_graph
from dovsg.graph.layouts import box_voxels, kitchen
from dovsg.mapping.objects import MapObject
from dovsg.types import Relation
from tests.graph.drawer_layout import tv_stand_with_drawer

VOXEL = 0.02
LABELS = ["table", "mug", "box", "tray", "book", "handle", "drawer", "knob", "cabinet", "crate"]
PARTS = {"handle", "drawer", "knob"}


@st.composite
def a_box(draw: st.DrawFn) -> tuple[str, tuple[int, ...], bool]:
    label = draw(st.sampled_from(LABELS))
    i0, j0 = draw(st.integers(0, 8)), draw(st.integers(0, 8))
    k0 = draw(st.sampled_from([0, 0, 1, 3, 6, 8, 10]))
    di, dj, dk = draw(st.integers(1, 8)), draw(st.integers(1, 8)), draw(st.integers(1, 5))
    shell = draw(st.booleans())
    return label, (i0, j0, k0, i0 + di, j0 + dj, k0 + dk), shell


def make(oid: str, spec: tuple[str, tuple[int, ...], bool]) -> MapObject:
    label, (i0, j0, k0, i1, j1, k1), shell = spec
    vox = box_voxels(
        (i0 * VOXEL, j0 * VOXEL, k0 * VOXEL),
        (i1 * VOXEL, j1 * VOXEL, k1 * VOXEL),
        VOXEL,
        open_top_shell=shell,
    )
    return MapObject(oid, label, vox, is_part=label in PARTS)


change = st.one_of(
    st.tuples(st.just("add"), a_box()),
    st.tuples(st.just("remove"), st.integers(0, 50)),
    st.tuples(st.just("replace"), st.integers(0, 50), a_box()),
    st.tuples(
        st.just("move"),
        st.integers(0, 50),
        st.integers(-4, 4),
        st.integers(-4, 4),
        st.integers(-3, 3),
    ),
    st.tuples(st.just("relabel"), st.integers(0, 50), st.sampled_from(LABELS)),
)


def apply(objs: dict[str, MapObject], ch: tuple, next_id: int) -> tuple[set[str], int]:
    kind = ch[0]
    if kind == "add":
        oid = f"o{next_id}"
        objs[oid] = make(oid, ch[1])
        return {oid}, next_id + 1
    if not objs:
        return set(), next_id
    oid = sorted(objs)[ch[1] % len(objs)]
    if kind == "remove":
        del objs[oid]
    elif kind == "replace":
        objs[oid] = make(oid, ch[2])
    elif kind == "move":
        t = np.eye(4)
        t[:3, 3] = np.array(ch[2:5]) * VOXEL
        old = objs[oid]
        moved = old.voxels.transformed(t)
        if moved.bounds()[0][2] < 0:  # stay above the floor
            return set(), next_id
        objs[oid] = MapObject(oid, old.label, moved, is_part=old.is_part)
    elif kind == "relabel":
        old = objs[oid]
        objs[oid] = MapObject(oid, ch[2], old.voxels, is_part=ch[2] in PARTS)
    return {oid}, next_id


def same(a: SceneGraph, b: SceneGraph) -> bool:
    return a.edge_set() == b.edge_set() and a.nodes == b.nodes


@settings(
    max_examples=int(os.environ.get("DOVSG_GRAPH_EXAMPLES", "120")),
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(st.lists(a_box(), min_size=1, max_size=9), st.lists(change, min_size=1, max_size=6))
def test_local_update_equals_full_rebuild(initial, changes) -> None:
    objs = {f"o{i}": make(f"o{i}", spec) for i, spec in enumerate(initial)}
    next_id = len(objs)
    graph = build_graph(objs, version=0)
    graph.validate()
    for version, ch in enumerate(changes, start=1):
        before = dict(objs)
        changed, next_id = apply(objs, ch, next_id)
        assert changed_object_ids(before, objs) <= changed
        graph = update_graph(graph, objs, changed, version=version)
        graph.validate()
        full = build_graph(objs, version=version)
        assert same(graph, full), (ch, graph.edge_set() ^ full.edge_set())


def test_tray_slid_under_cup_changes_cup_parent() -> None:
    layout = kitchen()
    objs = dict(layout.objects)
    # the mug stands 1 cm above the table top (a coaster the mapper missed)
    lift = np.eye(4)
    lift[2, 3] = 0.01
    objs["mug"] = MapObject("mug", "mug", objs["mug"].voxels.transformed(lift))
    g = build_graph(objs)
    assert g.parent("mug") == "table"
    # a thin tray slides under it: only the tray changed; the mug is affected through the
    # overlap of its footprint with the tray's
    objs["tray2"] = MapObject(
        "tray2", "tray", box_voxels((0.15, 0.15, 0.74), (0.33, 0.33, 0.75), 0.01)
    )
    g2 = update_graph(g, objs, ["tray2"], version=1)
    assert g2.parent("mug") == "tray2"
    assert g2.edges["mug"].version == 1
    assert g2.edges["table"].version == 0  # untouched edges keep provenance
    assert same(g2, build_graph(objs, version=1))


def test_deleting_a_supporter_rehomes_its_whole_subtree() -> None:
    layout = kitchen()
    objs = dict(layout.objects)
    g = build_graph(objs)
    del objs["table"]
    g2 = update_graph(g, objs, ["table"], version=2)
    g2.validate()
    assert "table" not in g2
    for child in ("mug", "tray", "bowl", "pen", "rod"):
        assert g2.parent(child) != "table"
    # grandchildren keep their (still valid) parents: the cup stays on the tray
    assert g2.parent("cup") == "tray" and g2.edges["apple"].relation is Relation.INSIDE
    assert same(g2, build_graph(objs))


def test_losing_the_last_part_drops_container_status() -> None:
    crate = box_voxels((0.0, 0.0, 0.0), (0.5, 0.5, 0.4), 0.01, open_top_shell=True)
    ball = box_voxels((0.2, 0.2, 0.02), (0.3, 0.3, 0.12), 0.01)
    # the knob sits far from the ball: only container status links them
    knob = box_voxels((0.45, -0.03, 0.3), (0.5, 0.0, 0.35), 0.01)
    objs = {
        "crate": MapObject("crate", "crate", crate),
        "ball": MapObject("ball", "ball", ball),
        "knob": MapObject("knob", "knob", knob, is_part=True),
    }
    g = build_graph(objs)
    assert g.edges["ball"].relation is Relation.INSIDE
    del objs["knob"]
    g2 = update_graph(g, objs, ["knob"])
    assert (g2.parent("ball"), g2.edges["ball"].relation) == ("crate", Relation.ON)


def test_update_from_a_graph_read_back_from_json() -> None:
    # node boxes round-trip exactly through JSON, so a stored graph updates like a live one
    layout = kitchen()
    objs = dict(layout.objects)
    g = SceneGraph.from_json(build_graph(objs).to_json())
    t = np.eye(4)
    t[:3, 3] = [0.3, 0.0, 0.0]
    objs["mug"] = MapObject("mug", "mug", objs["mug"].voxels.transformed(t))
    del objs["pen"]
    g2 = update_graph(g, objs, ["mug", "pen"], version=5)
    assert same(g2, build_graph(objs))
    assert g2.parent("mug") == "table"


def test_a_drawer_pulled_out_updates_what_lies_in_its_reach_like_a_rebuild() -> None:
    closed = tv_stand_with_drawer(0.02, (1.36, 1.5))  # the controller inside the stand
    g0 = build_graph(closed)
    opened = tv_stand_with_drawer(0.27, (1.29, 1.43))
    # the drawer and the controller changed (the controller slid out with the drawer)
    local = update_graph(g0, opened, {"d", "h", "pad"})
    full = build_graph(opened)
    assert {k: (e.parent, e.relation) for k, e in local.edges.items()} == {
        k: (e.parent, e.relation) for k, e in full.edges.items()
    }
    assert local.edges["pad"].parent == "d"
