"""The demo's long-term scenario: one positional trial plus a second change task 1 will see.

The positional trial comes from :func:`dovsg.sim.trials.generate_trials` (a two-task
instruction; the object task 2 needs is moved far away before task 1, observable from a stop
of task 1). On top of that world a second change (``minor`` by default) moves another object
that stands near the task-1 object or destination and is visible from the stand-off stops of
task 1. Both changes go into one change folder (formats.md): ``world.json`` (after both),
``change.json`` (both entries), ``scene_graph.json``, ``obs/`` (one observation per stop) and
``info.json``.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.errors import DatasetError
from dovsg.fsutil import atomic_write_json

log = logging.getLogger(__name__)

NEAR_TASK_M = 1.5  # ours: candidates for the second change stand this close to a task-1 place
# ours: a trial names an object by colour + class when its class repeats (the oracle back end
# has no colour features to ground that with), may pick an object wider than the gripper or
# one the scan saw too little to map; the demo prefers, over up to this many draws, a trial
# without any of these
TRIAL_DRAWS = 4
EXECUTABLE_FOLDER = "demo-trials"  # under the scan folder: the executable draw


@dataclass(frozen=True)
class Scenario:
    trial: dict[str, Any]  # trial.json of the positional trial (instruction, plan, success)
    trial_dir: Path
    change_dir: Path  # the combined change folder
    applied: list[dict[str, Any]]  # change.json entries, positional first
    choice: dict[str, Any] = field(default_factory=dict)  # which draw was kept and why

    @property
    def world_after(self) -> Path:
        return self.change_dir / "world.json"

    @property
    def observations(self) -> Path:
        return self.change_dir / "obs"


def read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DatasetError(path, f"unreadable ({exc})") from None


def names_by_class(trial: dict[str, Any]) -> bool:
    """Does the instruction name both task objects by their class alone?"""
    return all(f"the {t['object_label']} to" in t["instruction"].lower() for t in trial["tasks"])


def graspable(trial_dir: Path, trial: dict[str, Any], cfg: Config) -> list[bool]:
    """Per task: is its object narrower (its footprint's smaller side) than the gripper's
    opening less the finger clearance on both sides?"""
    from dovsg.robot.description import load_description
    from dovsg.sim.scan import load_world
    from dovsg.sim.world import SimWorld

    opening = load_description(cfg.robot.description or None).gripper_width_m
    room = opening - 2 * cfg.manipulation.finger_clearance_m
    out = []
    with SimWorld(load_world(trial_dir / "change" / "world.json")) as world:
        by_gt = {i.gt_id: i for i in world.instances}
        for task in trial["tasks"]:
            out.append(world.narrow_width(by_gt[task["object"]]) < room)
    return out


MERIT_NAMES = ("labels_in_memory", "named_by_class", "task1_object_fits", "task2_object_fits")


def trial_merit(
    trial_dir: Path, trial: dict[str, Any], cfg: Config, known_labels: set[str] | None
) -> tuple[int, ...]:
    """What a draw gets right, most important first: the memory knows every object and
    destination, the objects are named by class, task 1's object fits the gripper, task 2's."""
    tasks = trial["tasks"]
    known = known_labels is None or all(
        t["object_label"] in known_labels and t["destination_label"] in known_labels for t in tasks
    )
    fits = graspable(trial_dir, trial, cfg)
    return (int(known), int(names_by_class(trial)), int(fits[0]), int(fits[1]))


def _keep(src: Path, dst: Path) -> Path:
    """A copy of a trial folder (the next draw overwrites the trial's own folder)."""
    import shutil

    if dst.exists():
        shutil.rmtree(dst)
    shutil.copytree(src, dst)
    return dst


def by_class(draw: dict[str, Any]) -> bool:
    """A trial filter (``sim.trials`` ``accept``): every object of the draw is named by its
    class alone (a colour word in front means the class repeats in the room)."""
    from dovsg.sim.naming import COLOUR_NAMES

    return all(name.split(" ", 1)[0] not in COLOUR_NAMES for name in draw["names"])


def draw_executable(run: Path, cfg: Config, seed: int, memory: Path, index: int = 0) -> Path:
    """One executable positional trial of ``run``: the long-term benchmark's draw (graspable
    objects the first memory maps, support surfaces, a start whose Go tos along the plan are
    planned as the executor plans them, on the memory's voxels and floor evidence, the moved
    object seen well from task 1's stances and reachable by the arm), named by class. One
    call, seeded: trial ``index`` of ``seed`` (the same room, seed and index give the same
    trial); a folder that already holds it is reused."""
    from dovsg.eval.longterm.episode import floor_of
    from dovsg.eval.longterm.trialset import map_points
    from dovsg.memory import load_memory
    from dovsg.sim.trials import generate_trials

    path = run / EXECUTABLE_FOLDER / f"positional-{index}" / "trial.json"
    if path.is_file() and read_json(path).get("start") is not None:
        return path
    points = map_points(memory, run)
    voxels = [o.voxels for o in load_memory(memory, 1, keyframes=False).objects]
    return generate_trials(
        run,
        "positional",
        1,
        seed,
        cfg,
        executable=True,
        folder=EXECUTABLE_FOLDER,
        first=index,
        accept=by_class,
        known=lambda gt_id: points(gt_id) is not None,
        nav_voxels=voxels,
        nav_floor=floor_of(memory, cfg),
        nav_points=points,
    )[0]


def make_scenario(
    run: Path,
    cfg: Config,
    seed: int,
    out: Path,
    second_level: str = "minor",
    known_labels: set[str] | None = None,
    draws: int = TRIAL_DRAWS,
    memory: Path | None = None,
    trial_index: int = 0,
) -> Scenario:
    """The positional trial of ``run`` (a simulator scan) plus a second change, under ``out``.

    With the first ``memory``: the executable draw (:func:`draw_executable`), one call; when it
    finds no trial (a small or sparse map), or without a memory, the plain draw below.
    Plain draw, ``known_labels`` (the first memory's labels): prefer, over up to ``draws``
    draws, a trial whose objects and destinations the memory holds (a robot is asked about
    what it has mapped).
    """
    from dovsg.sim.spec import SimError
    from dovsg.sim.trials import generate_trials

    best: tuple[tuple[int, ...], Path, int] | None = None
    n = 0
    executable: str | None = None  # why not, when the executable draw gave nothing
    if memory is not None:
        try:
            path = draw_executable(run, cfg, seed, memory, trial_index)
            merit = trial_merit(path.parent, read_json(path), cfg, known_labels)
            k = int(path.parent.name.rsplit("-", 1)[1])
            best, n = (merit, path.parent, k), k + 1
        except SimError as exc:
            executable = str(exc)
            log.warning("no executable trial, drawing a plain one: %s", exc)
    for k in range(0 if best is not None else max(1, draws)):
        path = generate_trials(run, "positional", 1, seed + k, cfg)[0]
        merit = trial_merit(path.parent, read_json(path), cfg, known_labels)
        n += 1
        if best is None or merit > best[0]:
            best = (merit, _keep(path.parent, path.parent.with_name(f"demo-draw-{k}")), k)
        if all(merit):
            break
    if best is None:
        raise DatasetError(run, "no positional trial was drawn")
    trial_path = best[1] / "trial.json"
    trial = read_json(trial_path)
    choice = {
        "draw": best[2],
        "draws": n,
        "executable": trial.get("start") is not None,
        "start": trial.get("start"),
        "attempts": trial.get("attempts"),
        "merit": dict(zip(MERIT_NAMES, map(bool, best[0]), strict=True)),
    }
    if executable is not None:
        choice["not_executable"] = executable
    first = read_json(trial_path.parent / "change" / "change.json")
    second, stops = _second_change(run, trial_path.parent, trial, cfg, seed, out, second_level)
    entries = first + second
    atomic_write_json(out / "change.json", entries)
    atomic_write_json(
        out / "info.json",
        {
            "schema": "dovsg.sim_change",
            "version": 1,
            "level": "positional+" + second_level,
            "seed": seed,
            "from": "gt/world.json",
            "trial": str(trial_path.parent.relative_to(run)),
            "observations": [f"obs/stop-{k}" for k in range(len(stops))],
            "stops": [np.asarray(s).round(4).tolist() for s in stops],
        },
    )
    return Scenario(trial, trial_path.parent, out, entries, choice)


def _second_change(
    run: Path,
    trial_dir: Path,
    trial: dict[str, Any],
    cfg: Config,
    seed: int,
    out: Path,
    level: str,
) -> tuple[list[dict[str, Any]], list[np.ndarray]]:
    from dovsg.sim.changes import (
        apply_level,
        fill_parents,
        free_stops,
        instance_centre,
        make_context,
        visible_from_stops,
        write_observations,
    )
    from dovsg.sim.gt_graph import ground_truth_graph
    from dovsg.sim.scan import load_world
    from dovsg.sim.spec import SimError
    from dovsg.sim.world import SimWorld

    src = trial_dir / "change" / "world.json"
    task1, task2 = trial["tasks"]
    busy = {task1["object"], task1["destination"], task2["object"], task2["destination"]}
    trial_stop = np.asarray(trial["observable_from"]["base_pose"], dtype=np.float64)
    for attempt in range(cfg.sim.trial_attempts):
        with SimWorld(load_world(src)) as world:
            ctx = make_context(world, run, cfg, np.random.default_rng([seed, 97, attempt]))
            ctx.min_views = 1  # as for the long-term trials (sim/trials.py)
            by_gt = {i.gt_id: i for i in world.instances}
            places = [
                instance_centre(world, by_gt[task1["object"]]),
                instance_centre(world, by_gt[task1["destination"]]),
            ]
            task1_stops = [s for p in places for s in free_stops(ctx, p)[:3]]

            def near_task1(inst: Any, places: list[np.ndarray] = places) -> bool:
                c = instance_centre(world, inst)
                return (
                    inst.gt_id not in busy
                    and min(float(np.hypot(*(c[:2] - p[:2]))) for p in places) <= NEAR_TASK_M
                )

            ctx.nameable = near_task1
            before = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
            try:
                entries = apply_level(ctx, level)
            except SimError:
                continue
            moved = [world.instance_by_key(e["key"]) for e in entries]
            seen = [visible_from_stops(ctx, inst, task1_stops) for inst in moved]
            if any(n < ctx.min_pixels or stop is None for n, stop in seen):
                continue
            after = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
            fill_parents(entries, before, after)
            stops = [trial_stop] + [stop for _, stop in seen if stop is not None]
            ctx.stops = stops
            write_observations(ctx, out / "obs", seed)
            atomic_write_json(out / "scene_graph.json", after)
            atomic_write_json(out / "world.json", world.spec.to_dict())
            for e in entries:
                e["observable_from"] = {"pixels": int(max(n for n, _ in seen))}
            return entries, stops
    raise SimError(
        f"{run}: no {level} change near task 1 was visible from its stops "
        f"in {cfg.sim.trial_attempts} draws"
    )


__all__ = [
    "Scenario",
    "by_class",
    "draw_executable",
    "graspable",
    "make_scenario",
    "names_by_class",
    "read_json",
    "trial_merit",
]
