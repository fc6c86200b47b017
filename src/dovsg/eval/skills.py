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
