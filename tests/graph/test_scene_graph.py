from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from dovsg.graph import GraphError, SceneGraph, build_graph
from dovsg.graph.export import to_dot, to_graphml, tree_lines
from dovsg.graph.layouts import kitchen
from dovsg.types import Edge, Relation


@pytest.fixture(scope="module")
def graph() -> SceneGraph:
    return build_graph(kitchen().objects, version=2)


def test_json_round_trip_matches_formats_md(graph: SceneGraph) -> None:
    doc = graph.to_dict()
    assert doc["schema"] == "dovsg.scene_graph" and doc["version"] == 1
    assert doc["nodes"][0] == {"id": "floor", "label": "floor"}
    mug = next(n for n in doc["nodes"] if n["id"] == "mug")
    # formats.md's keys, plus base_z (documented in docs/format.md): no stray voxels here
    assert set(mug) == {"id", "label", "centroid", "bbox_min", "bbox_max", "is_part", "base_z"}
    assert mug["base_z"] == pytest.approx(mug["bbox_min"][2])
    edge = next(e for e in doc["edges"] if e["child"] == "mug")
    assert edge == {
        "child": "mug",
        "parent": "table",
        "relation": "on",
        "provenance": {"rule": "support", "version": 2},
    }
    back = SceneGraph.from_json(graph.to_json())
    assert back.nodes == graph.nodes and back.edges == graph.edges


def test_validate_rejects_non_trees(graph: SceneGraph) -> None:
    g = graph.copy()
    g.edges["table"] = Edge("table", "mug", Relation.ON)
    with pytest.raises(GraphError, match="cycle"):
        g.validate()
    g = graph.copy()
    del g.edges["mug"]
    with pytest.raises(GraphError, match="without a parent"):
        g.validate()
    g = graph.copy()
    g.edges["mug"] = Edge("mug", "ghost", Relation.ON)
    with pytest.raises(GraphError, match="not a node"):
        g.validate()
    with pytest.raises(GraphError, match="newer"):
        SceneGraph.from_dict(
            {"schema": "dovsg.scene_graph", "version": 2, "nodes": [], "edges": []}
        )
    with pytest.raises(GraphError, match="not valid JSON"):
        SceneGraph.from_json("{oops")


def test_graphml_and_dot(graph: SceneGraph) -> None:
    root = ET.fromstring(to_graphml(graph).split("\n", 1)[1])
    ns = {"g": "http://graphml.graphdrawing.org/xmlns"}
    assert len(root.findall(".//g:node", ns)) == len(graph) + 1
    edges = root.findall(".//g:edge", ns)
    assert len(edges) == len(graph.edges)
    mug = next(e for e in edges if e.get("source") == "mug")
    assert mug.get("target") == "table"
    dot = to_dot(graph)
    assert dot.startswith("digraph scene {") and '"table" -> "mug" [label="on"];' in dot


def test_tree_lines_indent_children(graph: SceneGraph) -> None:
    lines = tree_lines(graph)
    assert lines[0] == "floor"
    i = lines.index("  on     table (table)")
    assert "    on     mug (mug)" in lines[i:]
    assert "      belong handle (handle)" in lines
    assert len(lines) == len(graph) + 1
