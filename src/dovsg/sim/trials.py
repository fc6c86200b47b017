"""Long-term trials as in the paper: one instruction, two consecutive tasks.

Before task 1 a person modifies the object task 2 needs (a change of the requested level); the
modification must be observable from the places the robot visits during task 1: the stand-off
stops around the task-1 object and its destination, rendered with the robot description's
observation poses. A draw that fails this check is regenerated with the next seed.

``RUN/trials/<level>-<k>/trial.json`` plus ``change/`` (the change folder of formats.md, applied
to the initial world).
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json
from dovsg.sim.changes import (
    LEVELS,
    _centre,
    _free_stops,
    apply_level,
    fill_parents,
    make_context,
    visible_from_stops,
    write_change_files,
    write_observations,
)
from dovsg.sim.gt_graph import ground_truth_graph, parent_map
from dovsg.sim.scan import load_world
from dovsg.sim.spec import SimError
from dovsg.sim.world import Instance, SimWorld

DESTINATION_CATEGORIES = ("furniture",)
COLOUR_NAMES = {
    "red": (0.8, 0.15, 0.1),
    "orange": (1.0, 0.55, 0.1),
    "yellow": (0.95, 0.85, 0.2),
    "green": (0.2, 0.6, 0.25),
    "blue": (0.15, 0.35, 0.8),
    "purple": (0.5, 0.2, 0.6),
    "pink": (0.9, 0.5, 0.6),
    "brown": (0.55, 0.35, 0.2),
    "black": (0.08, 0.08, 0.1),
    "white": (0.93, 0.93, 0.93),
    "grey": (0.6, 0.6, 0.62),
}


def colour_name(rgba: list[float]) -> str:
    names = list(COLOUR_NAMES)
    ref = np.array([COLOUR_NAMES[n] for n in names])
    return names[int(np.argmin(((ref - np.asarray(rgba[:3])) ** 2).sum(axis=1)))]


def instruction_names(world: SimWorld) -> dict[str, str]:
    """gt id -> how an instruction names it: the class, or colour + class when the class repeats.

    Objects neither name picks out alone are left out (and so never take part in a trial);
    furniture is named by class only.
    """
    objects = [i for i in world.instances if i.category == "object"]
    colour = {i.gt_id: colour_name(world.spec.object_by_key(i.key).rgba) for i in objects}
    by_label = Counter(i.label for i in objects)
    by_colour = Counter((colour[i.gt_id], i.label) for i in objects)
    names = {}
    for i in objects:
        if by_label[i.label] == 1:
            names[i.gt_id] = i.label
        elif by_colour[(colour[i.gt_id], i.label)] == 1:
            names[i.gt_id] = f"{colour[i.gt_id]} {i.label}"
    furniture = Counter(i.label for i in world.instances if i.category == "furniture")
    for i in world.instances:
        if i.category == "furniture" and furniture[i.label] == 1:
            names[i.gt_id] = i.label
    return names


def _plan(a: str, b: str, x: str, c: str) -> dict[str, Any]:
    """The plan JSON of formats.md (the paper's conventions: Go to, Pick up, Place)."""
    steps: list[dict[str, Any]] = []
    for obj, dest in ((a, b), (x, c)):
        steps += [
            {"action": "Go to", "object1": obj, "object2": None},
            {"action": "Pick up", "object1": obj, "object2": None},
            {"action": "Go to", "object1": dest, "object2": None},
            {"action": "Place", "object1": obj, "object2": dest},
        ]
    return {"subtasks": steps}


def _try_trial(run: Path, level: str, seed: int, cfg: Config, out: Path) -> dict[str, Any] | None:
    with SimWorld(load_world(run / "gt" / "world.json")) as world:
        ctx = make_context(world, run, cfg, np.random.default_rng([seed, 41, LEVELS.index(level)]))
        initial_names = instruction_names(world)
        ctx.nameable = lambda i: i.gt_id in initial_names
        before = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        try:
            entries = apply_level(ctx, level)
        except SimError:
            return None
        after = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        fill_parents(entries, before, after)
        focus_entry = next(
            e
            for e in entries
            if e["kind"] == "appeared" or world.instance_by_key(e["key"]).category == "object"
        )
        x = world.instance_by_key(focus_entry["key"])
        parents = parent_map(after)
        by_gt = {i.gt_id: i for i in world.instances}
        names = instruction_names(world)
        if x.gt_id not in names:
            return None
        objects = [
            i
            for i in world.instances
            if i.category == "object"
            and i.instance_id != x.instance_id
            and i.gt_id in names
            and parents[i.gt_id][1] == "on"
            and ctx.ever_seen(i)
            and parents[i.gt_id][0] in by_gt
            and by_gt[parents[i.gt_id][0]].category == "furniture"
        ]
        furniture = [
            i
            for i in world.instances
            if i.category in DESTINATION_CATEGORIES and i.label != "chair" and i.gt_id in names
        ]
        rng = ctx.rng
        for ai in rng.permutation(len(objects))[:8]:
            a = objects[int(ai)]
            a_parent = parents[a.gt_id][0]
            dests = [f for f in furniture if f.gt_id not in (a_parent,)]
            if not dests:
                continue
            b = dests[int(rng.integers(0, len(dests)))]
            stops = (
                _free_stops(ctx, _centre(world, a))[:3] + _free_stops(ctx, _centre(world, b))[:3]
            )
            seen, stop = visible_from_stops(ctx, x, stops)
            if seen < ctx.min_pixels or stop is None:
                continue
            x_parent = parents[x.gt_id][0]
            c_choices = [f for f in furniture if f.gt_id not in (x_parent, b.gt_id)]
            if not c_choices:
                continue
            c = c_choices[int(rng.integers(0, len(c_choices)))]
            ctx.stops = [stop]
            obs = write_observations(ctx, out / "change" / "obs", seed)
            atomic_write_json(out / "change" / "scene_graph.json", after)
            atomic_write_json(out / "change" / "world.json", world.spec.to_dict())
            write_change_files(
                out / "change",
                entries,
                {"level": level, "seed": seed, "from": "gt/world.json", "observations": obs},
            )
            return _describe(
                level, seed, [names[i.gt_id] for i in (a, b, x, c)], (a, b, x, c), seen, stop
            )
    return None


def _describe(
    level: str,
    seed: int,
    names: list[str],
    who: tuple[Instance, Instance, Instance, Instance],
    seen: int,
    stop: Any,
) -> dict[str, Any]:
    na, nb, nx, nc = names
    a, b, x, c = who
    return {
        "schema": "dovsg.sim_trial",
        "version": 1,
        "level": level,
        "seed": seed,
        "instruction": f"Please move the {na} to the {nb}, then move the {nx} to the {nc}.",
        "tasks": [
            {
                "instruction": f"Move the {na} to the {nb}.",
                "object": a.gt_id,
                "object_label": a.label,
                "destination": b.gt_id,
                "destination_label": b.label,
            },
            {
                "instruction": f"Move the {nx} to the {nc}.",
                "object": x.gt_id,
                "object_label": x.label,
                "destination": c.gt_id,
                "destination_label": c.label,
            },
        ],
        "plan": _plan(na, nb, nx, nc),
        "success": [
            {"task": 1, "object": a.gt_id, "parent": b.gt_id, "relation": ["on", "inside"]},
            {"task": 2, "object": x.gt_id, "parent": c.gt_id, "relation": ["on", "inside"]},
        ],
        "modified_object": x.gt_id,
        "observable_from": {"base_pose": np.asarray(stop).round(4).tolist(), "pixels": seen},
        "change": "change/change.json",
    }


def generate_trials(run: str | Path, level: str, count: int, seed: int, cfg: Config) -> list[Path]:
    """Write ``count`` trials of ``level`` under ``RUN/trials``; returns the trial files."""
    run = Path(run)
    if level not in LEVELS:
        raise SimError(f"unknown change level {level!r} (known: {', '.join(LEVELS)})")
    written = []
    for k in range(count):
        out = run / "trials" / f"{level}-{k}"
        for attempt in range(cfg.sim.trial_attempts):
            trial = _try_trial(run, level, seed * 1000 + k * 50 + attempt, cfg, out)
            if trial is not None:
                trial["attempts"] = attempt + 1
                written.append(atomic_write_json(out / "trial.json", trial))
                break
        else:
            raise SimError(
                f"{run}: no {level} trial passed the visibility check "
                f"in {cfg.sim.trial_attempts} draws"
            )
    return written
