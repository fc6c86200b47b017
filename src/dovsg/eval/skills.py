"""Skills in the simulator: the executor's Go to / Pick up / Go to / Place on SimRobot, scored
by the issue's criteria (the start of ``dovsg bench skills``).

Two memories. The **oracle** memory is built from the simulator: furniture and structure as
their link AABBs' voxel shells, small objects as their top surface seen by vertical rays
(pybullet ``rayTestBatch``) extruded down to their lowest point; with it, relocalisation is an
oracle too (the updater returns the true base pose). The **mapped** memory is the real thing:
the room is scanned, mapped with oracle perception (:func:`dovsg.mapping` via
:func:`dovsg.change.bootstrap.init_memory`) and the executor runs with the real memory update
(:class:`dovsg.robot.pipeline_updater.PipelineUpdater`), relocalising from its observations.

Criteria: :mod:`dovsg.eval.criteria` (issue 11, item 6), judged on the simulator's truth.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.eval.criteria import Verdict, navigation_success, pick_success, place_success
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject
from dovsg.navigation.bench import height_profile
from dovsg.robot.executor import Executor
from dovsg.robot.memory_link import Memory, MemoryUpdate, MemoryUpdater
from dovsg.sim.trials import SURFACES  # one list of support furniture with the trial draw


def _shell(lo: NDArray[np.float64], hi: NDArray[np.float64], size: float) -> NDArray[np.float64]:
    axes = [
        np.arange(a + size / 2, b, size) if b - a > size else np.array([(a + b) / 2])
        for a, b in zip(lo, hi, strict=True)
    ]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    on = np.zeros(len(g), dtype=bool)
    for k in range(3):
        on |= (g[:, k] < lo[k] + size) | (g[:, k] > hi[k] - size)
    return g[on]


def _top_surface(world: Any, inst: Any, step: float = 0.005) -> NDArray[np.float64]:
    lo, hi = world.aabb(inst)
    gx, gy = np.meshgrid(np.arange(lo[0], hi[0], step), np.arange(lo[1], hi[1], step))
    src = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, hi[2] + 0.05)]
    dst = src.copy()
    dst[:, 2] = lo[2] - 0.01
    hits = world.p.rayTestBatch(src.tolist(), dst.tolist(), physicsClientId=world.client)
    top = np.array([h[3] for h in hits if h[0] == inst.uid], dtype=np.float64).reshape(-1, 3)
    if not len(top):
        return _shell(lo, hi, 0.01)
    layers = [np.c_[top[:, :2], lo[2] + (top[:, 2] - lo[2]) * f] for f in np.linspace(0, 1, 8)]
    return np.concatenate(layers)


def oracle_memory(world: Any) -> Memory:
    from dovsg.graph import build_graph

    objs: dict[str, MapObject] = {}
    for inst in world.instances:
        if inst.label == "floor":
            continue
        if inst.category == "object":
            pts = _top_surface(world, inst)
        else:
            lo, hi = world.aabb(inst)
            pts = _shell(lo, hi, 0.01)
        objs[inst.key] = MapObject(inst.key, inst.label, VoxelSet.from_points(pts, size=0.01))
    return Memory(list(objs.values()), build_graph(objs))


def oracle_updater(robot: Any) -> MemoryUpdater:
    """Oracle relocalisation: the memory never changes, the base pose is the true one."""

    def update(memory: Memory, observation: Any) -> MemoryUpdate:
        return MemoryUpdate(memory, robot.true_base_pose(), {"oracle": "relocalisation"})

    return update


def pick_place_episode(
    world: Any,
    robot: Any,
    obj: str,
    target: str,
    cfg: Config,
    work_dir: Path | None = None,
    *,
    memory: Memory | None = None,
    updater: MemoryUpdater | None = None,
    live: bool = False,
    phrases: tuple[str, str] | None = None,
) -> dict[str, Any]:
    """Go to ``obj`` -> Pick up -> Go to ``target`` -> Place, judged by
    :mod:`dovsg.eval.criteria` on the simulator's truth (keys ``nav``, ``pick``, ``place``
    and ``verdicts`` with the measured numbers). Defaults: the oracle memory and oracle
    relocalisation; ``phrases`` default to the two instances' labels."""
    from dovsg.perception.text import HashingTextEncoder, build_text_encoder
    from dovsg.planning.plan import GO_TO, PICK_UP, PLACE, Subtask
    from dovsg.robot.live_perception import LivePerception

    obj_inst = world.instance_by_key(obj)
    tgt_inst = world.instance_by_key(target)
    p_obj, p_tgt = phrases or (obj_inst.label, tgt_inst.label)
    support_z = float(world.aabb(obj_inst)[0][2])
    work = work_dir or Path(tempfile.mkdtemp(prefix="dovsg-skills-"))
    mem = memory if memory is not None else oracle_memory(world)
    encoder = HashingTextEncoder() if memory is None else build_text_encoder(cfg.perception)
    verdicts: dict[str, Verdict] = {}

    def monitor(moment: str, sub: Subtask, grounded: Any) -> None:
        if moment == "lifted" and "pick" not in verdicts:
            verdicts["pick"] = pick_success(robot, world, obj, support_z)

    ex = Executor(
        robot,
        mem,
        encoder,
        cfg,
        profile=height_profile(robot, cfg),
        update=updater or oracle_updater(robot),
        work_dir=work,
        live=LivePerception(robot, cfg, encoder, work) if live else None,
        monitor=monitor,
    )

    def collided(log: Any) -> bool:
        return any(a.detail.get("collided") for a in log.attempts)

    log = ex.run_subtask(Subtask(GO_TO, p_obj))
    ex.log.append(log)
    verdicts["nav"] = navigation_success(robot, world, obj, collided(log))
    if log.ok and verdicts["nav"].ok:
        log = ex.run_subtask(Subtask(PICK_UP, p_obj))
        ex.log.append(log)
        if not log.ok or "pick" not in verdicts:
            verdicts["pick"] = pick_success(robot, world, obj, support_z)
    if "pick" in verdicts and verdicts["pick"].ok:
        nav2 = ex.run_subtask(Subtask(GO_TO, p_tgt))
        ex.log.append(nav2)
        verdicts["nav_target"] = navigation_success(robot, world, target, collided(nav2))
        if nav2.ok:
            log = ex.run_subtask(Subtask(PLACE, p_obj, p_tgt))
            ex.log.append(log)
            world.settle(240)
            verdicts["place"] = place_success(robot, world, obj, target)
    out = {k: bool(k in verdicts and verdicts[k].ok) for k in ("nav", "pick", "place")}
    return {
        **out,
        "verdicts": {k: v.to_dict() for k, v in verdicts.items()},
        "episode": ex.episode(),
    }


def _memory_points(memory: Memory, world: Any, inst: Any) -> NDArray[np.float64] | None:
    """The points of the memory object that is ``inst``: the oracle memory keys objects by
    instance key; a mapped memory by its own ids, so the same-label object nearest the
    instance's box stands for it (None: the memory does not hold it)."""
    by_id = {o.id: o for o in memory.objects}
    if inst.key in by_id:
        return np.asarray(by_id[inst.key].voxels.centres(), dtype=np.float64)
    lo, hi = world.aabb(inst)
    best, best_d = None, 0.15
    for o in memory.objects:
        if o.label != inst.label or not len(o.voxels):
            continue
        c = o.voxels.centres().mean(axis=0)
        d = float(np.linalg.norm(c - np.clip(c, lo, hi)))
        if d <= best_d:
            best, best_d = o, d
    return None if best is None else np.asarray(best.voxels.centres(), dtype=np.float64)


def reachable_starts(
    grid: Any,
    free: NDArray[np.bool_],
    turn_free: NDArray[np.bool_],
    starts: NDArray[np.bool_],
    points: NDArray[np.float64],
    reach_m: float,
) -> NDArray[np.bool_]:
    """Start cells in the same 4-connected component of ``free`` as a turn-safe cell within
    ``reach_m`` of the target's nearest point: the executor's own goal rule."""
    from scipy import ndimage
    from scipy.spatial import cKDTree

    labels, _ = ndimage.label(free)
    rc = np.argwhere(free & turn_free)
    if not len(rc):
        return np.zeros(grid.shape, dtype=bool)
    d, _ = cKDTree(points[:, :2]).query(grid.centre_of(rc))
    good = np.unique(labels[rc[d <= reach_m, 0], rc[d <= reach_m, 1]])
    return starts & np.isin(labels, good[good > 0])


def choose_episode(
    world: Any, cfg: Config, rng: np.random.Generator, memory: Memory | None = None
) -> tuple[tuple[float, float, float], str, str] | None:
    """(start, object key, target key): an object the finger check accepts and a furniture
    top, both **named by their label** (unique in the memory, or grounding the label picks that
    very instance of the oracle memory), reachable from one random start **on the grid and
    points the executor will plan with** (``memory``; default the oracle memory)."""
    from dovsg.manipulation import GraspError, feasible_grasps
    from dovsg.navigation import build_grid, layered_traversable, split_profile
    from dovsg.navigation.bench import _targets
    from dovsg.sim.robot_session import START_CLEARANCE_M
    from dovsg.sim.sim_robot import SimRobot

    nav = cfg.navigation
    mem = memory if memory is not None else oracle_memory(world)
    voxels = [o.voxels for o in mem.objects]
    grid = build_grid(voxels, nav, floor_xy=mem.floor_xy)
    starts = grid.traversable(START_CLEARANCE_M)
    cells = np.argwhere(starts)
    if not len(cells):
        return None
    s0 = grid.centre_of(cells[0])
    probe = SimRobot(world, cfg=cfg, start=(float(s0[0]), float(s0[1]), 0.0))
    try:
        profile = height_profile(probe, cfg)
        base_r, opening = probe.description.base_radius_m, probe.description.gripper_width_m
    finally:
        probe.remove()
    drive_bands, _ = split_profile(profile, base_r)
    _, free = layered_traversable(voxels, drive_bands, nav, floor_xy=mem.floor_xy)
    _, turn_free = layered_traversable(voxels, profile, nav, floor_xy=mem.floor_xy)
    # the phrases are the labels, so only labels that name one object *of the memory* are
    # unambiguous (a mapped memory may miss an instance, the oracle one holds them all)
    counts: dict[str, int] = {}
    for o in mem.objects:
        counts[o.label] = counts.get(o.label, 0) + 1
    grounded = _label_names(mem, counts, memory is None, cfg)
    reach = nav.max_goal_distance_m - 0.05  # leave room for the follower's final error

    def unique(inst: Any) -> bool:
        return counts.get(inst.label) == 1

    # labels unique in the memory first; only when no pair of those works, repeated labels
    # that ground to their instance (so the draws of rooms with a unique pair are unchanged)
    for named in (unique, grounded):
        surfaces = [
            i
            for i in world.instances
            if i.category == "furniture" and i.label in SURFACES and named(i)
        ]
        for obj in _targets(world, rng, 50, 1.0):
            pts = _memory_points(mem, world, obj)
            if not named(obj) or pts is None or len(pts) < 3:
                continue
            try:
                feasible_grasps(pts, opening, cfg.manipulation)
            except GraspError:
                continue
            lo, hi = world.aabb(obj)
            mask_o = reachable_starts(grid, free, turn_free, starts, pts, reach)
            for tgt in rng.permutation(len(surfaces)):
                t = surfaces[int(tgt)]
                tlo, thi = world.aabb(t)
                if lo[0] >= tlo[0] and hi[0] <= thi[0] and lo[1] >= tlo[1] and hi[1] <= thi[1]:
                    continue  # the object already stands on it
                tpts = _memory_points(mem, world, t)
                if tpts is None:
                    continue
                both = np.argwhere(reachable_starts(grid, free, turn_free, mask_o, tpts, reach))
                if len(both):
                    sxy = grid.centre_of(both[rng.integers(len(both))])
                    return (
                        (float(sxy[0]), float(sxy[1]), float(rng.uniform(-np.pi, np.pi))),
                        obj.key,
                        t.key,
                    )
    return None


def _label_names(mem: Memory, counts: dict[str, int], oracle: bool, cfg: Config) -> Any:
    """``named(inst)``: the instance's label alone grounds to it (the phrases are labels).
    A label unique in the memory always does; a repeated one does in the oracle memory
    (its ids are the instance keys) when grounding picks that instance among its twins."""
    from dovsg.perception.text import HashingTextEncoder
    from dovsg.planning.grounding import Grounded, ground

    cache: dict[str, str | None] = {}

    def named(inst: Any) -> bool:
        n = counts.get(inst.label, 0)
        if n == 1:
            return True
        if not oracle or n == 0:
            return False
        if inst.label not in cache:
            g = ground(
                inst.label, mem.objects, mem.graph, HashingTextEncoder(), cfg.grounding, cfg.graph
            )
            cache[inst.label] = g.id if isinstance(g, Grounded) else None
        return cache[inst.label] == inst.key

    return named


def mapped_memory(
    room: str, seed: int, work: Path, cfg: Config, frames: int, width: int, height: int
) -> tuple[Path, Path]:
    """Scan the room into ``work``/RUN and map it with oracle perception into RUN/memory."""
    from dovsg.sim.robot_session import ensure_memory
    from dovsg.sim.scan import scan_room

    run = work / f"{room}-s{seed}"
    if not (run / "scan.json").exists():
        scan_room(room, seed, run, cfg, frames=frames, width=width, height=height)
    ensure_memory(run, run / "memory", cfg)
    return run, run / "memory"


def run_skills_bench(
    cfg: Config,
    rooms: tuple[str, ...] = ("office", "kitchen"),
    seeds: int = 5,
    *,
    memory: str = "oracle",
    work: Path | None = None,
    frames: int = 60,
    width: int = 320,
    height: int = 240,
    live: bool = False,
) -> dict[str, Any]:
    """Rates ``nav``, ``pick``, ``place`` over one chosen episode per (room, seed); a later
    stage counts as failed when an earlier one failed.

    ``memory="oracle"``: the oracle memory and oracle relocalisation (the world of
    :func:`generate_settled`). ``memory="mapped"``: each room is scanned (``frames`` at
    ``width`` x ``height``), mapped with oracle perception into a memory store, and the
    executor runs with the real update (:class:`PipelineUpdater`: relocalisation from the
    observations, fusion, graph update, held objects)."""
    from dovsg.robot.pipeline_updater import PipelineUpdater, load_store_memory
    from dovsg.sim.robot_session import open_run_world
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.sim_robot import SimRobot

    if memory not in ("oracle", "mapped"):
        raise ValueError(f"memory must be 'oracle' or 'mapped', got {memory!r}")
    base = work or Path(tempfile.mkdtemp(prefix="dovsg-skills-"))
    episodes: list[dict[str, Any]] = []
    for room in rooms:
        for seed in range(seeds):
            mem: Memory | None = None
            store = None
            if memory == "mapped":
                run, store = mapped_memory(room, seed, base, cfg, frames, width, height)
                mem = load_store_memory(store, cfg)
                world = open_run_world(run)
            else:
                world = generate_settled(room, seed, cfg)
            with world:
                choice = choose_episode(world, cfg, np.random.default_rng(seed), mem)
                if choice is None:
                    episodes.append({"room": room, "seed": seed, "chosen": False})
                    continue
                start, obj, tgt = choice
                robot = SimRobot(world, cfg=cfg, start=start, seed=seed)
                updater = PipelineUpdater(store, cfg) if store is not None else None
                try:
                    out = pick_place_episode(
                        world,
                        robot,
                        obj,
                        tgt,
                        cfg,
                        base / f"episode-{room}-s{seed}",
                        memory=mem,
                        updater=updater,
                        live=live,
                    )
                finally:
                    robot.remove()
                episodes.append(
                    {
                        "room": room,
                        "seed": seed,
                        "chosen": True,
                        "object": obj,
                        "target": tgt,
                        **out,
                    }
                )
    run_eps = [e for e in episodes if e["chosen"]]

    def rate(key: str) -> float | None:
        return float(np.mean([bool(e[key]) for e in run_eps])) if run_eps else None

    per_room = {
        room: {
            k: float(np.mean([bool(e[k]) for e in run_eps if e["room"] == room]))
            for k in ("nav", "pick", "place")
        }
        for room in rooms
        if any(e["room"] == room for e in run_eps)
    }
    return {
        "nav": rate("nav"),
        "pick": rate("pick"),
        "place": rate("place"),
        "per_room": per_room,
        "memory": memory,
        "relocalisation": "oracle" if memory == "oracle" else "pipeline (observations)",
        "live_grasp": live,
        "episodes_run": len(run_eps),
        "no_episode": [f"{e['room']}/{e['seed']}" for e in episodes if not e["chosen"]],
        "episodes": episodes,
    }
