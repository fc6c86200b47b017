from __future__ import annotations

import numpy as np

from dovsg.config import Config
from dovsg.eval.relations import (
    edge_failures,
    match_by_boxes,
    matched_edge_scores,
    pooled,
    relation_scores,
    wrong_edges,
)
from dovsg.eval.relations_bench import score_layouts, truth_graph
from dovsg.eval.relations_speed import measure_speed
from dovsg.graph import SceneGraph, build_graph
from dovsg.graph.layouts import kitchen
from dovsg.graph.scene_graph import Node
from dovsg.types import Edge, Relation


def test_scores_on_renamed_graph_with_one_error() -> None:
    layout = kitchen()
    pred = build_graph(layout.objects)
    # the ground truth uses other ids and has the mug on the tray instead of the table
    rename = {oid: f"body:{i}" for i, oid in enumerate(pred.object_ids())}
    gt_nodes = {
        rename[n]: Node(
            rename[n], pred.nodes[n].label, None, pred.nodes[n].bbox_min, pred.nodes[n].bbox_max
        )
        for n in pred.object_ids()
    }
    gt_edges = {
        rename[c]: Edge(rename[c], rename.get(e.parent, e.parent), e.relation)
        for c, e in pred.edges.items()
    }
    gt_edges[rename["mug"]] = Edge(rename["mug"], rename["tray"], Relation.ON)
    gt = SceneGraph(gt_nodes, gt_edges)
    match = match_by_boxes(pred, gt)
    assert match == rename
    s = relation_scores(pred, gt, match)
    n_on = s["on"]["n_pred"]
    assert s["on"]["tp"] == n_on - 1 and s["on"]["precision"] == (n_on - 1) / n_on
    assert s["belong"]["precision"] == 1.0 and s["inside"]["recall"] == 1.0
    errs = wrong_edges(pred, gt, match)
    assert [e["child"] for e in errs] == ["mug"]
    # an unmatched ground-truth node counts as a miss
    del match["apple"]
    assert relation_scores(pred, gt, match)["inside"]["recall"] == 2 / 3
    p = pooled([s, s])
    assert p["on"]["tp"] == 2 * s["on"]["tp"] and p["on"]["precision"] == s["on"]["precision"]


def test_layout_benchmark_and_speed_rows() -> None:
    cfg = Config()
    res = score_layouts(cfg, 2, seed=1)
    assert all(res["scores"][r]["precision"] == 1.0 for r in ("on", "belong", "inside"))
    assert res["errors"] == []
    rows = measure_speed(cfg, [20], seed=0, changes=2)
    assert (
        rows[0]["objects"] == 20 and rows[0]["full_build_s"] > 0 and rows[0]["local_update_s"] > 0
    )
    g = truth_graph(kitchen())
    g.validate()
    assert np.isclose(len(g), 19)


def _tiny(edges: dict[str, tuple[str, Relation]]) -> SceneGraph:
    ids = {"floor", *edges, *(p for p, _ in edges.values())}
    return SceneGraph(
        {n: Node(n, n) for n in ids}, {c: Edge(c, p, r, "t") for c, (p, r) in edges.items()}
    )


def test_matched_edge_scores_and_failure_causes_separate_matching_from_rules() -> None:
    on, belong = Relation.ON, Relation.BELONG
    gt = _tiny(
        {
            "table": ("floor", on),
            "cup": ("table", on),
            "mug": ("table", on),
            "cab": ("floor", on),
            "drawer": ("cab", belong),
            "handle": ("drawer", belong),
        }
    )
    # o5 (the drawer) is unmatched; the mug's map object sits on the floor (a rule error);
    # o9 is a fragment matching nothing
    pred = _tiny(
        {
            "o1": ("floor", on),
            "o2": ("o1", on),
            "o3": ("floor", on),
            "o4": ("floor", on),
            "o5": ("o4", belong),
            "o6": ("o5", belong),
            "o9": ("o1", on),
        }
    )
    match = {"o1": "table", "o2": "cup", "o3": "mug", "o4": "cab", "o6": "handle"}
    head = relation_scores(pred, gt, match)
    assert (head["on"]["tp"], head["on"]["n_pred"], head["on"]["n_gt"]) == (3, 5, 4)
    assert (head["belong"]["tp"], head["belong"]["n_pred"], head["belong"]["n_gt"]) == (0, 2, 2)
    diag = matched_edge_scores(pred, gt, match)
    # only the mug's rule error is left on `on`; no belong edge has both ends matched
    assert (diag["on"]["tp"], diag["on"]["n_pred"], diag["on"]["n_gt"]) == (3, 4, 4)
    assert diag["belong"]["n_pred"] == 0 and diag["belong"]["n_gt"] == 0
    f = edge_failures(pred, gt, match)
    assert f["wrong"] == {"child unmatched": 2, "parent unmatched": 1, "rule": 1}
    assert f["missed"] == {"child unmatched": 1, "parent unmatched": 1, "rule": 1}
