"""What a scene change may look at: the world, the scan's viewpoints and what they saw, the
robot's stand-off stops around a place and how much of an object their views show.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.sim.kinematics import quat_to_matrix
from dovsg.sim.render import render
from dovsg.sim.robot import RobotDescription, load_robot
from dovsg.sim.scan import min_visible_pixels
from dovsg.sim.trajectory import standoff_base_poses
from dovsg.sim.world import Instance, SimWorld
from dovsg.types import Intrinsics

LEVELS = ("minor", "appearance", "positional")
SETTLE_STEPS = 120


@dataclass
class Context:
    """What a change may look at: the world, the viewpoints of the scan and what they saw."""

    world: SimWorld
    cfg: Config
    intr: Intrinsics
    scan_poses: list[NDArray[np.float64]]
    seen: dict[int, dict[int, int]]  # instance -> frame -> pixels in the initial scan
    robot: RobotDescription
    rng: np.random.Generator
    min_pixels: int = 0
    stops: list[NDArray[np.float64]] = field(default_factory=list)  # base poses worth observing
    nameable: Callable[[Instance], bool] | None = None  # trials: objects an instruction can name

    def ever_seen(self, inst: Instance) -> bool:
        return max(self.seen.get(inst.instance_id, {}).values(), default=0) >= self.min_pixels

    def best_frames(self, inst: Instance, k: int = 3) -> list[int]:
        px = self.seen.get(inst.instance_id, {})
        return [f for f, n in sorted(px.items(), key=lambda kv: -kv[1])[:k] if n >= self.min_pixels]

    def pixels(self, pose: NDArray[np.float64], inst: Instance) -> int:
        s = self.cfg.sim
        view = render(self.world, pose, self.intr, s.near_m, s.far_m)
        return int((view.instances == inst.instance_id).sum())


def pose_record(world: SimWorld, inst: Instance) -> list[list[float]]:
    p, c = world.p, world.client
    if inst.link >= 0:
        st = p.getLinkState(inst.uid, inst.link, computeForwardKinematics=True, physicsClientId=c)
        pos, orn = st[4], st[5]
    else:
        pos, orn = p.getBasePositionAndOrientation(inst.uid, physicsClientId=c)
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(orn)
    m[:3, 3] = pos
    return np.round(m, 6).tolist()


def overlaps_others(world: SimWorld, key: str) -> bool:
    """Does object ``key`` interpenetrate anything other than what it stands on?"""
    p, c = world.p, world.client
    uid = world.uid_of[key]
    lo, hi = p.getAABB(uid, -1, physicsClientId=c)
    for other in sorted({u for u, _ in p.getOverlappingObjects(lo, hi, physicsClientId=c) or []}):
        if other == uid:
            continue
        for cp in p.getClosestPoints(uid, other, 0.0, physicsClientId=c) or []:
            if cp[8] < -0.004:
                return True
    return False


def free_stops(ctx: Context, target: NDArray[np.float64]) -> list[NDArray[np.float64]]:
    """Stand-off base poses around ``target`` whose footprint is on free floor."""
    w = ctx.world
    room = w.spec.room
    r = ctx.robot.base_radius_m
    boxes = [w.aabb(i) for i in w.instances if i.category == "furniture"]
    out = []
    for dist in (ctx.robot.standoff_m, ctx.robot.standoff_m + 0.35):
        for base in standoff_base_poses(target[:2], dist + r, n=12):
            x, y = base[:2, 3]
            if abs(x) > room.width / 2 - r or abs(y) > room.depth / 2 - r:
                continue
            if any(
                x > lo[0] - r and x < hi[0] + r and y > lo[1] - r and y < hi[1] + r
                for lo, hi in boxes
            ):
                continue
            out.append(base)
    return out


def visible_from_stops(
    ctx: Context, inst: Instance, stops: list[NDArray[np.float64]]
) -> tuple[int, NDArray[np.float64] | None]:
    """Most pixels of ``inst`` over the robot's observation views at ``stops``."""
    best, where = 0, None
    for base in stops:
        for _, cam in ctx.robot.cameras_at(base):
            n = ctx.pixels(cam, inst)
            if n > best:
                best, where = n, base
    return best, where


def instance_centre(world: SimWorld, inst: Instance) -> NDArray[np.float64]:
    lo, hi = world.aabb(inst)
    return (lo + hi) / 2


def scan_viewpoints(
    run: Path,
) -> tuple[list[NDArray[np.float64]], Intrinsics, dict[int, dict[int, int]]]:
    index = json.loads((run / "scan.json").read_text(encoding="utf-8"))
    poses = [np.asarray(f["camera_to_world"], dtype=np.float64) for f in index["frames"]]
    intr = Intrinsics.from_dict(index["intrinsics"])
    vis = json.loads((run / "gt" / "visibility.json").read_text(encoding="utf-8"))
    seen = {int(k): {int(f): int(n) for f, n in v.items()} for k, v in vis["pixels"].items()}
    return poses, intr, seen


def make_context(world: SimWorld, run: Path, cfg: Config, rng: np.random.Generator) -> Context:
    poses, intr, seen = scan_viewpoints(run)
    return Context(world, cfg, intr, poses, seen, load_robot(), rng, min_visible_pixels(cfg, intr))
