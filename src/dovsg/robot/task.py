"""One call from an instruction (or a plan) to an episode log: plan, ground, act, update.

:func:`run_task` plans the instruction with :mod:`dovsg.planning` (the memory's labels ground
the planner's names), then runs the :class:`~dovsg.robot.executor.Executor` on the robot with
one of two memory policies:

* ``static=False`` (DovSG): after every arrival, Pick up and Place the robot observes and the
  memory update runs (by default :class:`~dovsg.robot.pipeline_updater.PipelineUpdater` on the
  memory store: relocalisation, obsolete-voxel removal, perception, fusion, local graph
  update, held objects); later subtasks are grounded on the updated memory;
* ``static=True`` (the baseline): the memory is never updated and the base is never
  relocalised (odometry only); by default it grasps from live perception, as OK-Robot does.

An instruction (not a list of subtasks) is re-planned on the updated memory when a subtask
fails for good (:mod:`dovsg.robot.replan`, at most ``executor.max_replans`` times).

``live_grasp`` (default: on, as the paper grasps with AnyGrasp on a crop of the current view;
``False`` grasps from the memory's points) makes every Pick up look again and grasp from the
points perception segments now (see
:mod:`dovsg.robot.live_perception`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dovsg.config import Config
from dovsg.errors import DovsgError
from dovsg.navigation.grid import BandRadius
from dovsg.perception.base import TextEncoder
from dovsg.planning.plan import Subtask
from dovsg.robot.executor import Executor, Monitor
from dovsg.robot.memory_link import Memory, MemoryUpdater
from dovsg.robot.protocol import Robot
from dovsg.robot.replan import InstructionReplanner

EPISODE_SCHEMA = "dovsg.episode"


def plan_instruction(
    instruction: str, memory: Memory, cfg: Config, backend: str | None = None
) -> list[Subtask]:
    """The validated plan of ``instruction``, names grounded on the memory's labels."""
    from dovsg.planning.backends import make_planner

    labels = sorted({o.label for o in memory.objects if o.label != "floor"})
    planner = make_planner(backend or cfg.planner.backend, cfg.planner)
    try:
        return list(planner.plan(instruction, labels).subtasks)
    finally:
        planner.close()


def run_task(
    memory: Memory | str | Path,
    robot: Robot,
    task: str | Sequence[Subtask],
    cfg: Config,
    work_dir: str | Path,
    *,
    updater: MemoryUpdater | None = None,
    static: bool = False,
    live_grasp: bool | None = None,
    perception: str = "oracle",
    encoder: TextEncoder | None = None,
    planner: str | None = None,
    profile: list[BandRadius] | None = None,
    monitor: Monitor | None = None,
) -> dict[str, Any]:
    """Run ``task`` (an instruction or subtasks) and return the JSON-ready episode log.

    ``memory`` is a store folder (its newest version; the default updater commits new
    versions to it) or a :class:`Memory` (then pass ``updater`` unless ``static``).
    ``work_dir`` receives the observation folders. ``profile``: per-height robot radii for
    navigation (e.g. :func:`dovsg.navigation.bench.height_profile` of a SimRobot).
    """
    from dovsg.perception.text import build_text_encoder
    from dovsg.robot.pipeline_updater import PipelineUpdater, load_store_memory

    t0 = time.perf_counter()
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    store = None if isinstance(memory, Memory) else Path(memory)
    mem = memory if isinstance(memory, Memory) else load_store_memory(memory, cfg)
    if not static and updater is None:
        if store is None:
            raise DovsgError("run_task: a Memory without a store needs an updater (or static)")
        updater = PipelineUpdater(store, cfg, perception)
    live_on = True if live_grasp is None else live_grasp
    enc = encoder or build_text_encoder(cfg.perception)
    live = None
    if live_on:
        from dovsg.robot.live_perception import LivePerception

        live = LivePerception(robot, cfg, enc, work, perception)
    instruction = task if isinstance(task, str) else None
    subtasks = plan_instruction(task, mem, cfg, planner) if isinstance(task, str) else list(task)
    t_plan = time.perf_counter()
    ex = Executor(
        robot,
        mem,
        enc,
        cfg,
        profile=profile,
        update=None if static else updater,
        work_dir=work,
        live=live,
        monitor=monitor,
    )
    replanner = InstructionReplanner(instruction, cfg, planner) if instruction else None
    ex.run(subtasks, replan=replanner)
    t_end = time.perf_counter()
    episode = ex.episode()
    done = sum(1 for e in ex.log if e.ok)
    return {
        "schema": EPISODE_SCHEMA,
        "instruction": instruction,
        "plan": [s.to_dict() for s in subtasks],
        "mode": "static" if static else "dovsg",
        "live_grasp": live_on,
        "perception": perception,
        "memory": str(store) if store is not None else None,
        "memory_version_start": mem.version,
        "memory_version_end": ex.memory.version,
        "subtasks_done": done,
        "subtasks_planned": len(subtasks),
        **episode,
        "seconds": {"plan": round(t_plan - t0, 3), "execute": round(t_end - t_plan, 3)},
    }


def episode_text(log: dict[str, Any]) -> str:
    """A few readable lines: the plan, then what each subtask did."""
    lines = []
    if log.get("instruction"):
        lines.append(f"instruction: {log['instruction']}")
    lines.append(f"mode: {log['mode']} (live grasp: {'on' if log['live_grasp'] else 'off'})")
    for i, sub in enumerate(log["subtasks"], 1):
        name = sub["object1"] + (f" -> {sub['object2']}" if sub.get("object2") else "")
        status = "ok" if sub["ok"] else "FAILED"
        lines.append(f"{i}. {sub['action']} {name}: {status} ({len(sub['attempts'])} attempt(s))")
        for a in sub["attempts"]:
            upd = a.get("detail", {}).get("memory_update")
            if not a["ok"]:
                lines.append(f"   - {a['reason']}")
            if upd:
                what = (
                    f"memory v{upd.get('version')}, {len(upd.get('changes', []))} change(s)"
                    if upd.get("applied")
                    else f"update refused ({upd.get('refused', 'no reason')})"
                )
                lines.append(f"   memory update: {what}; relocalised: {upd['relocalised']}")
    for r in log.get("replans", []):
        failed = f"{r['failed']['action']} {r['failed']['object1']}"
        lines.append(f"re-planned after {failed} failed: {len(r['plan'])} subtask(s) left")
    skipped = log.get("not_attempted", 0)
    if skipped:
        lines.append(f"{skipped} later subtask(s) not attempted")
    lines.append(
        f"result: {'done' if log['ok'] and not skipped else 'not done'} "
        f"({log['subtasks_done']}/{log['subtasks_planned']} subtasks)"
    )
    return "\n".join(lines)


__all__ = ["EPISODE_SCHEMA", "episode_text", "plan_instruction", "run_task"]
