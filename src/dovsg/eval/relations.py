"""Relation precision and recall of a scene graph against a ground-truth graph (issue 7, item 6).

Nodes of the two graphs are matched one-to-one first (their ids differ: ``o12`` vs ``body:7``):
by id when the predicted graph was built on ground-truth objects, else by Hungarian assignment
maximising 3-D box IoU (pairs below ``min_iou`` stay unmatched). An edge is correct when its
child and parent both map to the ground-truth child and parent (the floor maps to the floor)
with the same relation. precision = correct / predicted edges of the relation, recall =
correct / ground-truth edges of the relation; ground-truth nodes without a match count as
misses, since their edges cannot be found.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from dovsg.graph.scene_graph import SceneGraph
from dovsg.types import FLOOR_ID, Relation

RELATIONS = tuple(r.value for r in Relation)


def match_by_boxes(pred: SceneGraph, gt: SceneGraph, min_iou: float = 0.25) -> dict[str, str]:
    """Predicted id -> ground-truth id, one-to-one, maximising 3-D bounding-box IoU."""
    p_ids = [n for n in pred.object_ids() if pred.nodes[n].bbox_min is not None]
    g_ids = [n for n in gt.object_ids() if gt.nodes[n].bbox_min is not None]
    if not p_ids or not g_ids:
        return {}

    def boxes(g: SceneGraph, ids: list[str]) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([g.nodes[i].bbox_min for i in ids], dtype=np.float64)
        hi = np.array([g.nodes[i].bbox_max for i in ids], dtype=np.float64)
        return lo, hi

    plo, phi = boxes(pred, p_ids)
    glo, ghi = boxes(gt, g_ids)
    inter = np.prod(
        np.clip(np.minimum(phi[:, None], ghi[None]) - np.maximum(plo[:, None], glo[None]), 0, None),
        axis=2,
    )
    vol_p = np.prod(phi - plo, axis=1)[:, None]
    vol_g = np.prod(ghi - glo, axis=1)[None, :]
    iou = inter / np.maximum(vol_p + vol_g - inter, 1e-12)
    rows, cols = linear_sum_assignment(-iou)
    return {p_ids[r]: g_ids[c] for r, c in zip(rows, cols, strict=True) if iou[r, c] >= min_iou}


def relation_scores(
    pred: SceneGraph, gt: SceneGraph, matching: Mapping[str, str] | None = None
) -> dict[str, dict[str, Any]]:
    """``{"on"|"belong"|"inside": {"precision", "recall", "tp", "n_pred", "n_gt"}}``."""
    if matching is None:
        matching = {n: n for n in pred.object_ids() if n in gt.nodes}
    to_gt = {**matching, FLOOR_ID: FLOOR_ID}
    gt_edges = {(e.child, e.parent, e.relation.value) for e in gt.edges.values()}
    out: dict[str, dict[str, Any]] = {}
    for rel in RELATIONS:
        pred_r = [e for e in pred.edges.values() if e.relation.value == rel]
        n_gt = sum(1 for e in gt_edges if e[2] == rel)
        tp = sum(1 for e in pred_r if (to_gt.get(e.child), to_gt.get(e.parent), rel) in gt_edges)
        out[rel] = {
            "precision": tp / len(pred_r) if pred_r else None,
            "recall": tp / n_gt if n_gt else None,
            "tp": tp,
            "n_pred": len(pred_r),
            "n_gt": n_gt,
        }
    return out


def pooled(scores: list[dict[str, dict[str, Any]]]) -> dict[str, dict[str, Any]]:
    """Micro-average several scene's scores (sums of tp, predictions and truths)."""
    out: dict[str, dict[str, Any]] = {}
    for rel in RELATIONS:
        tp = sum(s[rel]["tp"] for s in scores)
        n_pred = sum(s[rel]["n_pred"] for s in scores)
        n_gt = sum(s[rel]["n_gt"] for s in scores)
        out[rel] = {
            "precision": tp / n_pred if n_pred else None,
            "recall": tp / n_gt if n_gt else None,
            "tp": tp,
            "n_pred": n_pred,
            "n_gt": n_gt,
        }
    return out


def wrong_edges(
    pred: SceneGraph, gt: SceneGraph, matching: Mapping[str, str] | None = None
) -> list[dict[str, Any]]:
    """Predicted edges that are not in the ground truth (for the benchmark's error list)."""
    if matching is None:
        matching = {n: n for n in pred.object_ids() if n in gt.nodes}
    to_gt = {**matching, FLOOR_ID: FLOOR_ID}
    gt_edges = {e.child: (e.parent, e.relation.value) for e in gt.edges.values()}
    out = []
    for e in pred.edges.values():
        child = to_gt.get(e.child)
        want = gt_edges.get(child) if child else None
        got = (to_gt.get(e.parent), e.relation.value)
        if want != got:
            out.append(
                {
                    "child": e.child,
                    "label": pred.nodes[e.child].label,
                    "predicted": [e.parent, e.relation.value, e.rule],
                    "truth": list(want) if want else None,
                }
            )
    return out


def matched_edge_scores(
    pred: SceneGraph, gt: SceneGraph, matching: Mapping[str, str]
) -> dict[str, dict[str, Any]]:
    """Relation scores on the edges whose both ends are matched (a diagnostic of the rules).

    A predicted edge counts when its child and parent are matched (or the parent is the floor);
    a ground-truth edge when its child and parent have a matched map object. What is left
    judges only the rules: a matching failure (an oversized or split map object, a missed
    instance) drops the edge from both sides instead of counting as a miss.
    """
    matched_gt = set(matching.values()) | {FLOOR_ID}
    pred_m = SceneGraph(
        pred.nodes,
        {
            c: e
            for c, e in pred.edges.items()
            if c in matching and (e.parent == FLOOR_ID or e.parent in matching)
        },
    )
    gt_m = SceneGraph(
        gt.nodes,
        {c: e for c, e in gt.edges.items() if c in matched_gt and e.parent in matched_gt},
    )
    return relation_scores(pred_m, gt_m, matching)


def edge_failures(
    pred: SceneGraph, gt: SceneGraph, matching: Mapping[str, str]
) -> dict[str, dict[str, int]]:
    """Why edges are wrong or missed, counted per cause.

    ``wrong`` (predicted edges not in the truth): ``child unmatched`` (the map object matches no
    instance), ``parent unmatched``, ``rule`` (both ends matched, wrong parent or relation).
    ``missed`` (true edges not predicted): ``child unmatched`` (no map object matches the
    instance), ``parent unmatched``, ``rule``.
    """
    to_gt = {**matching, FLOOR_ID: FLOOR_ID}
    from_gt = {g: p for p, g in to_gt.items()}
    gt_edges = {(e.child, e.parent, e.relation.value) for e in gt.edges.values()}
    wrong = {"child unmatched": 0, "parent unmatched": 0, "rule": 0}
    for e in pred.edges.values():
        key = (to_gt.get(e.child), to_gt.get(e.parent), e.relation.value)
        if key in gt_edges:
            continue
        if e.child not in matching:
            wrong["child unmatched"] += 1
        elif e.parent not in to_gt:
            wrong["parent unmatched"] += 1
        else:
            wrong["rule"] += 1
    missed = {"child unmatched": 0, "parent unmatched": 0, "rule": 0}
    for e in gt.edges.values():
        child, parent = from_gt.get(e.child), from_gt.get(e.parent)
        if child is None:
            missed["child unmatched"] += 1
        elif parent is None:
            missed["parent unmatched"] += 1
        else:
            got = pred.edges.get(child)
            if got is None or (got.parent, got.relation) != (parent, e.relation):
                missed["rule"] += 1
    return {"wrong": wrong, "missed": missed}
