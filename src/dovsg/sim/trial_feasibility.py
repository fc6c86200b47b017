"""Whether a drawn long-term trial can be carried out, judged cheaply (plans, renders and arm
motions, no mapping); used by the executable draw of :mod:`dovsg.sim.trials`.

* :class:`Reach`: which start cells reach a goal near each target, on the grid the executor
  plans on (a map's voxels and floor evidence) or on the oracle grid of the true geometry
  (:class:`BothReach` asks both); one grid per run, cached (:func:`reach_of`).
* :func:`why_not_doable`: the Go to stances along the plan, the modified object seen well
  enough from task 1's stances and by the room's scan, and the arm reaching a grasp of it.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.config import Config
from dovsg.sim.world import Instance, SimWorld

# ours: the modified object must be mappable where it is after the change (dovsg maps it from
# the robot's views at task 1's stances with a single detection of >= min_voxels, rebuild
# from the room's scan with mapping.min_detections): in a view, this many times the
# 'visible' pixel count; in the scan, in this many frames (2x the 3 detections the mapping
# needs, as the oracle misses 10 % and half the frames are mapped)
OBSERVE_PIXELS_FACTOR = 3
SCAN_MIN_FRAMES = 6
GRASP_MARGIN_M = 0.01  # ours: an object's narrow side must be this much under the opening


class Reach:
    """Which start cells reach a goal near a box: on the grid of ``voxels`` (a map's, as the
    executor plans on it) or of the navigation benchmark's oracle voxels."""

    def __init__(
        self,
        world: SimWorld,
        cfg: Config,
        voxels: Sequence[Any] | None = None,
        floor_xy: Any = None,
    ) -> None:
        from dovsg.navigation import build_grid, robot_masks
        from dovsg.navigation.bench import START_CLEARANCE_M, height_profile, oracle_voxels
        from dovsg.sim.sim_robot import SimRobot

        nav = cfg.navigation
        voxels = list(oracle_voxels(world, cfg) if voxels is None else voxels)
        # a map's floor evidence bounds its grid as it bounds the executor's
        self.floor_xy = floor_xy
        self.grid = build_grid(voxels, nav, floor_xy=floor_xy)
        self.starts = self.grid.traversable(START_CLEARANCE_M)
        cells = np.argwhere(self.starts)
        self.ok = bool(len(cells))
        if not self.ok:
            return
        from dovsg.robot.protocol import RobotError

        probe = None
        for cell in cells[:: max(1, len(cells) // 40)]:  # a free pose in the true world
            s0 = self.grid.centre_of(cell)
            try:
                probe = SimRobot(world, cfg=cfg, start=(float(s0[0]), float(s0[1]), 0.0))
                break
            except RobotError:
                continue
        if probe is None:
            self.ok = False
            return
        try:
            profile = height_profile(probe, cfg)
            self.opening = probe.description.gripper_width_m
            base_r = probe.description.base_radius_m
            self.base_r = base_r
        finally:
            probe.remove()
        # the executor's own masks (dovsg.robot.executor plans on robot_masks too)
        masks = robot_masks(voxels, profile, base_r, nav, floor_xy=floor_xy)
        self.free, self.turn_free = masks.free, masks.turn_free
        if masks.free.shape != self.starts.shape:  # one grid for starts and masks
            self.grid = masks.grid
            self.starts = masks.grid.traversable(START_CLEARANCE_M)

    def _components(self, world: SimWorld, inst: Instance) -> set[int]:
        """Free-space components holding a turn-safe goal cell near ``inst``'s box."""
        from dovsg.navigation.bench import REACH_MARGIN_M

        lo, hi = world.aabb(inst)
        near = (
            np.linalg.norm(self._xy - np.clip(self._xy, lo[:2], hi[:2]), axis=1) <= REACH_MARGIN_M
        )
        got = np.unique(self._labels[self._rc[near, 0], self._rc[near, 1]])
        return {int(g) for g in got if g > 0}

    def starts_for(self, world: SimWorld, insts: list[Instance]) -> np.ndarray:
        """(N, 2) start cells from which every one of ``insts`` is reachable (same free-space
        component as a turn-safe goal cell near each: the navigation benchmark's test)."""
        from scipy import ndimage

        if not hasattr(self, "_labels"):
            self._labels, _ = ndimage.label(self.free)
            self._rc = np.argwhere(self.free & self.turn_free)
            self._xy = self.grid.centre_of(self._rc)
        comps: set[int] | None = None
        for inst in insts:
            c = self._components(world, inst)
            comps = c if comps is None else comps & c
        if not comps:
            return np.zeros((0, 2), dtype=np.int64)
        return np.argwhere(self.starts & np.isin(self._labels, sorted(comps)))

    def accepts(self, world: SimWorld, insts: list[Instance], xy: np.ndarray) -> np.ndarray:
        """(N,) which world points ``xy`` (N, 2) are start cells of :meth:`starts_for`."""
        cells = self.starts_for(world, insts)
        if not len(cells):
            return np.zeros(len(xy), dtype=bool)
        mask = np.zeros(self.grid.shape, dtype=bool)
        mask[cells[:, 0], cells[:, 1]] = True
        rc = self.grid.cell_of(xy)
        ok = self.grid.inside(rc)
        out = np.zeros(len(xy), dtype=bool)
        out[ok] = mask[rc[ok, 0], rc[ok, 1]]
        return out

    def stance(
        self, world: SimWorld, cfg: Config, xy: Sequence[float], inst: Instance, points: Any = None
    ) -> tuple[float, float, float] | None:
        """Where a Go to from ``xy`` to ``inst`` would stop (x, y, yaw), planned as the
        executor plans (the same masks, standoff and goal distances) on this grid, towards
        ``points`` (the map object's, what the executor grounds on) or else points of the
        instance's true box; None when no plan exists."""
        from dovsg.navigation import NavigationError, plan_path

        nav = cfg.navigation
        lo, hi = world.aabb(inst)
        axes = [
            np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / 0.02)) + 1))
            for i in range(3)
        ]
        pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        if points is not None and len(points):
            pts = np.asarray(points, dtype=np.float64)
        try:
            plan = plan_path(
                self.grid,
                self.base_r,
                (float(xy[0]), float(xy[1])),
                pts,
                nav.standoff_m,
                max_distance_m=nav.max_goal_distance_m,
                free=self.free,
                turn_free=self.turn_free,
                fallback_distance_m=nav.fallback_goal_distance_m,
            )
        except NavigationError:
            return None
        return float(plan.goal.x), float(plan.goal.y), float(plan.goal.yaw)

    def graspable(self, world: SimWorld, inst: Instance) -> bool:
        """The object's narrow side (in its own frame for primitives; a rotated box's world
        AABB overstates it) fits the open gripper."""
        spec = world.spec.object_by_key(inst.key)
        if spec.shape == "box":
            width = 2 * min(spec.size[0], spec.size[1])
        elif spec.shape in ("cylinder", "capsule", "sphere"):
            width = 2 * spec.size[0]
        else:
            lo, hi = world.aabb(inst)
            width = float(np.min(hi[:2] - lo[:2]))
        return width < self.opening - GRASP_MARGIN_M


class BothReach:
    """Reachable on the map's grid (what the executor plans on) **and** on the oracle grid
    of the true geometry: a map misses parts (a desk's far end, legs, an opened drawer), and
    a target the map alone calls reachable may need the base where the furniture really is."""

    def __init__(self, mapped: Reach, oracle: Reach) -> None:
        self.mapped, self.oracle = mapped, oracle
        self.grid, self.ok = mapped.grid, mapped.ok and oracle.ok
        self.opening = getattr(mapped, "opening", 0.0)

    def starts_for(self, world: SimWorld, insts: list[Instance]) -> np.ndarray:
        cells = self.mapped.starts_for(world, insts)
        if not len(cells):
            return cells
        keep = self.oracle.accepts(world, insts, self.grid.centre_of(cells))
        return cells[keep]

    def graspable(self, world: SimWorld, inst: Instance) -> bool:
        return self.mapped.graspable(world, inst)

    def stance(
        self, world: SimWorld, cfg: Config, xy: Sequence[float], inst: Instance, points: Any = None
    ) -> tuple[float, float, float] | None:
        return self.mapped.stance(world, cfg, xy, inst, points)


_REACH: dict[str, Reach] = {}


def reach_of(
    run: Path,
    world: SimWorld,
    cfg: Config,
    voxels: Sequence[Any] | None = None,
    floor_xy: Any = None,
) -> Reach | BothReach:
    """One reachability grid per run (ours, for speed: it takes ~10 s). It is built on the
    world before the change; changes move small objects, which barely alter the floor plan,
    and the targets' own boxes are taken from the changed world. With a map's ``voxels`` a
    start must reach every target on the map's grid and on the oracle grid."""
    oracle_key = f"{Path(run).resolve()}:oracle"
    if oracle_key not in _REACH:
        _REACH[oracle_key] = Reach(world, cfg, None)
    if voxels is None:
        return _REACH[oracle_key]
    key = f"{Path(run).resolve()}:{id(voxels)}:{id(floor_xy)}"
    if key not in _REACH:
        _REACH[key] = Reach(world, cfg, voxels, floor_xy)
    return BothReach(_REACH[key], _REACH[oracle_key])


def why_not_doable(
    ctx: Any,
    reach: BothReach,
    cfg: Config,
    a: Instance,
    b: Instance,
    x: Instance,
    start: Sequence[float],
    level: str,
    points: Callable[[str], Any] | None = None,
) -> str:
    """Why an executable draw cannot be carried out ('' when it can), judged cheaply (plans,
    renders and arm motions, no mapping): the Go to stances along the plan (start -> a -> b
    -> x, planned as the executor plans on the initial map), the modified object seen well
    enough from task 1's stances (dovsg) and by the room's scan (rebuild), and the arm
    reaching a grasp of task 1's object and of the modified one from their stances."""
    from dovsg.robot.base_motion import pose_to_matrix

    world = ctx.world

    def pts(i: Instance) -> Any:
        return None if points is None else points(i.gt_id)

    sa = reach.stance(world, cfg, start[:2], a, pts(a))
    if sa is not None and not arm_reaches(world, cfg, sa, a, pts(a)):
        # task 1's object too, grasped on the map's points as the executor grasps it (a
        # glasses case on a 0.9 m cabinet top, named by its support, passed on its true box
        # but had no pre-grasp the arm could take from its map points: every method failed)
        return "no grasp of task 1's object reachable from its stance"
    sb = None if sa is None else reach.stance(world, cfg, sa[:2], b, pts(b))
    sx = None if sb is None else reach.stance(world, cfg, sb[:2], x)  # x moved: its true box
    if sx is None:
        return "no Go to plan along the tasks"
    need = OBSERVE_PIXELS_FACTOR * ctx.min_pixels
    seen = max(
        ctx.pixels(cam, x)
        for st in (sa, sb)
        if st is not None
        for _, cam in ctx.robot.cameras_at(pose_to_matrix(st[0], st[1], st[2]))
    )
    if seen < need:
        return "modified object too small in the views at task 1's stances"
    frames = 0 if level != "appearance" else SCAN_MIN_FRAMES
    lo, hi = world.aabb(x)
    # (an Appearance is the content of an opened drawer: the scan's hand-held path, 1.45 m
    # high, never looks into one; the robot's views at the stop do)
    for pose in ctx.scan_poses if frames < SCAN_MIN_FRAMES else []:
        # render only the frames whose image the object's box projects into
        frames += in_image(pose, ctx.intr, lo, hi) and ctx.pixels(pose, x) >= need
        if frames >= SCAN_MIN_FRAMES:
            break
    if frames < SCAN_MIN_FRAMES:
        return "modified object seen by too few scan frames where it is now"
    if not arm_reaches(world, cfg, sx, x):
        return "no grasp of the modified object reachable from its stance"
    return ""


def in_image(camera_to_world: Any, intr: Any, lo: Any, hi: Any) -> bool:
    """Some corner of the box ``lo``..``hi`` projects into the image (OpenCV camera axes)."""
    corners = np.array(
        [[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]
    )
    inv = np.linalg.inv(np.asarray(camera_to_world, dtype=np.float64))
    cam = corners @ inv[:3, :3].T + inv[:3, 3]
    front = cam[:, 2] > 0.05
    if not front.any():
        return False
    u = intr.fx * cam[front, 0] / cam[front, 2] + intr.cx
    v = intr.fy * cam[front, 1] / cam[front, 2] + intr.cy
    return bool(np.any((u >= 0) & (u < intr.width) & (v >= 0) & (v < intr.height)))


def arm_reaches(
    world: SimWorld,
    cfg: Config,
    stance: tuple[float, float, float],
    inst: Instance,
    points: Any = None,
) -> bool:
    """Whether the arm, with the base at ``stance``, reaches a pre-grasp and the grasp of
    ``inst`` as the executor's Pick up plans them (:func:`dovsg.robot.skill_pick.grasp_reach`:
    every ranked candidate, the pre-grasp and its half, from above when the swing hits a
    neighbour, the line in, one step closer when a candidate failed on reach; nothing is
    closed), on the points the long-term executor grasps (``run_task(live_grasp=True)``):
    the live views' points of the object (the robot looks; oracle masks of its label near
    the centroid of ``points``), else ``points``.

    ``points`` (world frame) are the map object's (task 1's object, as the executor grounds
    it); without them points of ``inst``'s true box stand in (the modified object: the map
    has it where it was). No grasp of the live or map points fails the pick too; a true box
    the heuristic cannot grasp passes (the pick will tell)."""
    from dovsg.manipulation import GraspError
    from dovsg.robot.protocol import RobotError
    from dovsg.robot.skill_pick import grasp_reach
    from dovsg.sim.sim_robot import SimRobot

    try:
        robot = SimRobot(world, cfg=cfg, start=stance)
    except RobotError:
        return False  # the stance the map's grid allows collides in the true world
    mapped = points is not None and len(points) > 0
    try:
        with tempfile.TemporaryDirectory(prefix="dovsg-arm-") as work:
            if mapped:
                pts = np.asarray(points, dtype=np.float64)
            else:
                lo, hi = world.aabb(inst)
                axes = [np.linspace(lo[i], hi[i], 6) for i in range(3)]
                pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            here = _ExecutorPoints(robot, cfg, inst.label, pts, Path(work))
            try:
                return grasp_reach(robot, cfg, here, pts.mean(axis=0)).ok
            except GraspError:
                # no grasp of what the executor would grasp; a true box the heuristic
                # cannot grasp stands for the object poorly (the pick will tell)
                return not (mapped or here.seen_live)
    finally:
        robot.remove()


def _to_base(robot: Any, pts: np.ndarray) -> np.ndarray:
    inv = np.linalg.inv(robot.base_pose())
    return np.asarray(pts @ inv[:3, :3].T + inv[:3, 3], dtype=np.float64)


_ENCODERS: dict[str, Any] = {}


class _ExecutorPoints:
    """The points Pick up grasps (:meth:`dovsg.robot.skill_pick.PickSkill._grasp_points`):
    live perception's when it finds the object (masks of its label near the centroid of
    ``pts``), else ``pts`` (the map's, or the true box's); in the base frame where the robot
    stands when called. ``seen_live``: the last call's came from the live views."""

    def __init__(self, robot: Any, cfg: Config, label: str, pts: np.ndarray, work: Path) -> None:
        from dovsg.perception.text import build_text_encoder
        from dovsg.planning.grounding import Grounded
        from dovsg.robot.live_perception import LivePerception

        key = cfg.perception.text_encoder  # the model loads once per process
        if key not in _ENCODERS:
            _ENCODERS[key] = build_text_encoder(cfg.perception)
        self.robot, self.pts, self.seen_live = robot, pts, False
        self.live = LivePerception(robot, cfg, _ENCODERS[key], work)
        self.target = Grounded(label, "map", label, 1.0, pts, pts.mean(axis=0))

    def __call__(self) -> np.ndarray:
        got, _ = self.live.target_points(self.target)
        self.seen_live = got is not None
        return _to_base(self.robot, self.pts) if got is None else np.asarray(got, np.float64)
