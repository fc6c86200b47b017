"""Scores of the long-term benchmark: per episode (from the memory and the simulator's truth)
and aggregated over episode logs (pure: logs in, rates out).

**SGA** (local scene graph accuracy, issue 7's definition, scored by
:func:`dovsg.eval.local_sga.local_sga`) on the memory at the end of task 1 against the
ground-truth graph right after the person's change: the focus is every object of the change
(``change.json``, side effects included) plus every object whose true parent the change altered,
minus task 1's object (the robot moved it itself). Map nodes are matched to ground-truth nodes
one-to-one by 3-D box IoU (:func:`dovsg.eval.relations.match_by_boxes`, IoU >=
:data:`MATCH_MIN_IOU`; the scene graph nodes carry the boxes, so no rendering is needed).

**SCDA** (:mod:`dovsg.eval.change_detection`): ground-truth changes detected over ground-truth
changes. dovsg: the change reports of its updates during task 1; rebuild: a one-to-one diff of
the initial and the rebuilt map (:func:`map_diff`); static: null (it never looks for changes).
Changes the robot caused (task 1's object) are left out of both sides.

**Rates**: nav, pick, place = successes over attempts (an attempt is a subtask that was reached;
a task stops at its first failure), long-term = trials with both tasks successful over trials.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from dovsg.eval.change_detection import score_update
from dovsg.eval.relations import match_by_boxes
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject

MATCH_MIN_IOU = 0.25  # ours: mapped boxes on noisy depth are 1.5-2x the instance (issue 7)
DIFF_MAX_M = 3.0  # ours: a rebuild diff pairs same-label objects at most this far apart
SKILLS = ("nav", "pick", "place")
RATES = ("scda", "sga", "nav", "pick", "place", "longterm")


def local_sga(
    graph: SceneGraph,
    gt_before: dict[str, Any],
    gt_change: dict[str, Any],
    truth: Sequence[dict[str, Any]],
    robot_object: str | None = None,
) -> tuple[int, list[str], list[dict[str, Any]]]:
    """(1 or 0, focus objects, errors) by :func:`dovsg.eval.local_sga.local_sga`, with map
    nodes matched one-to-one to the post-change truth by box IoU."""
    from dovsg.eval.local_sga import local_sga as score

    before = SceneGraph.from_dict(gt_before, "ground truth before the change")
    after = SceneGraph.from_dict(gt_change, "ground truth after the change")
    match = match_by_boxes(graph, after, MATCH_MIN_IOU)
    changed = {str(t["object"]) for t in truth} - {robot_object}
    res = score(graph, match, before, after, changed)
    return res.score, res.focus, res.errors


def map_diff(
    old: Iterable[MapObject], new: Iterable[MapObject], moved_min_m: float
) -> list[dict[str, Any]]:
    """Changes between two independently built maps: a one-to-one assignment of same-label
    objects by centroid distance (Hungarian); unpaired new = appeared, unpaired old = removed,
    paired and shifted more than ``moved_min_m`` = moved. Ids are prefixed ``old:`` / ``new:``."""
    a = [o for o in old if len(o.voxels)]
    b = [o for o in new if len(o.voxels)]
    pairs: list[tuple[int, int]] = []
    if a and b:
        ca = np.array([o.centroid() for o in a])
        cb = np.array([o.centroid() for o in b])
        cost = np.linalg.norm(ca[:, None] - cb[None], axis=2)
        same = np.array([[x.label == y.label for y in b] for x in a])
        big = 1e6
        cost = np.where(same & (cost <= DIFF_MAX_M), cost, big)
        rows, cols = linear_sum_assignment(cost)
        pairs = [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if cost[r, c] < big]
    out = []
    paired_a = {r for r, _ in pairs}
    paired_b = {c for _, c in pairs}
    for r, c in pairs:
        shift = float(np.linalg.norm(a[r].centroid() - b[c].centroid()))
        if shift > moved_min_m:
            out.append({"object": f"new:{b[c].id}", "label": b[c].label, "kind": "moved"})
    out += [
        {"object": f"new:{o.id}", "label": o.label, "kind": "appeared"}
        for i, o in enumerate(b)
        if i not in paired_b
    ]
    out += [
        {"object": f"old:{o.id}", "label": o.label, "kind": "removed"}
        for i, o in enumerate(a)
        if i not in paired_a
    ]
    return out


def memory_scores(
    method: str,
    initial_objects: Iterable[MapObject],
    initial_graph: SceneGraph,
    objects: Iterable[MapObject],
    graph: SceneGraph,
    gt_before: dict[str, Any],
    gt_change: dict[str, Any],
    truth: list[dict[str, Any]],
    reports: list[dict[str, Any]],
    robot_object: str,
    moved_min_m: float = 0.03,
) -> dict[str, Any]:
    """SGA and the raw SCDA counts of one episode (see the module docstring)."""
    sga, focus, errors = local_sga(graph, gt_before, gt_change, truth, robot_object)
    out: dict[str, Any] = {"sga": sga, "sga_focus": focus, "sga_errors": errors[:20]}
    truth = [t for t in truth if t["object"] != robot_object]
    before = SceneGraph.from_dict(gt_before, "ground truth before the change")
    after = SceneGraph.from_dict(gt_change, "ground truth after the change")
    if method == "static":
        out["scda"] = None
        return out
    old = match_by_boxes(initial_graph, before, MATCH_MIN_IOU)
    new = match_by_boxes(graph, after, MATCH_MIN_IOU)
    if method == "dovsg":
        reported = [c for r in reports for c in r["changes"]]
        old_match, new_match = old, new
    else:
        reported = map_diff(initial_objects, objects, moved_min_m)
        old_match = {f"old:{k}": v for k, v in old.items()}
        new_match = {f"new:{k}": v for k, v in new.items()}
    robot_ids = {k for m in (old_match, new_match) for k, v in m.items() if v == robot_object}
    reported = [c for c in reported if c["object"] not in robot_ids]
    score = score_update(reported, truth, old_match, new_match)
    out["scda"] = {
        "truth": len(score.truth),
        "detected": len(score.detected),
        "false": len(score.false),
        "missed": [list(m) for m in score.missed],
    }
    return out


def skill_counts(tasks: Sequence[dict[str, Any]]) -> dict[str, list[int]]:
    """[successes, attempts] per skill over the steps of the tasks."""
    out = {k: [0, 0] for k in SKILLS}
    for t in tasks:
        for step in t["steps"]:
            out[step["skill"]][1] += 1
            out[step["skill"]][0] += int(bool(step["ok"]))
    return out


def _ratio(num: int, den: int) -> float | None:
    return num / den if den else None


def aggregate(
    logs: Sequence[dict[str, Any]], levels: Sequence[str], methods: Sequence[str]
) -> dict[str, Any]:
    """``levels.<level>.<method>.<rate>`` (+ counts), ``overall.<method>``, ``efficiency``."""
    levels_out: dict[str, Any] = {}
    overall: dict[str, Any] = {}
    for m in methods:
        mine = [g for g in logs if g["method"] == m]
        for lv in [*levels, None]:
            sel = [g for g in mine if lv is None or g["level"] == lv]
            counts = {k: [0, 0] for k in SKILLS}
            for g in sel:
                for k in SKILLS:
                    counts[k][0] += g["skills"][k][0]
                    counts[k][1] += g["skills"][k][1]
            scores = [g.get("scores_after_task1") or {} for g in sel]
            scda = [s["scda"] for s in scores if s.get("scda") is not None]
            sga = [s["sga"] for s in scores if s.get("sga") is not None]
            wins = sum(1 for g in sel if g["longterm"])
            entry = {
                "scda": None
                if m == "static" or not scda
                else _ratio(sum(s["detected"] for s in scda), sum(s["truth"] for s in scda)),
                "sga": float(np.mean(sga)) if sga else None,
                **{k: _ratio(*counts[k]) for k in SKILLS},
                # no trial run: 0 of 0 counts as 0 so that the key is never null
                "longterm": wins / len(sel) if sel else 0.0,
                "counts": {
                    **{k: counts[k] for k in SKILLS},
                    "longterm": [wins, len(sel)],
                    "scda": [sum(s["detected"] for s in scda), sum(s["truth"] for s in scda)],
                    "sga": [int(sum(sga)), len(sga)],
                },
                "trials": len(sel),
            }
            if lv is None:
                overall[m] = entry
            else:
                levels_out.setdefault(lv, {})[m] = entry
    return {"levels": levels_out, "overall": overall, "efficiency": efficiency(logs, methods)}


def _rebuild_full(logs: Sequence[dict[str, Any]]) -> dict[str, float]:
    full = [g["rebuild"] for g in logs if "with_index_and_store_s" in g.get("rebuild", {})]
    if not full:
        return {}
    return {
        "with_index_and_store_s": float(np.mean([r["with_index_and_store_s"] for r in full])),
        "with_index_and_store_cpu_s": float(
            np.mean([r["with_index_and_store_cpu_s"] for r in full])
        ),
    }


def efficiency(logs: Sequence[dict[str, Any]], methods: Sequence[str]) -> dict[str, Any]:
    """Per method: mean map bytes at the end of an episode, mean seconds per memory update
    (dovsg: one local update per observation; rebuild: one full re-map per trial; static:
    null, it never updates), in wall and in CPU seconds, and how many updates that mean is
    over. Wall time grows with the load the other workers put on the machine, CPU time
    does not: the ratio of CPU times is the one that reproduces from run to run."""
    out: dict[str, Any] = {}
    for m in methods:
        mine = [g for g in logs if g["method"] == m]
        ups = [s for g in mine for s in g.get("update_s", [])]
        cpu = [s for g in mine for s in g.get("update_cpu_s", [])]
        per_trial = [sum(g.get("update_s", [])) for g in mine]
        out[m] = {
            "memory_bytes": int(np.mean([g["memory_bytes"] for g in mine])) if mine else None,
            "update_s": float(np.mean(ups)) if ups else None,
            "update_s_per_trial": float(np.mean(per_trial)) if mine and ups else None,
            "update_cpu_s": float(np.mean(cpu)) if cpu else None,
            # the rebuild with its relocalisation index and store write (not like for like)
            **_rebuild_full(mine),
            "updates": len(ups),
            "episodes": len(mine),
        }
    return out


__all__ = [
    "MATCH_MIN_IOU",
    "RATES",
    "aggregate",
    "efficiency",
    "local_sga",
    "map_diff",
    "memory_scores",
    "skill_counts",
]
