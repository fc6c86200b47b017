"""Full scene-graph build and the local subgraph update (method steps 9 and 13).

``update_graph`` recomputes the parent edge of the *affected* objects only and keeps every other
edge. Because each rule in :mod:`.relations` is a function of one object and the objects whose
XY extent lies within :func:`~dovsg.graph.relations.interaction_margin` of it (plus which of them
are containers), an object's edge can only change when one of these changed. The affected set is
therefore:

- every changed, added or deleted object, and its old parent and old children;
- every object whose XY extent comes within the margin of a changed object's **old** extent
  (read from the graph's node boxes) or **new** extent: this includes every object whose
  footprint overlaps it (a tray slid under a cup) and every part within the belong radius;
- the old children of, and every object near, an object whose container status changed
  (it gained its first part or lost its last one).

The result equals a full rebuild on the same objects (tested by a hypothesis property test).
Objects that did not change are never voxel-read: their extents come from the graph's nodes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np

from dovsg.config import ClassesConfig, Config, GraphConfig
from dovsg.graph.relations import (
    ObjectInfo,
    RelationRules,
    classify,
    interaction_margin,
    object_info,
)
from dovsg.graph.scene_graph import FLOOR_NODE, GraphError, Node, SceneGraph
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import FLOOR_ID, Relation

Objects = ObjectMap | Mapping[str, MapObject] | Iterable[MapObject]


def _as_dict(objects: Objects) -> dict[str, MapObject]:
    if isinstance(objects, ObjectMap):
        return dict(objects.objects)
    if isinstance(objects, Mapping):
        return dict(objects)
    return {o.id: o for o in objects}


def _configs(cfg: Config | None) -> tuple[GraphConfig, ClassesConfig]:
    cfg = cfg or Config()
    return cfg.graph, cfg.classes


def object_node(obj: MapObject, info: ObjectInfo) -> Node:
    c = obj.centroid()
    return Node(
        obj.id,
        obj.label,
        (float(c[0]), float(c[1]), float(c[2])),
        info.lo,
        info.hi,
        info.is_part,
        info.base,
    )


def build_graph(objects: Objects, cfg: Config | None = None, version: int = 0) -> SceneGraph:
    """The scene graph of ``objects`` from scratch."""
    gcfg, classes = _configs(cfg)
    objs = _as_dict(objects)
    if FLOOR_ID in objs:
        raise GraphError(f"an object may not use the floor's id {FLOOR_ID!r}")
    infos = {oid: object_info(o, classes, gcfg) for oid, o in objs.items() if len(o.voxels)}
    rules = RelationRules(objs, infos, gcfg, classes)
    owners = {oid: e for oid in infos if (e := rules.owner(oid, version)) is not None}
    containers = rules.containers(owners)
    rules.use_owners(owners)
    edges = {oid: owners.get(oid) or rules.placement(oid, containers, version) for oid in infos}
    nodes = {oid: object_node(objs[oid], infos[oid]) for oid in infos}
    return SceneGraph(nodes, edges)


def _node_info(node: Node, obj: MapObject, gcfg: GraphConfig, classes: ClassesConfig) -> ObjectInfo:
    """An unchanged object's info from its graph node (no voxel read)."""
    if node.bbox_min is None or node.bbox_max is None or node.base_z is None:
        return object_info(obj, classes, gcfg)
    part, leaf, cont = classify(obj.label, obj.is_part, classes, gcfg)
    return ObjectInfo(
        obj.id,
        obj.label,
        part,
        leaf,
        cont,
        node.bbox_min,
        node.bbox_max,
        len(obj.voxels),
        float(obj.voxels.size),
        node.base_z,
    )


def _old_containers(graph: SceneGraph, gcfg: GraphConfig, classes: ClassesConfig) -> set[str]:
    out = set()
    for nid in graph.object_ids():
        n = graph.nodes[nid]
        _, leaf, cont = classify(n.label, n.is_part, classes, gcfg)
        if cont and not leaf:
            out.add(nid)
    out |= {e.parent for e in graph.edges.values() if e.relation is Relation.BELONG}
    return out


def affected_set(
    graph: SceneGraph, rules: RelationRules, changed: set[str], margin: float
) -> set[str]:
    """Surviving objects whose edge may differ because ``changed`` objects changed."""
    children = graph.children_index()
    out: set[str] = set()
    for cid in changed:
        out.add(cid)
        out.update(children.get(cid, ()))
        parent = graph.parent(cid)
        if parent is not None:
            out.add(parent)
        boxes = []
        old = graph.nodes.get(cid)
        if old is not None and old.bbox_min is not None and old.bbox_max is not None:
            boxes.append((np.asarray(old.bbox_min), np.asarray(old.bbox_max)))
        new = rules.infos.get(cid)
        if new is not None:
            boxes.append((np.asarray(new.lo), np.asarray(new.hi)))
        for lo, hi in boxes:
            out.update(rules.near_xy(lo, hi, margin))
    return {a for a in out if a in rules.infos}


def update_graph(
    graph: SceneGraph,
    objects: Objects,
    changed_ids: Iterable[str],
    cfg: Config | None = None,
    version: int = 0,
) -> SceneGraph:
    """The graph of ``objects`` after the objects in ``changed_ids`` changed, were added or removed.

    ``graph`` must be the graph of the previous object set (as built or updated by this module);
    it is not modified. ``changed_ids`` must name every object whose voxels or label changed;
    ids present on only one side (added or deleted objects) are found automatically. Recomputed
    edges that come out as before keep their old provenance version; new ones get ``version``.
    """
    gcfg, classes = _configs(cfg)
    objs = _as_dict(objects)
    old_ids = set(graph.object_ids())
    new_ids = {oid for oid, o in objs.items() if len(o.voxels)}
    changed = (set(changed_ids) | (new_ids ^ old_ids)) - {FLOOR_ID}
    infos = {
        oid: object_info(objs[oid], classes, gcfg)
        if oid in changed or oid not in graph.nodes
        else _node_info(graph.nodes[oid], objs[oid], gcfg, classes)
        for oid in new_ids
    }
    rules = RelationRules(objs, infos, gcfg, classes)
    margin = interaction_margin(gcfg)
    affected = affected_set(graph, rules, changed, margin)

    edges = {oid: e for oid, e in graph.edges.items() if oid in new_ids and oid not in affected}
    owners = {oid: e for oid, e in edges.items() if e.relation is Relation.BELONG}
    fresh_owners = {oid: e for oid in affected if (e := rules.owner(oid, version)) is not None}
    owners.update(fresh_owners)

    containers = rules.containers(owners)
    status_changed = (containers ^ _old_containers(graph, gcfg, classes)) & new_ids
    children = graph.children_index()
    extra: set[str] = set()
    for cid in status_changed:
        extra.update(children.get(cid, ()))
        i = rules.infos[cid]
        extra.update(rules.near_xy(np.asarray(i.lo), np.asarray(i.hi), margin))
    # an owner whose set of non-leaf parts changed may rank differently when placed
    for oid in affected | changed:
        for e in (graph.edges.get(oid), owners.get(oid)):
            if e is not None and e.relation is Relation.BELONG:
                extra.add(e.parent)
    rules.use_owners(owners)
    # a drawer's reach runs into its furniture (see RelationRules._drawer_reach): what lies
    # there may now be in (or out of) a changed or re-owned drawer
    for oid in affected | changed:
        if (reach := rules.reach_box(oid)) is not None:
            extra.update(rules.near_xy(reach[0], reach[1], margin))
    extra = (extra & new_ids) - affected
    for oid in extra:
        if (e := rules.owner(oid, version)) is not None:
            fresh_owners[oid] = e  # unchanged owner edges; recomputed only to be uniform
    for oid in affected | extra:
        e = fresh_owners.get(oid) or rules.placement(oid, containers, version)
        old = graph.edges.get(oid)
        if old is not None and (old.parent, old.relation, old.rule) == (
            e.parent,
            e.relation,
            e.rule,
        ):
            e = old
        edges[oid] = e

    nodes = {
        oid: object_node(objs[oid], infos[oid])
        if oid in changed or oid not in graph.nodes
        else graph.nodes[oid]
        for oid in new_ids
    }
    nodes[FLOOR_ID] = FLOOR_NODE
    return SceneGraph(nodes, edges)


def changed_object_ids(old: Objects, new: Objects) -> set[str]:
    """Ids added, removed, or whose label, part flag or voxels differ (for ``update_graph``)."""
    a, b = _as_dict(old), _as_dict(new)
    out = set(a) ^ set(b)
    for oid in set(a) & set(b):
        x, y = a[oid], b[oid]
        if (x.label, x.is_part) != (y.label, y.is_part) or not np.array_equal(
            x.voxels.keys, y.voxels.keys
        ):
            out.add(oid)
    return out
