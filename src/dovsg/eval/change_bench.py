"""``dovsg bench changes``: SCDA per change level on simulated rooms.

Per room one scan and one memory (oracle perception) are made and reused; each trial is one
change of the given level applied to the initial world (``dovsg sim trials``), observed from
the robot's stop(s). Each update starts from the initial memory (nothing is committed), so the
trials are independent. Relocalisation failures count as updates that detected nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from dovsg.config import Config
from dovsg.eval.benchio import markdown_table, single_thread_worker, work_folder
from dovsg.eval.change_detection import (
    UpdateScore,
    match_objects,
    observed_score,
    reader_instance_voxels,
    scda,
    score_update,
    truth_for_memory,
    unobserved_changes,
)
from dovsg.eval.local_sga import SgaTrial, score_trial, sga_summary
from dovsg.graph.scene_graph import SceneGraph

T = TypeVar("T")

PAPER = {"minor": 0.9537, "appearance": 0.9322, "positional": 0.9423}
NEIGHBOUR_WEIGHT = 0.25
"""Weight of the one-voxel share in the matching rank (see ``match_objects``); the result also
carries ``scda_sum_rank``, the same trials matched with weight 1 (the rule before)."""


def _trial_dir(run: Path, level: str, k: int, seed: int, cfg: Config) -> Path:
    """Trial ``k`` of ``level``, drawn now when the folder lacks it (it depends only on
    (seed, level, k), so trials can be drawn one by one, in any order or process)."""
    from dovsg.sim.trial_cache import current_trial
    from dovsg.sim.trials import generate_trials

    trial = run / "trials" / f"{level}-{k}"
    if not current_trial(trial):
        generate_trials(run, level, 1, seed, cfg, first=k)
    return trial


@dataclass(frozen=True)
class _Room:
    """One room's scan folder and memory, and the scan frames the memory was made from."""

    name: str
    run: Path
    memory: Path
    frames: tuple[int, ...]


@dataclass
class _Outcome:
    """One trial's scores (picklable: it comes back from a worker process)."""

    level: str
    record: dict[str, Any]
    score: UpdateScore
    first_fit: UpdateScore
    sum_rank: UpdateScore
    sga: SgaTrial
    strict: UpdateScore
    """Against the scene's truth: a move of an object the initial map lacks counts as missed."""
    observed: UpdateScore | None = None
    """Over the changes some view of the stop shows (:func:`unobserved_changes`)."""


def _prepare_room(
    work: Path,
    room: str,
    seed: int,
    frames: int,
    width: int,
    height: int,
    stride: int,
    cfg: Config,
    progress: Callable[[str], None] = lambda m: None,
) -> _Room:
    """Scan and map ``room`` unless ``work`` holds them already."""
    from dovsg.change.bootstrap import init_memory
    from dovsg.io import open_dataset
    from dovsg.sim.scan import scan_room

    run = work / f"{room}-s{seed}"
    if not (run / "scan.json").is_file():
        progress(f"{room}: scanning ({frames} frames, {width}x{height})")
        scan_room(room, seed, run, cfg, frames=frames, width=width, height=height)
    tag = "" if stride == 3 else f"-k{stride}"
    memory = work / f"{room}-s{seed}{tag}.mem"
    idx = tuple(range(0, len(open_dataset(run)), stride))
    if not (memory / "memory.json").is_file():
        progress(f"{room}: mapping {len(idx)} frames into {memory}")
        init_memory(open_dataset(run), memory, cfg, "oracle", list(idx))
    return _Room(room, run, memory, idx)


class _RoomState:
    """What every trial of one room starts from: the initial memory, its relocaliser and
    keyframes, the scan's instance voxels and their match to the map objects."""

    def __init__(self, room: _Room, cfg: Config) -> None:
        from dovsg.change.observations import relocaliser_for
        from dovsg.io import open_dataset
        from dovsg.memory import load_memory

        self.snap = load_memory(room.memory, 1)
        self.reloc = relocaliser_for(self.snap, cfg)
        self.stored = [k.to_frame(i) for i, k in enumerate(self.snap.keyframes)]
        self.scan_truth = reader_instance_voxels(
            open_dataset(room.run), room.frames, cfg.voxel.size_m
        )
        self.old_match = match_objects(
            self.snap.objects,
            self.scan_truth,
            prefer_exact=True,
            neighbour_weight=NEIGHBOUR_WEIGHT,
        )
        self.old_match_sum = match_objects(self.snap.objects, self.scan_truth, prefer_exact=True)
        self.gt_before = SceneGraph.read(room.run / "gt" / "scene_graph.json")


_STATE: dict[Path, _RoomState] = {}
"""The room state of this process (one room at a time: a memory holds hundreds of MB)."""


def _room_state(room: _Room, cfg: Config) -> _RoomState:
    if room.memory not in _STATE:
        _STATE.clear()
        _STATE[room.memory] = _RoomState(room, cfg)
    return _STATE[room.memory]


def _run_trial(room: _Room, level: str, k: int, seed: int, cfg: Config) -> _Outcome:
    """Draw (when missing) and run one trial: relocalise the stop, update the initial memory
    (nothing is committed), score the reported changes and the updated graph."""
    from dovsg.change.observations import read_observations
    from dovsg.change.update import UpdateRefused, plan_update
    from dovsg.io import open_dataset

    trial = _trial_dir(room.run, level, k, seed, cfg)
    state = _room_state(room, cfg)
    size = cfg.voxel.size_m
    change = trial / "change"
    scene_truth = _read_json(change / "change.json")
    truth = truth_for_memory(scene_truth, set(state.old_match.values()))
    t0 = time.perf_counter()
    obs = read_observations(change / "obs", cfg, "oracle")
    rec: dict[str, Any] = {"room": room.name, "level": level, "trial": trial.name}
    try:
        plan = plan_update(
            state.snap.objects, state.snap.graph, 1, obs, state.reloc, cfg, state.stored
        )
    except UpdateRefused as exc:
        score = first_fit = sum_rank = score_update([], truth, state.old_match, {})
        strict = score_update([], scene_truth, state.old_match, {})
        observed = None
        rec["refused"] = exc.report["relocalisation"]["observations"]
        # the graph was not updated: counted as wrong
        sga = SgaTrial(0, [], [{"error": "relocalisation refused"}])
    else:
        new_truth: dict[str, Any] = {}
        true_views = []
        for o in obs:
            r = open_dataset(o.folder)
            frames = [r.frame(i) for i in range(len(r))]
            true_views += frames
            for name, vs in reader_instance_voxels(r, range(len(r)), size, frames).items():
                new_truth[name] = vs if name not in new_truth else new_truth[name].union(vs)
        unobserved = unobserved_changes(truth, new_truth, state.scan_truth, true_views)
        new_match = match_objects(
            plan.update.objects, new_truth, prefer_exact=True, neighbour_weight=NEIGHBOUR_WEIGHT
        )
        changes = plan.report["changes"]
        score = score_update(changes, truth, state.old_match, new_match, one_to_one=True)
        sum_rank = score_update(
            changes,
            truth,
            state.old_match_sum,
            match_objects(plan.update.objects, new_truth, prefer_exact=True),
            one_to_one=True,
        )
        first_fit = score_update(changes, truth, state.old_match, new_match, one_to_one=False)
        observed = observed_score(score, unobserved)
        if unobserved:
            rec["unobserved"] = [list(t) for t in unobserved]
        strict = score_update(changes, scene_truth, state.old_match, new_match, one_to_one=True)
        sga = score_sga(
            plan.graph,
            plan.update.objects,
            state.scan_truth,
            new_truth,
            state.gt_before,
            SceneGraph.read(change / "scene_graph.json"),
            [str(t["object"]) for t in truth],
        )
        rec["reported"] = [{k: c[k] for k in ("object", "label", "kind")} for c in changes]
        rec["found"] = len(plan.report.get("found", []))
        rec["pose_refinement"] = [
            o.get("pose_refinement") for o in plan.report["relocalisation"]["observations"]
        ]
        rec["seconds"] = {k: round(v, 3) for k, v in plan.seconds.items()}
    rec.update(score.to_dict())
    unmapped = [t["object"] for t in truth if "kind_in_scene" in t]
    if unmapped:  # moved in the scene, appeared for the memory (it never held them)
        rec["unmapped_before"] = unmapped
    rec["sga"] = sga.to_dict()
    rec["wall_s"] = round(time.perf_counter() - t0, 2)
    return _Outcome(level, rec, score, first_fit, sum_rank, sga, strict, observed)


def _room_job(
    work: str, room: str, seed: int, scan: tuple[int, int, int, int], cfg_d: Any
) -> _Room:
    frames, width, height, stride = scan
    return _prepare_room(
        Path(work), room, seed, frames, width, height, stride, Config.from_dict(cfg_d)
    )


def _trial_job(room: _Room, level: str, k: int, seed: int, cfg_d: Any) -> _Outcome:
    return _run_trial(room, level, k, seed, Config.from_dict(cfg_d))


def in_order(
    fn: Callable[..., T],
    jobs: Sequence[tuple[Any, ...]],
    workers: int,
    done: Callable[[int, T], None] = lambda i, r: None,
    initializer: Callable[[], None] | None = None,
) -> list[T]:
    """``[fn(*job) for job in jobs]``, in ``workers`` spawned processes when > 1; the results
    come back in the jobs' order whatever order they finish in (``done(i, result)`` is called
    as each one finishes). An exception in a job is raised here."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(jobs) <= 1:
        out = []
        for i, job in enumerate(jobs):
            out.append(fn(*job))
            done(i, out[-1])
        return out
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from multiprocessing import get_context

    results: dict[int, T] = {}
    with ProcessPoolExecutor(
        min(workers, len(jobs)), mp_context=get_context("spawn"), initializer=initializer
    ) as pool:
        pending = {pool.submit(fn, *job): i for i, job in enumerate(jobs)}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                i = pending.pop(fut)
                results[i] = fut.result()
                done(i, results[i])
    return [results[i] for i in range(len(jobs))]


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
    workers: int = 1,
) -> dict[str, Any]:
    """``keyframe_stride``: map every n-th scan frame (default ``scan.keyframe_stride``);
    ``only``: run just these trials (``room/level-k`` or ``level-k``), for diagnosis;
    ``workers``: processes that scan, map, draw and update in parallel (the results do not
    depend on it: each trial depends only on its room's memory and its own draw)."""
    stride = keyframe_stride or cfg.scan.keyframe_stride
    per_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    first_fit_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    sum_rank_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    strict_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    observed_level: dict[str, list[UpdateScore]] = {lv: [] for lv in levels}
    sga_level: dict[str, list[SgaTrial]] = {lv: [] for lv in levels}
    records: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    cfg_d = cfg.to_dict()
    with work_folder(work_dir, "dovsg-bench-changes-") as work:
        if workers == 1:
            prepared = [
                _prepare_room(work, r, seed, frames, width, height, stride, cfg, progress)
                for r in rooms
            ]
        else:
            progress(f"preparing {len(rooms)} rooms in {workers} processes")
            prepared = in_order(
                _room_job,
                [(str(work), r, seed, (frames, width, height, stride), cfg_d) for r in rooms],
                workers,
                lambda i, r: progress(
                    f"{r.name}: scan and memory ready ({time.perf_counter() - t_all:.0f} s)"
                ),
                single_thread_worker,
            )
        jobs = [
            (room, level, k, seed, cfg_d)
            for room in prepared
            for level in levels
            for k in range(trials)
            if not only or {f"{level}-{k}", f"{room.name}/{level}-{k}"} & set(only)
        ]

        def report(i: int, out: _Outcome) -> None:
            r = out.record
            progress(
                f"[{i + 1}/{len(jobs)}, {time.perf_counter() - t_all:.0f} s] "
                f"{r['room']} {r['trial']}: detected "
                f"{len(out.score.detected)}/{len(out.score.truth)}, false {len(out.score.false)}"
                + (" (relocalisation refused)" if "refused" in r else "")
            )

        if workers == 1:  # in this process, with the configuration object itself
            outcomes = in_order(
                lambda room, level, k, s, _: _run_trial(room, level, k, s, cfg),
                jobs,
                1,
                report,
            )
        else:
            outcomes = in_order(_trial_job, jobs, workers, report, single_thread_worker)
        _STATE.clear()
    for out in outcomes:
        per_level[out.level].append(out.score)
        first_fit_level[out.level].append(out.first_fit)
        sum_rank_level[out.level].append(out.sum_rank)
        strict_level[out.level].append(out.strict)
        observed_level[out.level].append(out.observed or out.score)
        sga_level[out.level].append(out.sga)
        records.append(out.record)
    summary = {lv: scda(s) for lv, s in per_level.items()}
    all_scores = [s for v in per_level.values() for s in v]
    return {
        "scda": {lv: summary[lv]["scda"] for lv in levels},
        "false_changes_per_update": scda(all_scores)["false_changes_per_update"],
        # against the scene's truth: moves of objects the initial map never held count missed
        "scda_strict": {lv: scda(strict_level[lv])["scda"] for lv in levels},
        "false_changes_per_update_strict": scda([s for v in strict_level.values() for s in v])[
            "false_changes_per_update"
        ],
        # over the changes some view of the stop shows (a drawer's hidden contents are not)
        "scda_observed": {lv: scda(observed_level[lv])["scda"] for lv in levels},
        "unobserved_changes": {
            lv: sum(len(o.record.get("unobserved", [])) for o in outcomes if o.level == lv)
            for lv in levels
        },
        "unmapped_before": {
            lv: sum(len(o.record.get("unmapped_before", [])) for o in outcomes if o.level == lv)
            for lv in levels
        },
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
        "keyframe_stride": stride,
        "workers": workers,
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
                results.get("scda_strict", {}).get(lv),
                results.get("unmapped_before", {}).get(lv),
                results.get("scda_observed", {}).get(lv),
                results.get("unobserved_changes", {}).get(lv),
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
                "SCDA (scene truth)",
                "moves of unmapped objects",
                "SCDA (shown changes)",
                "changes no view shows",
                "SCDA (first fit)",
                "SCDA (sum rank)",
                "paper SCDA",
                "false changes / update",
                "local SGA",
            ],
            rows,
        )
        + "\nSCDA is against the changes the memory can know of: a move of an object the "
        "initial map never held counts as its appearance (`truth_for_memory`); SCDA (scene "
        "truth) counts those moves as missed unless reported moved. False changes per update "
        f"against the scene truth: {results.get('false_changes_per_update_strict')}. "
        "SCDA (shown changes) leaves out the changes no view of the stop shows "
        "(`unobserved_changes`: the instance in no view's mask and, for a removal or move, "
        "under 10 % of its old place seen through).\n"
        + f"\nrelocalisation refusals: {results['refused_updates']}; "
        f"command: `{results.get('command', '')}`; wall {results['wall_s']} s\n"
    )


__all__ = ["PAPER", "markdown", "run_change_bench"]
