"""Skills in the simulator: the executor's Go to / Pick up / Go to / Place on SimRobot, scored
by the issue's criteria (the start of ``dovsg bench skills``).

The memory is an oracle built from the simulator: furniture and structure as their link
AABBs' voxel shells, small objects as their top surface seen by vertical rays (pybullet
``rayTestBatch``) extruded down to their lowest point, which is what a top-down grasp needs
and close to what the mapper sees. Relocalisation is an oracle too (the updater returns the
true base pose): without it the odometry drift of a 2 m drive moves the grasp by centimetres
and the fingers hit the object.

Criteria (issue 11, item 6): navigation = the true base within 0.6 m of the target's nearest
AABB point, facing it within 15 degrees; pick = held, its bottom >= ``lift_m`` - 2 cm above
where it stood; place = released, settled, its bottom within 3 cm above the target's top and
its centre over the target's footprint.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject
from dovsg.navigation.bench import SUCCESS_DISTANCE_M, SUCCESS_YAW_DEG, height_profile
from dovsg.robot.base_motion import matrix_to_pose, wrap
from dovsg.robot.executor import Executor, Memory, MemoryUpdate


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


def _arrived(robot: Any, world: Any, key: str) -> bool:
    lo, hi = world.aabb(world.instance_by_key(key))
    x, y, yaw = matrix_to_pose(robot.true_base_pose())
    near = np.clip([x, y], lo[:2], hi[:2])
    dist = float(np.hypot(near[0] - x, near[1] - y))
    err = abs(np.rad2deg(wrap(float(np.arctan2(near[1] - y, near[0] - x)) - yaw)))
    return dist <= SUCCESS_DISTANCE_M and err <= SUCCESS_YAW_DEG


def pick_place_episode(
    world: Any, robot: Any, obj: str, target: str, cfg: Config, work_dir: Path | None = None
) -> dict[str, Any]:
    """Go to ``obj`` -> Pick up -> Go to ``target`` -> Place (labels as the phrases); the
    executor's log plus the criteria's verdicts, keyed ``nav``, ``pick``, ``place``."""
    from dovsg.perception.text import HashingTextEncoder
    from dovsg.planning.plan import GO_TO, PICK_UP, PLACE, Subtask

    obj_inst = world.instance_by_key(obj)
    tgt_inst = world.instance_by_key(target)
    lo0, _ = world.aabb(obj_inst)

    def update(memory: Memory, observation: Any) -> MemoryUpdate:
        return MemoryUpdate(memory, robot.true_base_pose())

    work = work_dir or Path(tempfile.mkdtemp(prefix="dovsg-skills-"))
    ex = Executor(
        robot,
        oracle_memory(world),
        HashingTextEncoder(),
        cfg,
        profile=height_profile(robot, cfg),
        update=update,
        work_dir=work,
    )
    verdict = {"nav": False, "pick": False, "place": False}
    log = ex.run_subtask(Subtask(GO_TO, obj_inst.label))
    ex.log.append(log)
    verdict["nav"] = log.ok and _arrived(robot, world, obj)
    if verdict["nav"]:
        log = ex.run_subtask(Subtask(PICK_UP, obj_inst.label))
        ex.log.append(log)
        lo, _ = world.aabb(obj_inst)
        verdict["pick"] = bool(
            log.ok and robot.is_holding() and lo[2] >= lo0[2] + cfg.manipulation.lift_m - 0.02
        )
    if verdict["pick"]:
        nav2 = ex.run_subtask(Subtask(GO_TO, tgt_inst.label))
        ex.log.append(nav2)
        if nav2.ok:
            log = ex.run_subtask(Subtask(PLACE, obj_inst.label, tgt_inst.label))
            ex.log.append(log)
            world.settle(240)
            lo, hi = world.aabb(obj_inst)
            tlo, thi = world.aabb(tgt_inst)
            c = (lo + hi) / 2
            over = bool(np.all(c[:2] >= tlo[:2]) and np.all(c[:2] <= thi[:2]))
            resting = bool(-0.01 <= lo[2] - thi[2] <= 0.03)
            verdict["place"] = bool(log.ok and not robot.is_holding() and over and resting)
    return {**verdict, "episode": ex.episode()}


SURFACES = ("table", "desk", "counter", "nightstand", "dresser", "tv stand", "coffee table")


def choose_episode(
    world: Any, cfg: Config, rng: np.random.Generator
) -> tuple[tuple[float, float, float], str, str] | None:
    """(start, object key, target key): a visible object narrower than the gripper and a
    furniture top, both with labels unique in the room and reachable from one random start
    (the navigation benchmark's masks)."""
    from dovsg.manipulation import heuristic_grasps
    from dovsg.navigation import build_grid, layered_traversable, split_profile
    from dovsg.navigation.bench import (
        REACH_MARGIN_M,
        START_CLEARANCE_M,
        _targets,
        feasible_starts,
        oracle_voxels,
    )
    from dovsg.sim.sim_robot import SimRobot

    nav = cfg.navigation
    voxels = oracle_voxels(world, cfg)
    grid = build_grid(voxels, nav)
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
    _, free = layered_traversable(voxels, drive_bands, nav)
    _, turn_free = layered_traversable(voxels, profile, nav)
    # the phrases are the labels, so only labels that name one instance are unambiguous
    counts: dict[str, int] = {}
    for i in world.instances:
        counts[i.label] = counts.get(i.label, 0) + 1
    surfaces = [
        i
        for i in world.instances
        if i.category == "furniture" and i.label in SURFACES and counts[i.label] == 1
    ]
    for obj in _targets(world, rng, 50, 1.0):
        if counts[obj.label] != 1:
            continue
        if heuristic_grasps(_top_surface(world, obj), cfg.manipulation)[0].width_m >= opening:
            continue
        lo, hi = world.aabb(obj)
        mask_o = np.zeros(grid.shape, dtype=bool)
        ok = feasible_starts(grid, free, turn_free, starts, lo, hi, REACH_MARGIN_M)
        mask_o[ok[:, 0], ok[:, 1]] = True
        for tgt in rng.permutation(len(surfaces)):
            t = surfaces[int(tgt)]
            tlo, thi = world.aabb(t)
            if lo[0] >= tlo[0] and hi[0] <= thi[0] and lo[1] >= tlo[1] and hi[1] <= thi[1]:
                continue  # the object already stands on it
            both = feasible_starts(grid, free, turn_free, mask_o, tlo, thi, REACH_MARGIN_M)
            if len(both):
                sxy = grid.centre_of(both[rng.integers(len(both))])
                return (
                    (float(sxy[0]), float(sxy[1]), float(rng.uniform(-np.pi, np.pi))),
                    obj.key,
                    t.key,
                )
    return None


def run_skills_bench(
    cfg: Config, rooms: tuple[str, ...] = ("office", "kitchen"), seeds: int = 5
) -> dict[str, Any]:
    """Rates ``nav``, ``pick``, ``place`` over one chosen episode per (room, seed); a later
    stage counts as failed when an earlier one failed."""
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.sim_robot import SimRobot

    episodes: list[dict[str, Any]] = []
    for room in rooms:
        for seed in range(seeds):
            with generate_settled(room, seed, cfg) as world:
                choice = choose_episode(world, cfg, np.random.default_rng(seed))
                if choice is None:
                    episodes.append({"room": room, "seed": seed, "chosen": False})
                    continue
                start, obj, tgt = choice
                robot = SimRobot(world, cfg=cfg, start=start, seed=seed)
                try:
                    out = pick_place_episode(world, robot, obj, tgt, cfg)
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
    run = [e for e in episodes if e["chosen"]]

    def rate(key: str) -> float | None:
        return float(np.mean([bool(e[key]) for e in run])) if run else None

    return {
        "nav": rate("nav"),
        "pick": rate("pick"),
        "place": rate("place"),
        "episodes_run": len(run),
        "no_episode": [f"{e['room']}/{e['seed']}" for e in episodes if not e["chosen"]],
        "episodes": episodes,
    }
