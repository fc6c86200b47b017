"""``dovsg bench changes``: SCDA per change level on simulated rooms.

Per room one scan and one memory (oracle perception) are made and reused; each trial is one
change of the given level applied to the initial world (``dovsg sim trials``), observed from
the robot's stop(s). Each update starts from the initial memory (nothing is committed), so the
trials are independent. Relocalisation failures count as updates that detected nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.eval.benchio import markdown_table, work_folder
from dovsg.eval.change_detection import (
    UpdateScore,
    instance_voxels,
    match_objects,
    scda,
    score_update,
)
from dovsg.eval.local_sga import SgaTrial, score_trial, sga_summary
from dovsg.graph.scene_graph import SceneGraph

PAPER = {"minor": 0.9537, "appearance": 0.9322, "positional": 0.9423}
NEIGHBOUR_WEIGHT = 0.25
"""Weight of the one-voxel share in the matching rank (see ``match_objects``); the result also
carries ``scda_sum_rank``, the same trials matched with weight 1 (the rule before)."""


def _truth_of_reader(reader: Any, indices: Sequence[int], size: float) -> dict[str, Any]:
    names = {int(k): str(v["id"]) for k, v in reader.gt_instances.items()}
    return instance_voxels(
        (reader.frame(i) for i in indices),
        (reader.gt_instance_mask(i) for i in indices),
        names,
        size,
    )


def _trial_dirs(run: Path, level: str, count: int, seed: int, cfg: Config) -> list[Path]:
    from dovsg.sim.trials import generate_trials

    have = [run / "trials" / f"{level}-{k}" for k in range(count)]
    missing = [k for k, d in enumerate(have) if not (d / "trial.json").is_file()]
    if missing:  # trial k depends only on (seed, level, k): write the missing ones only
        generate_trials(run, level, count - missing[0], seed, cfg, first=missing[0])
    return have


def run_change_bench(
    cfg: Config,
    rooms: Sequence[str],
    levels: Sequence[str],
    trials: int,
    frames: int,
    width: int,
    height: int,
    seed: int,
    work_dir: Path | None,
    progress: Callable[[str], None] = lambda m: None,
    keyframe_stride: int | None = None,
    only: Sequence[str] = (),
) -> dict[str, Any]:
    """``keyframe_stride``: map every n-th scan frame (default ``scan.keyframe_stride``);
    ``only``: run just these trials (``room/level-k`` or ``level-k``), for diagnosis."""
    from dovsg.change.bootstrap import init_memory
    from dovsg.change.observations import read_observations, relocaliser_for
    from dovsg.change.update import UpdateRefused, plan_update
    from dovsg.io import open_dataset
    from dovsg.memory import load_memory
    from dovsg.sim.scan import scan_room

    size = cfg.voxel.size_m
    per_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    first_fit_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    sum_rank_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    sga_level: dict[str, list[SgaTrial]] = {lv: [] for lv in levels}
    records: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    with work_folder(work_dir, "dovsg-bench-changes-") as work:
        for room in rooms:
            run = work / f"{room}-s{seed}"
            if not (run / "scan.json").is_file():
                progress(f"{room}: scanning ({frames} frames, {width}x{height})")
                scan_room(room, seed, run, cfg, frames=frames, width=width, height=height)
            reader = open_dataset(run)
            stride = keyframe_stride or cfg.scan.keyframe_stride
            tag = "" if stride == 3 else f"-k{stride}"
            memory = work / f"{room}-s{seed}{tag}.mem"
            idx = list(range(0, len(reader), stride))
            if not (memory / "memory.json").is_file():
                progress(f"{room}: mapping {len(idx)} frames into {memory}")
                init_memory(reader, memory, cfg, "oracle", idx)
            snap = load_memory(memory, 1)
            reloc = relocaliser_for(snap, cfg)
            stored = [k.to_frame(i) for i, k in enumerate(snap.keyframes)]
            scan_truth = _truth_of_reader(reader, idx, size)
            old_match = match_objects(
                snap.objects, scan_truth, prefer_exact=True, neighbour_weight=NEIGHBOUR_WEIGHT
            )
            old_match_sum = match_objects(snap.objects, scan_truth, prefer_exact=True)
            gt_before = SceneGraph.read(run / "gt" / "scene_graph.json")
            for level in levels:
                for trial in _trial_dirs(run, level, trials, seed, cfg):
                    if only and not {trial.name, f"{room}/{trial.name}"} & set(only):
                        continue
                    change = trial / "change"
                    truth = _read_json(change / "change.json")
                    t0 = time.perf_counter()
                    obs = read_observations(change / "obs", cfg, "oracle")
                    rec: dict[str, Any] = {"room": room, "level": level, "trial": trial.name}
                    try:
                        plan = plan_update(snap.objects, snap.graph, 1, obs, reloc, cfg, stored)
                    except UpdateRefused as exc:
                        score = first_fit = sum_rank = score_update([], truth, old_match, {})
                        rec["refused"] = exc.report["relocalisation"]["observations"]
                        # the graph was not updated: counted as wrong
                        sga = SgaTrial(0, [], [{"error": "relocalisation refused"}])
                    else:
                        new_truth: dict[str, Any] = {}
                        for o in obs:
                            r = open_dataset(o.folder)
                            for name, vs in _truth_of_reader(r, range(len(r)), size).items():
                                new_truth[name] = (
                                    vs if name not in new_truth else new_truth[name].union(vs)
                                )
                        new_match = match_objects(
                            plan.update.objects,
                            new_truth,
                            prefer_exact=True,
                            neighbour_weight=NEIGHBOUR_WEIGHT,
                        )
                        score = score_update(
                            plan.report["changes"], truth, old_match, new_match, one_to_one=True
                        )
                        sum_rank = score_update(
                            plan.report["changes"],
                            truth,
                            old_match_sum,
                            match_objects(plan.update.objects, new_truth, prefer_exact=True),
                            one_to_one=True,
                        )
                        first_fit = score_update(
                            plan.report["changes"], truth, old_match, new_match, one_to_one=False
                        )
                        sga = score_sga(
                            plan.graph,
                            plan.update.objects,
                            scan_truth,
                            new_truth,
                            gt_before,
                            SceneGraph.read(change / "scene_graph.json"),
                            [str(t["object"]) for t in truth],
                        )
                        rec["reported"] = [
                            {k: c[k] for k in ("object", "label", "kind")}
                            for c in plan.report["changes"]
                        ]
                        rec["found"] = len(plan.report.get("found", []))
                        rec["pose_refinement"] = [
                            o.get("pose_refinement")
                            for o in plan.report["relocalisation"]["observations"]
                        ]
                        rec["seconds"] = {k: round(v, 3) for k, v in plan.seconds.items()}
                    rec.update(score.to_dict())
                    rec["sga"] = sga.to_dict()
                    rec["wall_s"] = round(time.perf_counter() - t0, 2)
                    per_level[level].append(score)
                    first_fit_level[level].append(first_fit)
                    sum_rank_level[level].append(sum_rank)
                    sga_level[level].append(sga)
                    records.append(rec)
                    progress(
                        f"{room} {trial.name}: detected {len(score.detected)}/{len(score.truth)}, "
                        f"false {len(score.false)}"
                        + (" (relocalisation refused)" if "refused" in rec else "")
                    )
    summary = {lv: scda(s) for lv, s in per_level.items()}
    all_scores = [s for v in per_level.values() for s in v]
    return {
        "scda": {lv: summary[lv]["scda"] for lv in levels},
        "false_changes_per_update": scda(all_scores)["false_changes_per_update"],
        # the earlier scoring (each report its first candidate), for comparison
        "scda_first_fit": {lv: scda(first_fit_level[lv])["scda"] for lv in levels},
        # the matching rank before (one-voxel share weighted 1), for comparison
        "scda_sum_rank": {lv: scda(sum_rank_level[lv])["scda"] for lv in levels},
        "false_changes_per_update_sum_rank": scda([s for v in sum_rank_level.values() for s in v])[
            "false_changes_per_update"
        ],
        "trials": {lv: len(per_level[lv]) for lv in levels},
        "per_level": summary,
        "local_sga": {lv: sga_summary(sga_level[lv])["sga"] for lv in levels},
        "refused_updates": sum(1 for r in records if "refused" in r),
        "paper_scda": {lv: PAPER.get(lv) for lv in levels},
        "rooms": list(rooms),
        "scan": {"frames": frames, "width": width, "height": height, "seed": seed},
        "keyframe_stride": keyframe_stride or cfg.scan.keyframe_stride,
        "records": records,
        "wall_s": round(time.perf_counter() - t_all, 1),
    }


def score_sga(
    graph: SceneGraph,
    objects: Any,
    scan_truth: dict[str, Any],
    new_truth: dict[str, Any],
    before: SceneGraph,
    after: SceneGraph,
    changed: list[str],
) -> SgaTrial:
    """Local SGA of one updated graph (:func:`dovsg.eval.local_sga.score_trial`): unchanged
    instances keep their scan voxels, changed ones have what the stop's views saw of them (a
    changed instance still in the scene that the views did not see keeps its scan voxels for
    matching and is listed as unobserved, not failed). Map objects are matched as for the
    change scores (direct overlap first, ``NEIGHBOUR_WEIGHT``)."""
    return score_trial(
        graph,
        objects,
        scan_truth,
        new_truth,
        before,
        after,
        changed,
        prefer_exact=True,
        neighbour_weight=NEIGHBOUR_WEIGHT,
    )


def _read_json(path: Path) -> Any:
    import json

    from dovsg.errors import DatasetError

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DatasetError(path, f"unreadable change ground truth ({exc})") from None


def markdown(results: dict[str, Any]) -> str:
    rows = []
    for lv, s in results["per_level"].items():
        rows.append(
            [
                lv,
                results["trials"][lv],
                s["truth_changes"],
                s["detected"],
                s["scda"],
                results.get("scda_first_fit", {}).get(lv),
                results.get("scda_sum_rank", {}).get(lv),
                results["paper_scda"].get(lv),
                s["false_changes_per_update"],
                results.get("local_sga", {}).get(lv),
            ]
        )
    return (
        "# dovsg bench changes\n\n"
        + markdown_table(
            [
                "level",
                "trials",
                "gt changes",
                "detected",
                "SCDA",
                "SCDA (first fit)",
                "SCDA (sum rank)",
                "paper SCDA",
                "false changes / update",
                "local SGA",
            ],
            rows,
        )
        + f"\nrelocalisation refusals: {results['refused_updates']}; "
        f"command: `{results.get('command', '')}`; wall {results['wall_s']} s\n"
    )


__all__ = ["PAPER", "markdown", "run_change_bench"]
