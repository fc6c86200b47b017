"""``dovsg bench relations``: relation quality and graph-building speed (issue 7, items 6-7).

Three parts, each reported separately:

- ``layouts``: procedural object layouts (:mod:`dovsg.graph.layouts`) whose relations are known
  by construction, with random sub-voxel offsets and random objects left out;
- ``gt_objects``: simulated rooms (:mod:`dovsg.sim`); each instance's voxels are its exact
  ground-truth masks lifted with noise-free rendered depth along the hand-held scan path, and
  the graph built on them is scored against the simulator's ground-truth graph. Instances no
  view saw have no voxels; ``gt_objects`` scores the observed ones (an edge counts when its
  child and its true parent were observed), ``gt_objects_all`` counts every unobserved one as
  a miss;
- ``speed``: full build and local update on tiled layouts of 50 / 200 / 1000 objects.

``mapped`` builds the graph on the mapper's objects (oracle perception with its realism noise,
noisy rendered depth) for the first ``mapped_rooms`` rooms; map objects are matched one-to-one
to instances (lifted with the same noisy depth, as in the mapping benchmark) by voxel IoU >= 0.5
(the mapping benchmark's matching) and unmatched instances count as misses. Diagnostics beside
it: ``mapped_iou25`` (the same at IoU >= 0.25), ``mapped_matched_edges`` (only edges whose
both ends are matched: what the rules get wrong, matching failures left out) and
``mapped_failures`` (wrong and missed edges counted by cause: child unmatched, parent
unmatched, rule).
``sga``: local scene-graph accuracy after a change and the memory update
(:mod:`dovsg.eval.local_sga`), per change level, on mapped objects: the trials of
``dovsg bench changes`` (one scan and oracle map per room, each trial one change observed from
the robot's stop, each update from the same initial memory), ``sga_trials`` per level.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.eval.benchio import markdown_table
from dovsg.eval.relations import (
    RELATIONS,
    edge_failures,
    matched_edge_scores,
    pooled,
    relation_scores,
    wrong_edges,
)
from dovsg.eval.relations_sga import local_sga_of_changes, score_local_sga
from dovsg.eval.relations_speed import measure_speed
from dovsg.graph import SceneGraph, build_graph
from dovsg.graph.layouts import Layout, kitchen
from dovsg.graph.scene_graph import Node
from dovsg.mapping.objects import MapObject
from dovsg.types import FLOOR_ID, Edge

log = logging.getLogger(__name__)

PAPER_SGA = {"minor": 0.8875, "appearance": 0.8486, "positional": 0.8372}

_DROPPABLE = ["mug", "pen", "rod", "lamp", "glass", "apple", "spoon", "cup", "book", "box"]


def truth_graph(layout: Layout) -> SceneGraph:
    nodes = {oid: Node(oid, o.label) for oid, o in layout.objects.items()}
    edges = {oid: Edge(oid, p, r, "construction") for oid, (p, r) in layout.truth.items()}
    return SceneGraph(nodes, edges)


def random_layout(rng: np.random.Generator, voxel: float) -> Layout:
    off = rng.uniform(0.0, voxel, size=2) + rng.integers(-50, 50, size=2) * voxel
    layout = kitchen(voxel, origin=(float(off[0]), float(off[1])))
    for name in rng.choice(_DROPPABLE, size=int(rng.integers(0, 4)), replace=False):
        layout.objects.pop(str(name))
        layout.truth.pop(str(name))
    return layout


def score_layouts(cfg: Config, n: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    scores, errors = [], []
    for _ in range(n):
        layout = random_layout(rng, cfg.voxel.size_m)
        pred = build_graph(layout.objects, cfg)
        truth = truth_graph(layout)
        scores.append(relation_scores(pred, truth))
        errors += wrong_edges(pred, truth)
    return {"scores": pooled(scores), "layouts": n, "errors": errors[:20]}


def observed_truth(gt: SceneGraph, observed: set[str]) -> SceneGraph:
    """The ground-truth graph restricted to observed instances (and edges between them)."""
    keep = observed | {FLOOR_ID}
    return SceneGraph(
        {n: gt.nodes[n] for n in gt.nodes if n in keep},
        {c: e for c, e in gt.edges.items() if c in keep and e.parent in keep},
    )


def _scored_subgraph(pred: SceneGraph, matching: dict[str, str], gt_obs: SceneGraph) -> SceneGraph:
    """Unmatched map objects' edges count (as wrong); matched ones where their truth scores."""
    return SceneGraph(
        pred.nodes,
        {c: e for c, e in pred.edges.items() if c not in matching or matching[c] in gt_obs.edges},
    )


def _mapped_graph_scores(
    cfg: Config,
    views: list[tuple[Any, Any]],
    records: dict[int, dict[str, Any]],
    gt_id: dict[int, str],
    gt: SceneGraph,
    seed: int,
) -> dict[str, Any] | None:
    """Map the room with the oracle perception on noisy depth; score its graph.

    The instances are lifted with the same noisy depth the mapper saw (as ``dovsg bench
    mapping`` does), so a map object and its instance cover the same space; lifting them with
    the noise-free depth instead made every thin surface (a drawer front, a handle) about twice
    as thick in the map as in the truth (voxel IoU 0.3-0.45: nothing matched).
    """
    try:
        from dovsg.eval.mapping_quality import ground_truth_instances, score_map
        from dovsg.mapping.run import map_frames
        from dovsg.perception.oracle import OraclePerception
        from dovsg.perception.text import build_text_encoder
        from dovsg.sim.noise import noisy_depth
    except ImportError as exc:
        log.warning("relations bench: mapped objects skipped (%s)", exc)
        return None
    from dataclasses import replace

    masks = [m for _, m in views]
    frames = [
        replace(
            f,
            depth=noisy_depth(
                f.depth, f.intrinsics.fx, cfg.sim, np.random.default_rng([seed, i, 99])
            ),
        )
        for i, (f, _) in enumerate(views)
    ]
    oracle = OraclePerception(
        records, lambda i: masks[i], cfg.perception, build_text_encoder(cfg.perception)
    )
    _, omap, _, _, _ = map_frames(frames, oracle.frame, cfg)
    pred = build_graph(omap, cfg)
    truth = ground_truth_instances(zip(frames, masks, strict=True), records, cfg)
    gt_obs = observed_truth(gt, {gt_id[t.instance] for t in truth if t.instance in gt_id})
    out: dict[str, Any] = {"objects": len(omap), "instances": len(truth)}
    for name, iou in (("", 0.5), ("_iou25", 0.25)):
        sm = score_map(omap, truth, iou_threshold=iou)
        matching = {oid: gt_id[iid] for oid, iid, _ in sm.matches if iid in gt_id}
        scored = _scored_subgraph(pred, matching, gt_obs)
        out[f"scores{name}"] = relation_scores(scored, gt_obs, matching)
        out[f"matched{name}"] = len(matching)
        if name:
            continue
        errs = wrong_edges(scored, gt_obs, matching)
        out["scores_matched_edges"] = matched_edge_scores(scored, gt_obs, matching)
        out["failures"] = edge_failures(scored, gt_obs, matching)
        out["exact_match"] = not errs and len(matching) == len(gt_obs) and len(pred) == len(gt_obs)
        out["errors"] = errs[:10]
    return out


def _sim_room(cfg: Config, room: str, seed: int, frames: int, mapped: bool) -> dict[str, Any]:
    from dovsg.eval.mapping_quality import ground_truth_instances
    from dovsg.sim.gt_graph import ground_truth_graph
    from dovsg.sim.render import render
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.trajectory import handheld_trajectory, scan_intrinsics
    from dovsg.types import RGBDFrame

    t0 = time.perf_counter()
    with generate_settled(room, seed, cfg) as world:
        gt = SceneGraph.from_dict(ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio))
        intr = scan_intrinsics(cfg.sim, None, None)
        views = []
        for i, pose in enumerate(handheld_trajectory(world.spec.room, frames, cfg.sim, seed)):
            v = render(world, pose, intr, cfg.sim.near_m, cfg.sim.far_m)
            views.append((RGBDFrame(v.rgb, v.depth, intr, pose, f"{i:06d}", i), v.instances))
        records = world.instance_records()
        gt_id = {i.instance_id: i.gt_id for i in world.instances}
    truth = ground_truth_instances(views, records, cfg)
    parts = {p.lower() for p in cfg.classes.parts}
    objects = {
        gt_id[t.instance]: MapObject(
            gt_id[t.instance], t.label, t.voxels, is_part=t.label.lower() in parts
        )
        for t in truth
        if t.instance in gt_id
    }
    pred = build_graph(objects, cfg)
    gt_obs = observed_truth(gt, set(objects))
    # only children whose true parent was observed can be scored on observed objects
    scored = SceneGraph(pred.nodes, {c: e for c, e in pred.edges.items() if c in gt_obs.edges})
    s_obs = relation_scores(scored, gt_obs)
    errs = wrong_edges(scored, gt_obs)
    m = _mapped_graph_scores(cfg, views, records, gt_id, gt, seed) if mapped else None
    return {
        "mapped": m,
        "room": room,
        "seed": seed,
        "gt_nodes": len(gt),
        "observed_nodes": len(objects),
        "scores_observed": s_obs,
        "scores_all": relation_scores(pred, gt),
        "exact_match": not errs and len(gt_obs.edges) == len(pred.edges),
        "errors": errs,
        "seconds": round(time.perf_counter() - t0, 2),
    }


def score_sim(
    cfg: Config, rooms: int, seed: int, frames: int, mapped_rooms: int = 0
) -> dict[str, Any] | None:
    try:
        from dovsg.eval.mapping_quality import ground_truth_instances  # noqa: F401
        from dovsg.sim import ROOM_TYPES
    except ImportError as exc:  # the simulator or the mapping metrics are not installed
        log.warning("relations bench: simulated rooms skipped (%s)", exc)
        return None
    out = []
    for r in range(rooms):
        room = ROOM_TYPES[r % len(ROOM_TYPES)]
        log.info("relations bench: simulated %s (seed %d)", room, seed + r)
        out.append(_sim_room(cfg, room, seed + r, frames, mapped=r < mapped_rooms))
    mapped = [r["mapped"] for r in out if r.get("mapped")]
    return {
        "mapped": pooled([m["scores"] for m in mapped]) if mapped else None,
        "mapped_iou25": pooled([m["scores_iou25"] for m in mapped]) if mapped else None,
        "mapped_matched_edges": pooled([m["scores_matched_edges"] for m in mapped])
        if mapped
        else None,
        "mapped_failures": _sum_failures([m["failures"] for m in mapped]) if mapped else None,
        "mapped_room_exact_match": float(np.mean([m["exact_match"] for m in mapped]))
        if mapped
        else None,
        "observed": pooled([r["scores_observed"] for r in out]),
        "all": pooled([r["scores_all"] for r in out]),
        "room_exact_match": float(np.mean([r["exact_match"] for r in out])) if out else None,
        "rooms": out,
    }


def _sum_failures(items: list[dict[str, dict[str, int]]]) -> dict[str, dict[str, int]]:
    out: dict[str, dict[str, int]] = {}
    for f in items:
        for side, causes in f.items():
            for cause, n in causes.items():
                out.setdefault(side, {}).setdefault(cause, 0)
                out[side][cause] += n
    return out


def _strip(scores: dict[str, dict[str, Any]] | None) -> dict[str, dict[str, Any]] | None:
    if scores is None:
        return None
    return {
        r: {"precision": scores[r]["precision"], "recall": scores[r]["recall"]} for r in RELATIONS
    }


def run_relations_bench(
    cfg: Config,
    *,
    layouts: int,
    sim_rooms: int,
    sizes: list[int],
    seed: int,
    frames: int = 40,
    mapped_rooms: int = 0,
    sga_trials: int = 0,
    sga_rooms: list[str] | None = None,
    sga_work_dir: Path | None = None,
    sga_from: Path | None = None,
) -> dict[str, Any]:
    lay = score_layouts(cfg, layouts, seed)
    sim = score_sim(cfg, sim_rooms, seed, frames, mapped_rooms) if sim_rooms > 0 else None
    sga: dict[str, Any] | None
    if sga_from is not None:
        sga = local_sga_of_changes(sga_from)
        sga_trials = min(sga["trials"].values()) if sga["trials"] else 0
    else:
        sga = score_local_sga(cfg, sga_rooms or ["kitchen"], sga_trials, seed, sga_work_dir)
    return {
        "gt_objects": _strip(sim["observed"]) if sim else None,
        "gt_objects_all": _strip(sim["all"]) if sim else None,
        "mapped": _strip(sim["mapped"]) if sim else None,
        "mapped_iou25": _strip(sim["mapped_iou25"]) if sim else None,
        "mapped_matched_edges": _strip(sim["mapped_matched_edges"]) if sim else None,
        "mapped_failures": sim["mapped_failures"] if sim else None,
        "sga": sga["sga"] if sga else None,
        "room_exact_match": {
            "gt_objects": sim["room_exact_match"] if sim else None,
            "mapped": sim["mapped_room_exact_match"] if sim else None,
        },
        "layouts": {**_strip(lay["scores"]), "n": layouts, "errors": lay["errors"]},  # type: ignore[dict-item]
        "detail": {"layouts": lay["scores"], "sim": sim, "sga": sga},
        "speed": measure_speed(cfg, sizes, seed),
        "notes": {
            "mapped": f"oracle perception + the mapper on noisy depth, first {mapped_rooms} rooms; "
            "instances lifted with the same noisy depth and matched one-to-one at voxel IoU >= 0.5",
            "mapped_matched_edges": "diagnostic: only edges whose both ends are matched (rules "
            "alone); mapped_failures: wrong/missed edges by cause",
            "sga": "local SGA per change level on mapped objects after change + update "
            f"({sga_trials} trials per level; refused updates count 0)",
            "sim_frames": frames,
        },
    }


def markdown(res: dict[str, Any]) -> str:
    rows = []
    for name in (
        "layouts",
        "gt_objects",
        "gt_objects_all",
        "mapped",
        "mapped_iou25",
        "mapped_matched_edges",
    ):
        block = res.get(name)
        for rel in RELATIONS:
            if block is None:
                rows.append([name, rel, None, None])
            else:
                rows.append([name, rel, block[rel]["precision"], block[rel]["recall"]])
    out = "# Scene-graph relations\n\n" + markdown_table(
        ["objects", "relation", "precision", "recall"], rows
    )
    exact = res["room_exact_match"]["gt_objects"]
    out += (
        f"\nroom exact match (gt objects): {exact}; mapped: {res['room_exact_match']['mapped']}\n\n"
    )
    out += (
        "`mapped`: the mapper's objects (oracle perception, noisy depth), matched one-to-one to "
        "instances lifted with the same noisy depth at voxel IoU >= 0.5; `mapped_matched_edges`: "
        "only edges whose both ends are matched (what the rules alone get wrong).\n\n"
    )
    fails = res.get("mapped_failures")
    if fails:
        out += "Why mapped-object edges fail (counts over the mapped rooms):\n\n"
        out += markdown_table(
            ["edges", *fails["wrong"].keys()],
            [[side, *fails[side].values()] for side in ("wrong", "missed")],
        )
        out += "\n"
    sga = res.get("sga") or {}
    out += markdown_table(
        ["level", "local SGA (mapped, after change + update)", "paper SGA"],
        [[lv, sga.get(lv), PAPER_SGA[lv]] for lv in PAPER_SGA],
    )
    out += "\n"
    out += markdown_table(
        ["objects", "voxels", "full build s", "local update s", "rebuild s", "speed-up"],
        [
            [
                r["objects"],
                r["voxels"],
                r["full_build_s"],
                r["local_update_s"],
                r["rebuild_after_change_s"],
                r["speedup"],
            ]
            for r in res["speed"]
        ],
    )
    return out
