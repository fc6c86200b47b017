"""The navigation benchmark: planning time on a 10 m x 10 m grid, and closed-loop success in
the simulated rooms (``dovsg bench navigation``).

Success of one episode is the issue's arrival criterion: the base's **true** pose stops
within ``success_distance_m`` (0.6 m) of the nearest ground-truth surface point of the
target (its world AABB), facing that point within ``success_yaw_deg`` (15 degrees), with no
collision on the way. The map is an oracle: every link's ground-truth AABB voxelised at 1 cm
(one layer at the top of its part inside the height band, which is what a table top gives
the mapper), so the benchmark measures planning and control, not mapping.
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.navigation.follower import PathFollower, drive
from dovsg.navigation.grid import (
    BandRadius,
    NavigationError,
    OccupancyGrid,
    build_grid,
    robot_masks,
)
from dovsg.navigation.planner import PlanCosts, astar, cost_map, plan_path

SUCCESS_DISTANCE_M = 0.6  # issue 11, item 6
SUCCESS_YAW_DEG = 15.0  # issue 11, item 6
ROOMS = ("kitchen", "living_room", "office", "bedroom")
REACH_MARGIN_M = 0.55  # ours: a goal this close leaves 5 cm for drift against the 0.6 m test
START_CLEARANCE_M = 0.5  # ours: random starts this far from anything, so the arm fits too


@dataclass(frozen=True)
class Episode:
    room: str
    seed: int
    target: str
    start: tuple[float, float, float]
    success: bool
    distance_m: float
    yaw_error_deg: float
    collided: bool
    plan_ms: float
    steps: int
    message: str = ""
    goal: tuple[float, float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def random_grid_plan_ms(repeats: int = 3, seed: int = 0, radius_m: float = 0.25) -> float:
    """Median A* time (ms) corner to corner on a 10 m x 10 m (200 x 200 cells) grid with
    random furniture-sized boxes (inflation, cost map and search; no shortening)."""
    rng = np.random.default_rng(seed)
    n = 200
    blocked = np.zeros((n, n), dtype=bool)
    for _ in range(25):
        r, c = rng.integers(20, n - 30, size=2)
        h, w = rng.integers(6, 24, size=2)
        blocked[r : r + h, c : c + w] = True
    grid = OccupancyGrid(np.zeros(2), 0.05, blocked, np.ones_like(blocked))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        free = grid.traversable(radius_m)
        free[5:8, 5:8] = free[-8:-5, -8:-5] = True
        path = astar(free, cost_map(grid, PlanCosts()), (6, 6), (n - 7, n - 7))
        times.append((time.perf_counter() - t0) * 1e3)
        if path is None:
            raise NavigationError("benchmark grid has no corner-to-corner path")
    return float(np.median(times))


def _layer(
    lo: NDArray[np.float64], hi: NDArray[np.float64], z: float, size: float
) -> NDArray[np.float64]:
    xs = np.arange(lo[0] + size / 2, hi[0], size)
    ys = np.arange(lo[1] + size / 2, hi[1], size)
    if not len(xs) or not len(ys):
        return np.zeros((0, 3))
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z)], axis=1)


def oracle_voxels(
    world: Any, cfg: Config, size: float = 0.01, layer_m: float = 0.03
) -> list[VoxelSet]:
    """Per link of every body: its AABB inside the navigation band, as 1 cm voxel layers
    every ``layer_m`` (a thin part such as a table top still gives one full layer)."""
    p, c = world.p, world.client
    nav = cfg.navigation
    out = []
    for uid in sorted({i.uid for i in world.instances}):
        for link in range(-1, p.getNumJoints(uid, physicsClientId=c)):
            lo, hi = (np.asarray(v) for v in p.getAABB(uid, link, physicsClientId=c))
            if hi[2] < nav.band_min_m or lo[2] > nav.band_max_m:
                continue
            # voxel centres must land inside the band, not on its edges
            z0 = max(float(lo[2]), nav.band_min_m + size)
            z1 = min(float(hi[2]), nav.band_max_m - size)
            zs = np.append(np.arange(z0, z1, layer_m), z1) if z1 > z0 else np.array([z1])
            pts = np.concatenate([_layer(lo, hi, float(z), size) for z in zs])
            if len(pts):
                out.append(VoxelSet.from_points(pts, size=size))
    return out


def height_profile(robot: Any, cfg: Config, margin_m: float = 0.02) -> list[BandRadius]:
    """The robot's floor-plane radius per height band, from its parts at the current (stowed)
    pose: the base disc up to the base height, then the reach of the arm links spanning each
    height interval (link AABBs at yaw 0, from the base centre), merged where within 3 cm.

    The simulated xArm6's home pose reaches ~0.39 m forward only above ~1 m; below that the
    robot is about as wide as its 0.25 m base, so tables can be approached closely."""
    from dovsg.robot.base_motion import matrix_to_pose

    p, c = robot.world.p, robot.world.client
    nav = cfg.navigation
    x, y, _ = matrix_to_pose(robot.true_base_pose())
    desc = robot.description
    parts = [(0.0, float(desc.base_height_m), float(desc.base_radius_m))]
    # measured with the base at yaw 0: the links' world boxes are then square to the base, the
    # tightest box bound (at 45 degrees a forward link's box corner reaches ~1.4x as far; the
    # profiles of the first long-term runs carried that, up to 0.43 m instead of 0.31 m)
    robot._apply_pose((x, y, 0.0))
    try:
        for link in robot._arm_links:
            lo, hi = p.getAABB(robot.arm_uid, link, physicsClientId=c)
            corners = np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]])
            reach = float(np.linalg.norm(corners - [x, y], axis=1).max())
            parts.append((float(lo[2]), float(hi[2]), reach))
    finally:
        robot._apply_pose()  # back where it stands
    cuts = sorted({nav.band_min_m, nav.band_max_m, *(z for a, b, _ in parts for z in (a, b))})
    cuts = [z for z in cuts if nav.band_min_m <= z <= nav.band_max_m]
    bands: list[BandRadius] = []
    for z0, z1 in itertools.pairwise(cuts):
        r = max((rr for a, b, rr in parts if a < z1 and b > z0), default=0.0) + margin_m
        if bands and abs(bands[-1].radius_m - r) < 0.03:
            last = bands.pop()
            bands.append(BandRadius(last.z_min_m, z1, max(last.radius_m, r)))
        else:
            bands.append(BandRadius(z0, z1, r))
    return bands


def _targets(world: Any, rng: np.random.Generator, count: int, band_max_m: float) -> list[Any]:
    """Small objects on surfaces that are not hidden, top below the band's top."""
    spec = world.spec
    hidden = {f"{f.key}/{s.part}" for f in spec.furniture for s in f.surfaces if s.hidden}
    picks = []
    for inst in world.instances:
        if inst.category != "object":
            continue
        o = spec.object_by_key(inst.key)
        if o.on is not None and o.on in hidden:
            continue
        _, hi = world.aabb(inst)
        if hi[2] <= band_max_m:
            picks.append(inst)
    order = rng.permutation(len(picks))
    return [picks[i] for i in order[:count]]


def _box_points(
    lo: NDArray[np.float64], hi: NDArray[np.float64], n: int = 6
) -> NDArray[np.float64]:
    axes = [np.linspace(a, b, n) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def _nearest_on_box(
    xy: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> NDArray[np.float64]:
    return np.clip(xy, lo[:2], hi[:2])


def _episode(
    robot: Any,
    grid: OccupancyGrid,
    free: NDArray[np.bool_],
    turn_free: NDArray[np.bool_],
    target: Any,
    cfg: Config,
) -> tuple[bool, float, float, bool, float, int, str, tuple[float, float, float] | None]:
    from dovsg.robot.base_motion import matrix_to_pose, wrap

    nav = cfg.navigation
    lo, hi = robot.world.aabb(target)
    start = matrix_to_pose(robot.true_base_pose())
    t0 = time.perf_counter()
    try:
        plan = plan_path(
            grid,
            0.0,
            start[:2],
            _box_points(lo, hi),
            nav.standoff_m,
            free=free,
            turn_free=turn_free,
        )
    except NavigationError as exc:
        return False, float("nan"), float("nan"), False, 0.0, 0, f"no plan: {exc}", None
    plan_ms = (time.perf_counter() - t0) * 1e3
    follower = PathFollower(plan.waypoints, plan.goal.yaw, nav)

    def send(v: float, w: float, dt: float) -> tuple[bool, str]:
        res = robot.move_base_velocity(v, w, dt)
        return bool(res.ok), res.reason

    res = drive(follower, lambda: matrix_to_pose(robot.base_pose()), send)
    x, y, yaw = matrix_to_pose(robot.true_base_pose())
    near = _nearest_on_box(np.array([x, y]), lo, hi)
    dist = float(np.hypot(*(near - [x, y])))
    look = float(np.arctan2(near[1] - y, near[0] - x))
    yaw_err = float(abs(np.rad2deg(wrap(look - yaw)))) if dist > 1e-6 else 0.0
    ok = res.reached and not res.collided
    ok = ok and dist <= SUCCESS_DISTANCE_M and yaw_err <= SUCCESS_YAW_DEG
    goal = (plan.goal.x, plan.goal.y, plan.goal.yaw)
    return bool(ok), dist, yaw_err, res.collided, plan_ms, res.steps, res.message, goal


def feasible_starts(
    grid: OccupancyGrid,
    free: NDArray[np.bool_],
    turn_free: NDArray[np.bool_],
    starts: NDArray[np.bool_],
    target_lo: NDArray[np.float64],
    target_hi: NDArray[np.float64],
    reach_m: float,
) -> NDArray[np.int64]:
    """(N, 2) start cells from which a goal within ``reach_m`` of the target box is
    reachable (same 4-connected component of ``free`` as a turn-safe cell that close)."""
    from scipy import ndimage

    labels, _ = ndimage.label(free)
    rc = np.argwhere(free & turn_free)
    xy = grid.centre_of(rc)
    near = np.linalg.norm(xy - np.clip(xy, target_lo[:2], target_hi[:2]), axis=1) <= reach_m
    good = np.unique(labels[rc[near, 0], rc[near, 1]])
    good = good[good > 0]
    return np.argwhere(starts & np.isin(labels, good))


def run_room(room: str, seed: int, cfg: Config, pairs: int) -> tuple[list[Episode], list[str]]:
    """``pairs`` episodes in one room: a visible small object as the target, a random start
    (seeded, well away from anything) from which the target can be reached, planned with the
    robot's :func:`height_profile`. Also returns the targets no start can reach (a robot this
    wide cannot get there: a room-layout fact, reported, not an episode)."""
    from dovsg.sim.scan import generate_settled
    from dovsg.sim.sim_robot import SimRobot

    rng = np.random.default_rng(seed)
    nav = cfg.navigation
    out: list[Episode] = []
    unreachable: list[str] = []
    with generate_settled(room, seed, cfg) as world:
        voxels = oracle_voxels(world, cfg)
        grid = build_grid(voxels, nav)
        starts = grid.traversable(START_CLEARANCE_M)
        s0 = grid.centre_of(np.argwhere(starts)[0])
        probe = SimRobot(world, cfg=cfg, start=(float(s0[0]), float(s0[1]), 0.0), seed=seed)
        try:
            profile = height_profile(probe, cfg)
            base_r = probe.description.base_radius_m
        finally:
            probe.remove()
        masks = robot_masks(voxels, profile, base_r, nav)  # the executor's own masks
        free, turn_free = masks.free, masks.turn_free
        for target in _targets(world, rng, pairs, nav.band_max_m):
            lo, hi = world.aabb(target)
            ok = feasible_starts(grid, free, turn_free, starts, lo, hi, REACH_MARGIN_M)
            if not len(ok):
                unreachable.append(f"{room}/{target.key}")
                continue
            sxy = grid.centre_of(ok[rng.integers(len(ok))])
            start = (float(sxy[0]), float(sxy[1]), float(rng.uniform(-np.pi, np.pi)))
            robot = SimRobot(world, cfg=cfg, start=start, seed=seed)
            try:
                result = _episode(robot, grid, free, turn_free, target, cfg)
            finally:
                robot.remove()
            out.append(Episode(room, seed, target.key, start, *result))
    return out, unreachable


def run_navigation_bench(
    cfg: Config,
    rooms: tuple[str, ...] = ROOMS,
    seed: int = 0,
    pairs: int = 3,
) -> dict[str, Any]:
    """The benchmark's results: ``plan_ms`` (10 m grid), ``success_rate`` and the episodes."""
    plan_ms = random_grid_plan_ms(seed=seed, radius_m=0.25)
    episodes: list[Episode] = []
    unreachable: list[str] = []
    for room in rooms:
        eps, unr = run_room(room, seed, cfg, pairs)
        episodes += eps
        unreachable += unr
    rate = float(np.mean([e.success for e in episodes])) if episodes else 0.0
    return {
        "plan_ms": plan_ms,
        "success_rate": rate,
        "episodes_run": len(episodes),
        "collisions": int(sum(e.collided for e in episodes)),
        "unreachable_targets": unreachable,
        "room_plan_ms_median": float(np.median([e.plan_ms for e in episodes]))
        if episodes
        else None,
        "episodes": [e.to_dict() for e in episodes],
    }


def write_navigation_bench(out: Any, results: dict[str, Any], cfg: Config) -> dict[str, Any]:
    """``results`` as the benchmark JSON at ``out`` and a Markdown table beside it."""
    from pathlib import Path

    from dovsg.eval.benchio import bench_document, markdown_table, write_bench

    doc = bench_document("navigation", results, cfg)
    rows = [
        [
            e["room"],
            e["target"],
            "yes" if e["success"] else "no",
            e["distance_m"],
            e["yaw_error_deg"],
            "yes" if e["collided"] else "no",
            e["plan_ms"],
            e["steps"],
        ]
        for e in results["episodes"]
    ]
    head = (
        f"# Navigation benchmark\n\nA* on a 10 m x 10 m grid (200 x 200 cells, 25 random boxes): "
        f"**plan_ms = {results['plan_ms']:.1f}** (median of 3). Closed loop in the simulated "
        f"rooms (oracle map, SimRobot with drift, PID follower at 20 Hz): **success_rate = "
        f"{results['success_rate']:.2f}** over {results['episodes_run']} episodes, "
        f"{results['collisions']} collisions. Targets no start can reach with this robot's "
        f"footprint (not counted): {', '.join(results['unreachable_targets']) or 'none'}.\n\n"
    )
    table = markdown_table(
        ["room", "target", "success", "dist m", "yaw err deg", "collision", "plan ms", "ticks"],
        rows,
    )
    write_bench(Path(out), doc, head + table + "\n")
    return doc
