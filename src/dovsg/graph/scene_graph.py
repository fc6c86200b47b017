"""The scene graph: a tree of typed child -> parent edges rooted at the virtual floor node.

JSON layout (formats.md, ``schema: dovsg.scene_graph``, ``version: 1``)::

    {"schema": "dovsg.scene_graph", "version": 1,
     "nodes": [{"id": "floor", "label": "floor"},
               {"id": "o12", "label": "mug", "centroid": [..], "bbox_min": [..],
                "bbox_max": [..], "is_part": false}],
     "edges": [{"child": "o12", "parent": "o3", "relation": "on",
                "provenance": {"rule": "support", "version": 4}}]}

Every node but the floor has exactly one edge where it is the child (its parent edge), so the
graph is stored as ``edges[child]``. :meth:`SceneGraph.validate` checks the tree property.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dovsg.errors import DovsgError
from dovsg.types import FLOOR_ID, Edge, Relation

GRAPH_SCHEMA = "dovsg.scene_graph"
GRAPH_VERSION = 1

Vec3 = tuple[float, float, float]


class GraphError(DovsgError):
    """A graph that is not a tree rooted at the floor, or a graph document that cannot be read."""


@dataclass(frozen=True)
class Node:
    id: str
    label: str
    centroid: Vec3 | None = None
    bbox_min: Vec3 | None = None
    bbox_max: Vec3 | None = None
    is_part: bool = False
    # the height the relation rules rank the object by (its bottom without stray voxels);
    # kept so a local update need not re-read unchanged objects' voxels
    base_z: float | None = None

    def to_dict(self) -> dict[str, Any]:
        if self.id == FLOOR_ID:
            return {"id": self.id, "label": self.label}
        out: dict[str, Any] = {
            "id": self.id,
            "label": self.label,
            "centroid": _list(self.centroid),
            "bbox_min": _list(self.bbox_min),
            "bbox_max": _list(self.bbox_max),
            "is_part": self.is_part,
        }
        if self.base_z is not None:
            out["base_z"] = float(self.base_z)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Node:
        return cls(
            str(d["id"]),
            str(d.get("label", "")),
            _vec(d.get("centroid")),
            _vec(d.get("bbox_min")),
            _vec(d.get("bbox_max")),
            bool(d.get("is_part", False)),
            None if d.get("base_z") is None else float(d["base_z"]),
        )


def _list(v: Vec3 | None) -> list[float] | None:
    return None if v is None else [float(x) for x in v]


def _vec(v: Any) -> Vec3 | None:
    if v is None:
        return None
    a, b, c = (float(x) for x in v)
    return (a, b, c)


FLOOR_NODE = Node(FLOOR_ID, "floor")


class SceneGraph:
    """Nodes by id and one parent edge per non-floor node."""

    def __init__(self, nodes: dict[str, Node] | None = None, edges: dict[str, Edge] | None = None):
        self.nodes: dict[str, Node] = {FLOOR_ID: FLOOR_NODE}
        self.nodes.update(nodes or {})
        self.edges: dict[str, Edge] = dict(edges or {})

    # ---- access -----------------------------------------------------------------------
    def __len__(self) -> int:
        """Number of object nodes (the floor not counted)."""
        return len(self.nodes) - 1

    def __contains__(self, nid: object) -> bool:
        return nid in self.nodes

    def object_ids(self) -> list[str]:
        return [n for n in self.nodes if n != FLOOR_ID]

    def parent(self, nid: str) -> str | None:
        e = self.edges.get(nid)
        return None if e is None else e.parent

    def children_index(self) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {n: [] for n in self.nodes}
        for child, e in self.edges.items():
            out.setdefault(e.parent, []).append(child)
        for v in out.values():
            v.sort(key=_id_order)
        return out

    def children(self, nid: str) -> list[str]:
        return sorted((c for c, e in self.edges.items() if e.parent == nid), key=_id_order)

    def ancestors(self, nid: str) -> Iterator[str]:
        """Parent, grandparent, ... up to the floor (stops on a cycle)."""
        seen = {nid}
        cur = self.parent(nid)
        while cur is not None and cur not in seen:
            yield cur
            seen.add(cur)
            cur = self.parent(cur)

    def edge_set(self) -> set[tuple[str, str, str, str]]:
        """(child, parent, relation, rule) of every edge: what equality of graphs compares."""
        return {(e.child, e.parent, e.relation.value, e.rule) for e in self.edges.values()}

    def copy(self) -> SceneGraph:
        return SceneGraph(dict(self.nodes), dict(self.edges))

    # ---- checks -----------------------------------------------------------------------
    def validate(self) -> None:
        """Raise GraphError unless this is a tree rooted at the floor over all nodes."""
        for child, e in self.edges.items():
            if child != e.child:
                raise GraphError(f"edge stored under {child!r} has child {e.child!r}")
            if child == FLOOR_ID:
                raise GraphError("the floor has a parent edge")
            if child not in self.nodes:
                raise GraphError(f"edge child {child!r} is not a node")
            if e.parent not in self.nodes:
                raise GraphError(f"edge {child!r} -> {e.parent!r}: parent is not a node")
        missing = [n for n in self.object_ids() if n not in self.edges]
        if missing:
            raise GraphError(f"nodes without a parent edge: {sorted(missing)[:5]}")
        # Every node reaches the floor: walk each chain once, memoising settled nodes.
        settled = {FLOOR_ID}
        for start in self.object_ids():
            path: list[str] = []
            on_path: set[str] = set()
            cur = start
            while cur not in settled:
                if cur in on_path:
                    raise GraphError(f"cycle through {cur!r}")
                path.append(cur)
                on_path.add(cur)
                cur = self.edges[cur].parent
            settled.update(path)

    # ---- JSON -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        nodes = [self.nodes[FLOOR_ID]] + [
            self.nodes[n] for n in sorted(self.object_ids(), key=_id_order)
        ]
        edges = [self.edges[c] for c in sorted(self.edges, key=_id_order)]
        return {
            "schema": GRAPH_SCHEMA,
            "version": GRAPH_VERSION,
            "nodes": [n.to_dict() for n in nodes],
            "edges": [e.to_dict() for e in edges],
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent) + "\n"

    @classmethod
    def from_dict(cls, d: Any, origin: str = "scene graph") -> SceneGraph:
        if not isinstance(d, dict) or d.get("schema") != GRAPH_SCHEMA:
            raise GraphError(f"{origin}: not a {GRAPH_SCHEMA} document")
        version = d.get("version")
        if not isinstance(version, int) or version > GRAPH_VERSION:
            raise GraphError(
                f"{origin}: scene graph version {version!r} is newer than this dovsg reads "
                f"({GRAPH_VERSION})"
            )
        try:
            nodes = [Node.from_dict(n) for n in d["nodes"]]
            edges = [Edge.from_dict(e) for e in d["edges"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise GraphError(f"{origin}: malformed node or edge ({exc})") from None
        g = cls({n.id: n for n in nodes})
        for e in edges:
            if e.child in g.edges:
                raise GraphError(f"{origin}: node {e.child!r} has two parent edges")
            g.edges[e.child] = e
        return g

    @classmethod
    def from_json(cls, text: str, origin: str = "scene graph") -> SceneGraph:
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as exc:
            raise GraphError(f"{origin}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
        return cls.from_dict(doc, origin)

    @classmethod
    def read(cls, path: str | Path) -> SceneGraph:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise GraphError(f"{path}: cannot read ({exc.strerror})") from None
        return cls.from_json(text, str(path))

    def relation_counts(self) -> dict[str, int]:
        out = {r.value: 0 for r in Relation}
        for e in self.edges.values():
            out[e.relation.value] += 1
        return out


def _id_order(nid: str) -> tuple[str, int, str]:
    """Sort o2 before o10: alphabetic prefix, then the number."""
    head = nid.rstrip("0123456789")
    tail = nid[len(head) :]
    return (head, int(tail) if tail else -1, nid)
