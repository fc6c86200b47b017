"""Long-term trials as in the paper: one instruction, two consecutive tasks.

Before task 1 a person modifies the object task 2 needs (a change of the requested level); the
modification must be observable from the places the robot visits during task 1: the stand-off
stops around the task-1 object and its destination, rendered with the robot description's
observation poses. A draw that fails this check is regenerated with the next seed.

``RUN/trials/<level>-<k>/trial.json`` plus ``change/`` (the change folder of formats.md, applied
to the initial world).

``executable=True`` (the long-term benchmark, ``dovsg bench longterm``) draws only trials a
robot can carry out in principle, so that the methods differ by their memory and not by
impossible tasks: the objects to move are narrower than the gripper opens, the destinations are
support surfaces (:data:`SURFACES`) no higher than :data:`MAX_SURFACE_TOP_M`, and one start
pose (stored in ``trial.json``) reaches a goal near each of the four targets (the two objects,
the modified one at its new place, and the two destinations) on the navigation benchmark's
oracle grid of the changed world, with the robot's height profile. Then, cheaply (plans,
renders and arm motions, no mapping; :mod:`dovsg.sim.trial_feasibility`): the Go to stances
along the plan are planned as the executor plans; the modified object must be mappable where it
is after the change (seen well from task 1's stances, and but for an Appearance by enough
frames of the room's scan, which the rebuild method re-walks), and the arm must reach a grasp
of it from its stance (a pepper low in an opened drawer in front of a counter is not). Of the
objects an opened drawer reveals, task 2 takes one the robot can grasp and name. An object
whose label repeats may be named by its support ("the cup on the desk", :func:`support_names`),
or by colour and support ("the white cup on the desk", where a blue cup stands on it too),
when that is unambiguous in the room and the robot's grounding of the phrase on the initial map
finds it (the map's scene graph links it to that support). Rejected draws
are cached per trial folder (``failed-draws.json``, keyed by the checks' version and the map),
so a rerun does not redraw them.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.fsutil import atomic_write_json
from dovsg.sim.changes import (
    LEVELS,
    apply_level,
    fill_parents,
    free_stops,
    instance_centre,
    make_context,
    visible_from_stops,
    write_change_files,
    write_observations,
)
from dovsg.sim.gt_graph import ground_truth_graph, parent_map
from dovsg.sim.naming import Grounds, instruction_names, object_colours, support_names
from dovsg.sim.scan import load_world
from dovsg.sim.spec import SimError
from dovsg.sim.trial_cache import (
    DRAW_VERSION,
    draw_key,
    failed_draws,
    save_failed_draws,
)
from dovsg.sim.trial_feasibility import BothReach, Reach, reach_of, why_not_doable
from dovsg.sim.world import Instance, SimWorld

DESTINATION_CATEGORIES = ("furniture",)
SURFACES = (
    "table",
    "desk",
    "counter",
    "nightstand",
    "dresser",
    "tv stand",
    "coffee table",
    "side table",
)
MAX_SURFACE_TOP_M = 1.0  # ours: the arm's drop pose reaches about this high from the base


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


def _combinations(
    objects: list[Instance],
    furniture: list[Instance],
    parents: dict[str, tuple[str, str]],
    x: Instance,
    reach: Reach | BothReach | None,
    world: SimWorld,
    rng: np.random.Generator,
    wanted: Callable[[list[Instance]], bool],
) -> Iterator[tuple[Instance, Instance, Instance | None, list[float] | None]]:
    """Candidate (a, b, c, start) in draw order. Without ``reach`` as before: 8 objects, a
    random destination each, c drawn later by the caller (None here). With it: every object,
    up to 4 destinations and 4 second destinations each, only combinations one start reaches.
    """
    x_parent = parents[x.gt_id][0]
    for ai in rng.permutation(len(objects))[: 8 if reach is None else None]:
        a = objects[int(ai)]
        dests = [f for f in furniture if f.gt_id != parents[a.gt_id][0]]
        if not dests:
            continue
        if reach is None:
            yield a, dests[int(rng.integers(0, len(dests)))], None, None
            continue
        for bi in rng.permutation(len(dests))[:4]:
            b = dests[int(bi)]
            # both objects may go to the same surface (rooms with two surfaces need it)
            cs = [f for f in furniture if f.gt_id != x_parent]
            for ci in rng.permutation(len(cs))[:4]:
                c = cs[int(ci)]
                if not wanted([a, b, x, c]):
                    continue
                cells = reach.starts_for(world, [a, b, x, c])
                if not len(cells):
                    REJECTIONS["no start reaches all four targets"] += 1
                    continue
                sxy = reach.grid.centre_of(cells[int(rng.integers(len(cells)))])
                yield a, b, c, [float(sxy[0]), float(sxy[1]), float(rng.uniform(-np.pi, np.pi))]
                break
            else:
                continue
            break


REJECTIONS: Counter[str] = Counter()  # why draws were regenerated (for error messages)


def _surface(world: SimWorld, inst: Instance) -> bool:
    return inst.label in SURFACES and float(world.aabb(inst)[1][2]) <= MAX_SURFACE_TOP_M


TrialFilter = Callable[[dict[str, Any]], bool]


def _try_trial(
    run: Path,
    level: str,
    seed: int,
    cfg: Config,
    out: Path,
    executable: bool = False,
    accept: TrialFilter | None = None,
    known: Callable[[str], bool] | None = None,
    nav_voxels: Sequence[Any] | None = None,
    nav_floor: Any = None,
    nav_points: Callable[[str], Any] | None = None,
    grounds: Grounds | None = None,
) -> dict[str, Any] | None:
    with SimWorld(load_world(run / "gt" / "world.json")) as world:
        ctx = make_context(world, run, cfg, np.random.default_rng([seed, 41, LEVELS.index(level)]))
        if executable:
            # one view suffices for a long-term trial (the change bench asks two views of its
            # one stop): the robot passes several stops in task 1, and the looser test can
            # only make dovsg's task harder (the baselines do not map the change from them)
            ctx.min_views = 1
        initial_names = instruction_names(world)
        before = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        by_support: dict[str, str] = {}
        if grounds is not None:  # duplicates named by what they stand on
            by_support = support_names(
                world.instances, parent_map(before), initial_names, grounds, object_colours(world)
            )
        # a Positional Shift moves the object to another support: its old one no longer names it
        changeable = initial_names if level == "positional" else {**initial_names, **by_support}
        reach = (
            reach_of(run, world, cfg, nav_voxels, nav_floor) if executable else None
        )  # the unchanged world's
        ctx.nameable = lambda i: (
            i.gt_id in changeable
            and (reach is None or reach.graspable(world, i))
            and (known is None or level == "appearance" or known(i.gt_id))
        )
        try:
            entries = apply_level(ctx, level)
        except SimError:
            REJECTIONS["change not possible"] += 1
            return None
        after = ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio)
        fill_parents(entries, before, after)
        names = instruction_names(world)
        parents = parent_map(after)
        if by_support:
            # a support name holds while the change leaves it true and unambiguous
            now = support_names(world.instances, parents, names, colours=object_colours(world))
            names.update({g: n for g, n in now.items() if by_support.get(g) == n})
        focus = [
            e
            for e in entries
            if e["kind"] == "appeared" or world.instance_by_key(e["key"]).category == "object"
        ]
        if reach is not None:
            # an opened drawer reveals several objects: task 2 takes one the robot can grasp
            # and name (the first revealed one may be neither)
            doable = [
                e
                for e in focus
                if world.instance_by_key(e["key"]).gt_id in names
                and reach.graspable(world, world.instance_by_key(e["key"]))
            ]
            focus = doable or focus
        x = world.instance_by_key(focus[0]["key"])
        by_gt = {i.gt_id: i for i in world.instances}
        if x.gt_id not in names:
            REJECTIONS["modified object not nameable"] += 1
            return None
        if reach is not None and (not reach.ok or not reach.graspable(world, x)):
            REJECTIONS["modified object not graspable"] += 1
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
            and (reach is None or reach.graspable(world, i))
            and (known is None or known(i.gt_id))
        ]
        furniture = [
            i
            for i in world.instances
            if i.category in DESTINATION_CATEGORIES
            and i.label != "chair"
            and i.gt_id in names
            and (reach is None or _surface(world, i))
            and (known is None or known(i.gt_id))
        ]
        if not objects or not furniture:  # counted, so that a dry level says why
            REJECTIONS[
                "no other graspable mapped object on furniture"
                if not objects
                else "no mapped destination surface"
            ] += 1
            return None
        rng = ctx.rng
        x_parent = parents[x.gt_id][0]
        renders = 0
        tried = False

        def wanted(who: list[Instance]) -> bool:
            a_, b_, x_, _ = who
            by_parent = x_.gt_id in by_support and names[x_.gt_id] == by_support[x_.gt_id]
            if by_parent and a_.label == x_.label and b_.gt_id == x_parent:
                # task 1 puts another object of x's label on x's support: "the cup on the
                # desk" would no longer tell them apart in task 2
                REJECTIONS["task 1 makes the support name ambiguous"] += 1
                return False
            if accept is None:
                return True
            ok = accept({"objects": [i.gt_id for i in who], "names": [names[i.gt_id] for i in who]})
            if not ok:
                REJECTIONS["rejected by the caller's filter"] += 1
            return ok

        for a, b, c, start in _combinations(
            objects, furniture, parents, x, reach, world, rng, wanted
        ):
            tried = True
            if reach is not None:
                renders += 1
                if renders > 4:  # the visibility test renders: a few per draw at most
                    break
            stops = (
                free_stops(ctx, instance_centre(world, a))[:3]
                + free_stops(ctx, instance_centre(world, b))[:3]
            )
            seen, stop = visible_from_stops(ctx, x, stops)
            if seen < ctx.min_pixels or stop is None:
                REJECTIONS["change not visible during task 1"] += 1
                continue
            if c is None:  # the original draw order: c after the visibility test
                c_choices = [f for f in furniture if f.gt_id not in (x_parent, b.gt_id)]
                if not c_choices:
                    continue
                c = c_choices[int(rng.integers(0, len(c_choices)))]
            if isinstance(reach, BothReach) and start is not None:
                why = why_not_doable(ctx, reach, cfg, a, b, x, start, level, nav_points)
                if why:
                    REJECTIONS[why] += 1
                    continue
            ctx.stops = [stop]
            obs = write_observations(ctx, out / "change" / "obs", seed)
            atomic_write_json(out / "change" / "scene_graph.json", after)
            atomic_write_json(out / "change" / "world.json", world.spec.to_dict())
            write_change_files(
                out / "change",
                entries,
                {"level": level, "seed": seed, "from": "gt/world.json", "observations": obs},
            )
            trial = _describe(
                level, seed, [names[i.gt_id] for i in (a, b, x, c)], (a, b, x, c), seen, stop
            )
            if start is not None:
                trial["start"] = [round(v, 4) for v in start]
            return trial
        if not tried:
            REJECTIONS["no object, destination and start combination"] += 1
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


def generate_trials(
    run: str | Path,
    level: str,
    count: int,
    seed: int,
    cfg: Config,
    *,
    executable: bool = False,
    folder: str = "trials",
    first: int = 0,
    accept: TrialFilter | None = None,
    known: Callable[[str], bool] | None = None,
    nav_voxels: Sequence[Any] | None = None,
    nav_floor: Any = None,
    nav_points: Callable[[str], Any] | None = None,
    grounds: Grounds | None = None,
) -> list[Path]:
    """Write ``count`` trials of ``level`` under ``RUN/<folder>``; returns the trial files.

    Trial ``k`` (``first <= k < first + count``) depends only on (``seed``, ``level``, ``k``),
    so a longer set extends a shorter one. ``executable``: see the module docstring (they also
    carry a ``start`` base pose). ``accept`` (executable trials only) sees
    ``{"objects": [a, b, x, c] gt ids, "names": [...]}`` before the visibility renders and may
    reject a draw. ``known(gt_id)`` limits the objects and destinations the tasks (and the
    change, except an Appearance) may use, e.g. to those the initial map holds.
    ``nav_voxels``: judge reachability on these voxels' grid (the map the robot will plan on)
    instead of the oracle grid (keep the same list object between calls: it keys a cache);
    ``nav_floor``: that map's floor cells (its free-space evidence, as the executor's);
    ``nav_points(gt_id)``: the map's points of an instance (the Go to stances aim at them);
    ``grounds(phrase, gt_id)``: whether the robot's grounding on the initial map finds that
    instance for the phrase; with it, duplicates may be named by their support
    (:func:`support_names`)."""
    run = Path(run)
    if level not in LEVELS:
        raise SimError(f"unknown change level {level!r} (known: {', '.join(LEVELS)})")
    written = []
    for k in range(first, first + count):
        out = run / folder / f"{level}-{k}"
        key = draw_key(nav_voxels, nav_floor)
        failed = failed_draws(out, key) if executable else {}
        for attempt in range(cfg.sim.trial_attempts):
            draw_seed = seed * 1000 + k * 50 + attempt
            if str(draw_seed) in failed:  # rejected by this very draw before: skip it
                REJECTIONS.update(failed[str(draw_seed)])
                continue
            before = Counter(REJECTIONS)
            trial = _try_trial(
                run,
                level,
                draw_seed,
                cfg,
                out,
                executable,
                accept,
                known,
                nav_voxels,
                nav_floor,
                nav_points,
                grounds,
            )
            if trial is not None:
                trial["attempts"] = attempt + 1
                trial["executable"] = executable
                trial["draw_version"] = DRAW_VERSION
                written.append(atomic_write_json(out / "trial.json", trial))
                break
            if executable:
                failed[str(draw_seed)] = dict(REJECTIONS - before) or {"rejected": 1}
                save_failed_draws(out, key, failed)
        else:
            why = ", ".join(f"{k}: {n}" for k, n in REJECTIONS.most_common())
            raise SimError(
                f"{run}: no {level} trial passed the checks "
                f"in {cfg.sim.trial_attempts} draws (rejections so far: {why})"
            )
    return written
