from __future__ import annotations

import numpy as np

from dovsg.config import Config
from dovsg.eval.relations import match_by_boxes, pooled, relation_scores, wrong_edges
from dovsg.eval.relations_bench import measure_speed, score_layouts, truth_graph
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
