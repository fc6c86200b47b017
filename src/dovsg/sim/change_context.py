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
    min_views: int | None = None  # views of a stop that must show a change (None: the config's)

    def ever_seen(self, inst: Instance) -> bool:
        return max(self.seen.get(inst.instance_id, {}).values(), default=0) >= self.min_pixels

    def best_frames(self, inst: Instance, k: int = 3) -> list[int]:
        px = self.seen.get(inst.instance_id, {})
        return [f for f, n in sorted(px.items(), key=lambda kv: -kv[1])[:k] if n >= self.min_pixels]

    def pixels(self, pose: NDArray[np.float64], inst: Instance) -> int:
        s = self.cfg.sim
        if not may_show(body_aabb(self.world, inst.uid), pose, self.intr, s.near_m, s.far_m):
            return 0  # most stops' views miss the object entirely: no render needed
        view = render(self.world, pose, self.intr, s.near_m, s.far_m)
        return int((view.instances == inst.instance_id).sum())


def body_aabb(world: SimWorld, uid: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World AABB of a whole body (its base and every link): it holds any instance on it."""
    p, c = world.p, world.client
    boxes = [
        p.getAABB(uid, link, physicsClientId=c)
        for link in range(-1, p.getNumJoints(uid, physicsClientId=c))
    ]
    return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


FRUSTUM_MARGIN_PX = 2.0  # ours: beyond the renderer's one-pixel row offset (sim/render.py)


def may_show(
    box: tuple[NDArray[np.float64], NDArray[np.float64]],
    camera_to_world: NDArray[np.float64],
    intr: Intrinsics,
    near: float,
    far: float,
) -> bool:
    """False only when the box lies wholly outside the camera's view frustum (every corner on
    the outer side of one of its six planes), so a render could not show any of it; True may
    still render nothing (occlusion, a box corner case)."""
    lo, hi = box
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    rot, t = camera_to_world[:3, :3], camera_to_world[:3, 3]
    x, y, z = ((corners - t) @ rot).T  # camera frame (OpenCV: x right, y down, z forward)
    m = FRUSTUM_MARGIN_PX
    # each inequality holds inside the frustum: u >= -m, u <= W + m, v likewise, near <= z <= far
    inside = (
        intr.fx * x + (intr.cx + m) * z >= 0,
        intr.fx * x + (intr.cx - intr.width - m) * z <= 0,
        intr.fy * y + (intr.cy + m) * z >= 0,
        intr.fy * y + (intr.cy - intr.height - m) * z <= 0,
        z >= near,
        z <= far,
    )
    return all(bool(side.any()) for side in inside)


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
    ctx: Context,
    inst: Instance,
    stops: list[NDArray[np.float64]],
    views: int | None = None,
) -> tuple[int, NDArray[np.float64] | None]:
    """How well the best of ``stops`` shows ``inst``, and that stop.

    The measure is the pixels of the ``views``-th best observation view at a stop (default
    ``ctx.min_views``, else ``sim.visible_min_views``): with 2, an object only one view of the
    stop shows scores that view's second, i.e. ~0. A memory update makes a new object only from
    two or more detections (the paper's fusion rule), so a change only one view shows is not
    observable to any method that follows it (ours)."""
    if views is None:
        views = ctx.cfg.sim.visible_min_views if ctx.min_views is None else ctx.min_views
    need = max(1, views)
    best, where = 0, None
    for base in stops:
        counts = sorted(
            (ctx.pixels(cam, inst) for _, cam in ctx.robot.cameras_at(base)), reverse=True
        )
        n = counts[need - 1] if len(counts) >= need else 0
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
