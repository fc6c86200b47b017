"""Text exports of a scene graph: GraphML, Graphviz DOT and an indented tree (strings, no I/O)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from dovsg.graph.scene_graph import SceneGraph
from dovsg.types import FLOOR_ID

_GRAPHML_NS = "http://graphml.graphdrawing.org/xmlns"
_NODE_KEYS = [
    ("label", "string"),
    ("is_part", "boolean"),
    ("x", "double"),
    ("y", "double"),
    ("z", "double"),
]
_EDGE_KEYS = [("relation", "string"), ("rule", "string"), ("version", "int")]


def to_graphml(graph: SceneGraph) -> str:
    """GraphML (directed child -> parent edges) readable by networkx, yEd, Gephi."""
    ET.register_namespace("", _GRAPHML_NS)
    root = ET.Element(f"{{{_GRAPHML_NS}}}graphml")
    for name, kind in _NODE_KEYS:
        ET.SubElement(
            root,
            f"{{{_GRAPHML_NS}}}key",
            id=f"n_{name}",
            attrib={"for": "node", "attr.name": name, "attr.type": kind},
        )
    for name, kind in _EDGE_KEYS:
        ET.SubElement(
            root,
            f"{{{_GRAPHML_NS}}}key",
            id=f"e_{name}",
            attrib={"for": "edge", "attr.name": name, "attr.type": kind},
        )
    g = ET.SubElement(root, f"{{{_GRAPHML_NS}}}graph", id="scene", edgedefault="directed")
    doc = graph.to_dict()
    for n in doc["nodes"]:
        el = ET.SubElement(g, f"{{{_GRAPHML_NS}}}node", id=n["id"])
        values = {"label": n["label"], "is_part": str(bool(n.get("is_part", False))).lower()}
        if n.get("centroid") is not None:
            values.update(
                zip(("x", "y", "z"), (repr(float(v)) for v in n["centroid"]), strict=True)
            )
        for name, _ in _NODE_KEYS:
            if name in values:
                ET.SubElement(el, f"{{{_GRAPHML_NS}}}data", key=f"n_{name}").text = values[name]
    for i, e in enumerate(doc["edges"]):
        el = ET.SubElement(
            g, f"{{{_GRAPHML_NS}}}edge", id=f"e{i}", source=e["child"], target=e["parent"]
        )
        values = {
            "relation": e["relation"],
            "rule": e["provenance"]["rule"],
            "version": str(e["provenance"]["version"]),
        }
        for name, _ in _EDGE_KEYS:
            ET.SubElement(el, f"{{{_GRAPHML_NS}}}data", key=f"e_{name}").text = values[name]
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def _dot_id(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def to_dot(graph: SceneGraph) -> str:
    """Graphviz DOT, parents above children (edges drawn parent -> child, labelled)."""
    lines = ["digraph scene {", "  rankdir=TB;", "  node [shape=box, fontsize=10];"]
    for nid in [FLOOR_ID, *sorted(graph.object_ids())]:
        n = graph.nodes[nid]
        shape = ", shape=ellipse" if nid == FLOOR_ID else (", style=dashed" if n.is_part else "")
        text = "floor" if nid == FLOOR_ID else f"{n.label} ({nid})"
        lines.append(f"  {_dot_id(nid)} [label={_dot_id(text)}{shape}];")
    for child in sorted(graph.edges):
        e = graph.edges[child]
        lines.append(
            f"  {_dot_id(e.parent)} -> {_dot_id(child)} [label={_dot_id(e.relation.value)}];"
        )
    lines.append("}")
    return "\n".join(lines) + "\n"


def tree_lines(graph: SceneGraph) -> list[str]:
    """The tree as indented lines: ``  on  mug (o12)`` under its parent."""
    children = graph.children_index()
    out = ["floor"]

    def walk(nid: str, depth: int) -> None:
        for c in children.get(nid, []):
            n = graph.nodes[c]
            e = graph.edges[c]
            out.append(f"{'  ' * depth}{e.relation.value:<6} {n.label} ({c})")
            walk(c, depth + 1)

    walk(FLOOR_ID, 1)
    return out
