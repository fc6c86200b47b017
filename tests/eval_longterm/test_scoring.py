"""Scoring and aggregation on synthetic logs, graphs and maps."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from dovsg.eval.longterm.report import markdown, results_document, targets
from dovsg.eval.longterm.scoring import (
    aggregate,
    local_sga,
    map_diff,
    memory_scores,
    skill_counts,
)
from dovsg.geometry.voxels import VoxelSet
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject


def _step(skill: str, ok: bool) -> dict[str, Any]:
    return {"skill": skill, "ok": ok, "action": skill, "attempts": []}


def _log(
    level: str, method: str, steps: list[tuple[str, bool]], longterm: bool, **kw: Any
) -> dict[str, Any]:
    tasks = [{"task": 1, "ok": longterm, "steps": [_step(s, ok) for s, ok in steps]}]
    return {
        "trial": f"kitchen-s0/{level}-{kw.get('k', 0)}",
        "level": level,
        "method": method,
        "tasks": tasks,
        "skills": skill_counts(tasks),
        "longterm": longterm,
        "update_s": kw.get("update_s", []),
        "update_cpu_s": kw.get("update_cpu_s", []),
        "memory_bytes": kw.get("memory_bytes", 100),
        "scores_after_task1": kw.get("scores"),
    }


def test_skill_counts_are_successes_over_reached_steps() -> None:
    tasks = [
        {"steps": [_step("nav", True), _step("pick", False)]},
        {
            "steps": [
                _step("nav", True),
                _step("pick", True),
                _step("nav", True),
                _step("place", True),
            ]
        },
    ]
    assert skill_counts(tasks) == {"nav": [3, 3], "pick": [1, 2], "place": [1, 1]}


def test_aggregate_rates_counts_and_never_null_longterm() -> None:
    full = [("nav", True), ("pick", True), ("nav", True), ("place", True)]
    rebuild = _log(
        "minor",
        "rebuild",
        full,
        True,
        update_s=[60.0],
        update_cpu_s=[19.0],
        scores={"sga": 1, "scda": {"truth": 2, "detected": 2, "false": 5}},
    )
    rebuild["rebuild"] = {"with_index_and_store_s": 300.0, "with_index_and_store_cpu_s": 90.0}
    logs = [
        _log("minor", "dovsg", full, True, update_s=[1.0, 3.0], update_cpu_s=[0.5, 1.5],
             scores={"sga": 1, "scda": {"truth": 2, "detected": 1, "false": 0}}),
        _log("minor", "dovsg", [("nav", True), ("pick", False)], False, k=1, update_s=[2.0],
             update_cpu_s=[1.0],
             scores={"sga": 0, "scda": {"truth": 1, "detected": 1, "false": 3}}),
        _log("minor", "static", [("nav", False)], False, scores={"sga": 0, "scda": None}),
        rebuild,
    ]  # fmt: skip
    agg = aggregate(logs, ["minor", "positional"], ["dovsg", "static", "rebuild"])
    d = agg["levels"]["minor"]["dovsg"]
    assert d["nav"] == 1.0 and d["pick"] == 0.5 and d["place"] == 1.0
    assert d["longterm"] == 0.5 and d["sga"] == 0.5
    assert d["scda"] == pytest.approx(2 / 3)
    assert d["counts"]["pick"] == [1, 2] and d["counts"]["longterm"] == [1, 2]
    s = agg["levels"]["minor"]["static"]
    assert s["scda"] is None and s["nav"] == 0.0 and s["pick"] is None and s["longterm"] == 0.0
    # a level with no trial still has a number for long-term (0 of 0), never null
    assert agg["levels"]["positional"]["dovsg"]["longterm"] == 0.0
    assert agg["levels"]["positional"]["dovsg"]["trials"] == 0
    eff = agg["efficiency"]
    assert eff["dovsg"]["update_s"] == pytest.approx(2.0)
    assert eff["dovsg"]["update_s_per_trial"] == pytest.approx(3.0)
    assert eff["static"]["update_s"] is None and eff["rebuild"]["update_s"] == 60.0
    t = targets(agg["levels"], agg["overall"], eff)
    assert t["update_speedup_vs_rebuild"] == pytest.approx(30.0)
    assert t["update_20x_below_rebuild"] is True
    # CPU seconds are averaged and compared on their own: 19 s / 1 s is under 20x
    assert eff["dovsg"]["update_cpu_s"] == pytest.approx(1.0)
    assert eff["static"]["update_cpu_s"] is None
    assert t["update_speedup_vs_rebuild_cpu"] == pytest.approx(19.0)
    assert t["update_20x_below_rebuild_cpu"] is False
    # the rebuild with its index and store write is reported beside, never in the ratio
    assert eff["rebuild"]["with_index_and_store_cpu_s"] == 90.0
    assert "with_index_and_store_s" not in eff["dovsg"]
    assert t["longterm_2x_static_minor"] is True  # 0.5 vs 0.0
    assert t["longterm_overall_above_35pct"] is True


def test_document_and_markdown_shape() -> None:
    logs = [_log("minor", m, [("nav", True)], False) for m in ("dovsg", "static", "rebuild")]
    run = {
        "logs": logs,
        "rooms_info": [],
        "failed_rooms": {},
        "wall_s": 1.0,
        "episodes": {"planned": 3, "ran": 3, "reused": 0, "not_started": 0, "errors": 0,
                     "no_trial_drawn": 0},
    }  # fmt: skip
    methods = ["dovsg", "static", "rebuild"]
    doc = results_document(run, ["minor"], methods, {})
    for m in methods:
        assert set(doc["levels"]["minor"][m]) >= {"scda", "sga", "nav", "pick", "place", "longterm"}
        assert set(doc["efficiency"][m]) >= {"memory_bytes", "update_s"}
    assert doc["trials"]["per_level"] == {"minor": 1}
    md = markdown(doc, methods)
    assert "| minor | dovsg |" in md and "Efficiency" in md


def _obj(oid: str, label: str, centre: tuple[float, float, float], half: float = 0.02) -> MapObject:
    g = np.arange(-half, half + 1e-9, 0.01)
    pts = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) + np.asarray(centre)
    return MapObject(oid, label, VoxelSet.from_points(pts, size=0.01))


def test_map_diff_one_to_one() -> None:
    old = [_obj("o1", "cup", (0, 0, 1)), _obj("o2", "cup", (1, 0, 1)), _obj("o3", "jar", (2, 0, 1))]
    new = [
        _obj("o9", "cup", (0.0, 0.0, 1.0)),  # unchanged
        _obj("o8", "cup", (1.5, 0.0, 1.0)),  # moved 0.5 m
        _obj("o7", "plate", (3.0, 0.0, 1.0)),  # new
    ]
    got = {(c["object"], c["kind"]) for c in map_diff(old, new, 0.03)}
    assert got == {("new:o8", "moved"), ("new:o7", "appeared"), ("old:o3", "removed")}


def _graph(
    nodes: list[tuple[str, str, list[float], list[float]]], edges: list[tuple[str, str, str]]
) -> dict[str, Any]:
    return {
        "schema": "dovsg.scene_graph",
        "version": 1,
        "nodes": [{"id": "floor", "label": "floor"}]
        + [{"id": i, "label": lab, "bbox_min": lo, "bbox_max": hi} for i, lab, lo, hi in nodes],
        "edges": [{"child": c, "parent": p, "relation": r} for c, p, r in edges],
    }


TABLE = ("t", "table", [0.0, 0.0, 0.0], [1.0, 1.0, 0.75])
SHELF = ("s", "shelf", [2.0, 0.0, 0.0], [3.0, 0.5, 1.0])


def test_local_sga_on_box_matched_maps() -> None:
    cup_on_table = ("c", "cup", [0.4, 0.4, 0.75], [0.5, 0.5, 0.85])
    cup_on_shelf = ("c", "cup", [2.4, 0.2, 1.0], [2.5, 0.3, 1.1])
    base = [("t", "floor", "on"), ("s", "floor", "on")]
    before = _graph([TABLE, SHELF, cup_on_table], [*base, ("c", "t", "on")])
    after = _graph([TABLE, SHELF, cup_on_shelf], [*base, ("c", "s", "on")])
    truth = [{"object": "c", "kind": "moved"}]

    def mapped(cup: tuple[Any, ...], parent: str) -> SceneGraph:
        nodes = [("m1", "table", *TABLE[2:]), ("m2", "shelf", *SHELF[2:]), ("m3", "cup", *cup[2:])]
        edges = [("m1", "floor", "on"), ("m2", "floor", "on"), ("m3", parent, "on")]
        return SceneGraph.from_dict(_graph(nodes, edges))

    score, focus, errors = local_sga(mapped(cup_on_shelf, "m2"), before, after, truth)
    assert (score, focus, errors) == (1, ["c"], [])
    # a stale map (the cup still on the table): its box matches nothing, the cup is not mapped
    score, _, errors = local_sga(mapped(cup_on_table, "m1"), before, after, truth)
    assert score == 0 and errors[0]["error"] == "not mapped"
    # right place, wrong parent
    assert local_sga(mapped(cup_on_shelf, "m1"), before, after, truth)[0] == 0


def test_memory_scores_static_has_no_scda_and_robot_changes_are_left_out() -> None:
    before = _graph([TABLE, SHELF], [("t", "floor", "on"), ("s", "floor", "on")])
    g = SceneGraph.from_dict(before)
    objs = [_obj("m1", "table", (0.5, 0.5, 0.7), 0.05)]
    out = memory_scores("static", objs, g, objs, g, before, before, [], [], "x")
    assert out["scda"] is None and out["sga"] == 1
    rep = [{"changes": [{"object": "o5", "label": "cup", "kind": "moved"}]}]
    out = memory_scores("dovsg", objs, g, objs, g, before, before,
                        [{"object": "x", "kind": "moved"}], rep, "x")  # fmt: skip
    assert out["scda"]["truth"] == 0  # the only true change was the robot's own
