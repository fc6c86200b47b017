"""One episode: a trial carried out by one method, with everything the scores need logged.

The robot starts at the trial's start pose in the changed world (the person's change was made
before task 1), runs task 1's four subtasks, then task 2's, with no reset in between (a task
stops at its first failed subtask; a still-held object is dropped before the next task). After
each subtask the criteria of :mod:`.criteria` are judged on the simulator's truth. At the end
of task 1 (by then the robot has seen the change) the method's memory is scored: SGA and the
change report for SCDA (:mod:`.scoring`). The log is JSON (schema ``dovsg.longterm_episode``).
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.eval.criteria import Verdict
from dovsg.eval.longterm import scoring
from dovsg.eval.longterm.criteria import arrived, condition_holds, picked, rests_on
from dovsg.eval.longterm.methods import (
    load_state,
    memory_bytes,
    rebuild_memory,
)
from dovsg.eval.longterm.trialset import Paths, ScanOptions, TrialKey, read_trial
from dovsg.eval.longterm.updater import LocalUpdater, PoseOnly
from dovsg.robot.base_motion import matrix_to_pose

SCHEMA = "dovsg.longterm_episode"

_ENCODER: Any = None


def text_encoder(cfg: Config) -> Any:
    """One text encoder per worker process (loading MiniLM costs seconds)."""
    global _ENCODER
    if _ENCODER is None:
        from dovsg.perception.text import build_text_encoder

        _ENCODER = build_text_encoder(cfg.perception)
    return _ENCODER


class Judge:
    """The executor's monitor: judges navigation and pick at the moment they happen."""

    def __init__(self, robot: Any, world: Any, by_gt: dict[str, Any], cfg: Config) -> None:
        self.robot, self.world, self.by_gt, self.cfg = robot, world, by_gt, cfg
        self.steps: list[Any] = []
        self.targets: list[str] = []
        self.z0 = 0.0
        self.verdicts: dict[int, Any] = {}  # subtask index -> Verdict

    def start(self, steps: list[Any], targets: list[str]) -> None:
        self.steps, self.targets, self.verdicts = steps, targets, {}
        self.z0 = float(self.world.aabb(self.by_gt[targets[0]])[0][2])

    def __call__(self, moment: str, sub: Any, target: Any) -> None:
        if sub not in self.steps:
            return
        i = self.steps.index(sub)
        inst = self.by_gt[self.targets[i]]
        if moment == "arrived":
            self.verdicts[i] = arrived(self.robot, self.world, inst)
        elif moment == "lifted":
            self.verdicts[i] = picked(
                self.robot, self.world, inst, self.z0, self.cfg.manipulation.lift_m
            )


def _observation_size(cfg: Config, scan: ScanOptions) -> Config:
    """Robot views at the scan's resolution unless the config sets one (speed; the oracle
    perception's pixel thresholds scale with the image)."""
    r = cfg.robot
    if r.observation_width and r.observation_height:
        return cfg
    return replace(
        cfg, robot=replace(r, observation_width=scan.width, observation_height=scan.height)
    )


def run_episode(
    paths: Paths,
    key: TrialKey,
    method: str,
    cfg: Config,
    scan: ScanOptions,
    localisation: str = "oracle",
) -> dict[str, Any]:
    """Run ``key`` with ``method``; returns the log (the caller writes it)."""
    import shutil

    from dovsg.navigation.bench import height_profile
    from dovsg.planning.plan import Subtask
    from dovsg.robot.memory_link import Memory
    from dovsg.robot.pipeline_updater import PipelineUpdater, load_store_memory
    from dovsg.robot.task import run_task
    from dovsg.sim.gt_graph import ground_truth_graph
    from dovsg.sim.scan import load_world
    from dovsg.sim.world import SimWorld

    t_all = time.perf_counter()
    cfg = _observation_size(cfg, scan)
    trial_dir = paths.trial(key)
    trial = read_trial(trial_dir / "trial.json")
    room_run = paths.run(key.room_id)
    log: dict[str, Any] = {
        "schema": SCHEMA,
        "version": 1,
        "trial": key.id,
        "room": key.room,
        "level": key.level,
        "index": key.index,
        "method": method,
        "localisation": localisation,
        "instruction": trial["instruction"],
    }
    initial = load_state(paths.memory(key.room_id), cfg, keyframes=False)
    state = initial
    mem_dir = paths.memory(key.room_id)
    if method == "rebuild":
        log["rebuild"] = rebuild_memory(
            trial_dir,
            room_run,
            paths.rebuild(key),
            cfg,
            scan.map_stride,
            reloc_index=localisation != "oracle",  # only feature localisation uses it
        )
        mem_dir = paths.rebuild(key) / "memory"
        state = load_state(mem_dir, cfg, keyframes=False)
    gt_before = _read_json(room_run / "gt" / "scene_graph.json")
    gt_change = _read_json(trial_dir / "change" / "scene_graph.json")
    truth_changes = _read_json(trial_dir / "change" / "change.json")
    scratch = paths.scratch(key, method)
    if scratch.exists():
        shutil.rmtree(scratch)  # a killed earlier run of this episode
    scratch.mkdir(parents=True)
    seed = 1000 * key.index + 17 * sum(map(ord, key.room_id)) + len(key.level)
    subtasks = [
        Subtask(s["action"], s["object1"], s.get("object2")) for s in trial["plan"]["subtasks"]
    ]
    tasks: list[dict[str, Any]] = []
    with SimWorld(load_world(trial_dir / "change" / "world.json")) as world:
        by_gt = {i.gt_id: i for i in world.instances}
        floor0 = floor_of(paths.memory(key.room_id), cfg)  # the initial scan's floor
        floor = floor_of(mem_dir, cfg) if method == "rebuild" else floor0
        robot = _place_robot(world, initial, trial["start"], cfg, seed, floor0)
        log["start_used"] = [round(float(v), 4) for v in matrix_to_pose(robot.true_base_pose())]
        try:
            profile = height_profile(robot, cfg)
            memory: Any
            store = None
            if method == "dovsg" and localisation == "oracle":
                dstate = load_state(mem_dir, cfg, keyframes=True)
                updater: Any = LocalUpdater(dstate, robot, cfg, floor)
                memory = Memory(list(dstate.objects), dstate.graph, 1, floor)
            elif method == "dovsg":  # the full store pipeline with real relocalisation
                store = scratch / "memory"
                shutil.copytree(mem_dir, store)
                updater = PipelineUpdater(store, cfg, "oracle")
                memory = store
            else:
                reloc = None
                if localisation != "oracle":
                    reloc = load_state(mem_dir, cfg, keyframes=True).relocaliser
                updater = PoseOnly(robot, reloc)
                memory = Memory(list(state.objects), state.graph, 1, floor)
            judge = Judge(robot, world, by_gt, cfg)
            for t, task in enumerate(trial["tasks"]):
                steps = subtasks[4 * t : 4 * t + 4]
                targets = [task["object"], task["object"], task["destination"], task["object"]]
                judge.start(steps, targets)
                n_before = len(getattr(updater, "history", []))
                ep = run_task(
                    memory,
                    robot,
                    steps,
                    cfg,
                    scratch / f"task{t + 1}",
                    updater=updater,
                    static=False,
                    live_grasp=True,
                    encoder=text_encoder(cfg),
                    profile=profile,
                    monitor=judge,
                )
                if method != "dovsg":
                    memory = Memory(list(state.objects), state.graph, 1, floor)
                elif store is None:
                    memory = Memory(
                        list(dstate.objects), dstate.graph, dstate.version, updater.floor_xy
                    )
                world.settle(240)
                tasks.append(
                    _judge_task(ep, judge, robot, world, by_gt, targets, t + 1)
                    | {"updates": getattr(updater, "history", [])[n_before:]}
                )
                if robot.is_holding():  # no reset between tasks, but the hand is emptied
                    robot.open_gripper()
                    world.settle(120)
                graph_now = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
                cond = next(c for c in trial["success"] if c["task"] == t + 1)
                tasks[-1]["ok"] = condition_holds(graph_now, cond) and all(
                    st["ok"] for st in tasks[-1]["steps"]
                )
                if t == 0:  # the change has been seen by now: score the memory
                    if method == "dovsg":
                        now = load_store_memory(store) if store else memory
                        objs, graph = now.objects, now.graph
                        reports = [{"changes": u.get("changes", [])} for u in tasks[0]["updates"]]
                    else:
                        objs, graph, reports = list(state.objects), state.graph, []
                    log["scores_after_task1"] = scoring.memory_scores(
                        method,
                        list(initial.objects),
                        initial.graph,
                        objs,
                        graph,
                        gt_before,
                        gt_change,
                        truth_changes,
                        reports,
                        trial["tasks"][0]["object"],
                        cfg.change.moved_min_m,
                    )
        finally:
            robot.remove()
    if method == "dovsg":
        end = load_store_memory(store) if store else memory
        end_objects, end_graph = end.objects, end.graph
    else:
        end_objects, end_graph = list(state.objects), state.graph
    updates = [u for t in tasks for u in t["updates"]]
    log["tasks"] = tasks
    log["skills"] = scoring.skill_counts(tasks)
    log["longterm"] = all(t["ok"] for t in tasks)
    log["refused_updates"] = sum(1 for u in updates if u.get("applied") is False)
    log["update_s"] = (
        [u["seconds"] for u in updates if u.get("applied")]
        if method == "dovsg"
        else ([log["rebuild"]["update_s"]] if method == "rebuild" else [])
    )
    log["update_cpu_s"] = (
        [u["cpu_s"] for u in updates if u.get("applied") and "cpu_s" in u]
        if method == "dovsg"
        else ([log["rebuild"]["update_cpu_s"]] if method == "rebuild" else [])
    )
    log["memory_bytes"] = memory_bytes(end_objects, end_graph)
    log["objects_end"] = len(end_objects)
    log["wall_s"] = round(time.perf_counter() - t_all, 2)
    return log


def floor_of(memory: Path, cfg: Config) -> Any:
    """The floor cells a memory's keyframes saw (navigation's free-space evidence, as
    :func:`dovsg.robot.pipeline_updater.load_store_memory` gives the executor), or None."""
    from dovsg.memory import load_memory
    from dovsg.navigation.evidence import floor_cells

    snap = load_memory(memory, 1, keyframes=True)
    frames = [k.to_frame(i) for i, k in enumerate(snap.keyframes)]
    floor = floor_cells(((f, f.pose) for f in frames if f.pose is not None), cfg.navigation)
    return floor if len(floor) else None


def _place_robot(
    world: Any, initial: Any, start: list[float], cfg: Config, seed: int, floor: Any = None
) -> Any:
    """The robot at the trial's start, moved to the nearest cell the initial map's grid finds
    free (the trial's start comes from the simulator's oracle grid, which also covers floor
    the map never saw; outside the map's grid the planner refuses to start). The same for every
    method: the initial map is shared."""
    from dovsg.navigation import build_grid
    from dovsg.navigation.bench import START_CLEARANCE_M
    from dovsg.robot.protocol import RobotError
    from dovsg.sim.sim_robot import SimRobot

    grid = build_grid([o.voxels for o in initial.objects], cfg.navigation, floor_xy=floor)
    cells = np.argwhere(grid.traversable(START_CLEARANCE_M))
    xy = grid.centre_of(cells) if len(cells) else np.zeros((0, 2))
    order = np.argsort(np.linalg.norm(xy - np.asarray(start[:2]), axis=1))[:50]
    for i in order:
        try:
            return SimRobot(
                world, cfg=cfg, start=(float(xy[i, 0]), float(xy[i, 1]), start[2]), seed=seed
            )
        except RobotError:
            continue
    return SimRobot(world, cfg=cfg, start=(start[0], start[1], start[2]), seed=seed)


def _judge_task(
    ep: dict[str, Any],
    judge: Judge,
    robot: Any,
    world: Any,
    by_gt: dict[str, Any],
    targets: list[str],
    task: int,
) -> dict[str, Any]:
    """Each subtask the executor reached, with its verdict on the simulator's truth."""
    kinds = {"Go to": "nav", "Pick up": "pick", "Place": "place"}
    steps = []
    for i, sub in enumerate(ep["subtasks"]):
        kind = kinds.get(sub["action"], "nav")
        verdict = None
        if sub["ok"]:
            if kind == "place":
                verdict = rests_on(robot, world, by_gt[targets[3]], by_gt[targets[2]])
            else:  # judged by the monitor when it happened; never called: no verdict
                verdict = judge.verdicts.get(i) or Verdict(
                    False, f"not judged: no '{kind}' moment reported by the executor", {}
                )
        ok = bool(sub["ok"] and verdict is not None and verdict.ok)
        attempts = [
            {
                "ok": a["ok"],
                "reason": str(a.get("reason", ""))[:300],
                "target": a.get("target_id"),
            }
            for a in sub["attempts"]
        ]
        if sub["ok"] and not ok and verdict is not None:
            # the executor thought it succeeded; the truth says no: the judge's reason
            attempts[-1]["reason"] = f"judge: {verdict.reason}"[:300]
        if not ok and not attempts:
            attempts.append({"ok": False, "reason": "no attempt made", "target": None})
        if not ok and not attempts[-1]["reason"]:
            attempts[-1]["reason"] = "failed without a reason from the executor"
        steps.append(
            {
                "action": sub["action"],
                "object1": sub["object1"],
                "object2": sub.get("object2"),
                "skill": kind,
                "executor_ok": sub["ok"],
                "ok": ok,
                "verdict": None if verdict is None else verdict.to_dict(),
                # stops on contact before the arrival that counted (the Go to re-planned)
                "bumps": sum(1 for a in sub["attempts"] if a.get("detail", {}).get("collided")),
                "attempts": attempts,
            }
        )
        if not ok:
            break
    return {"task": task, "steps": steps, "seconds": ep.get("seconds")}


def _read_json(path: Path) -> Any:
    import json

    from dovsg.eval.longterm.trialset import LongtermError

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise LongtermError(f"{path}: unreadable ({exc})") from None


__all__ = ["SCHEMA", "Judge", "run_episode"]
