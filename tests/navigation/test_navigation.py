from __future__ import annotations

import itertools

import numpy as np
import pytest

from dovsg.config import NavigationConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.navigation import (
    NavigationError,
    OccupancyGrid,
    PathFollower,
    astar,
    build_grid,
    drive,
    plan_path,
    unicycle_step,
)
from dovsg.navigation.planner import cost_map, line_free, shorten


def _box_voxels(
    lo: tuple[float, float, float], hi: tuple[float, float, float], step: float = 0.01
) -> VoxelSet:
    axes = [np.arange(a + step / 2, b, step) for a, b in zip(lo, hi, strict=True)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    return VoxelSet.from_points(pts, size=step)


def _room(w: float = 4.0, d: float = 4.0) -> list[VoxelSet]:
    """Four 5 cm thick walls, 1.5 m high, as voxel sets (2 cm voxels, to stay small)."""
    t, h, s = 0.05, 1.5, 0.02
    return [
        _box_voxels((0, 0, 0), (w, t, h), s),
        _box_voxels((0, d - t, 0), (w, d, h), s),
        _box_voxels((0, 0, 0), (t, d, h), s),
        _box_voxels((w - t, 0, 0), (w, d, h), s),
    ]


def _open_grid(h: int, w: int) -> OccupancyGrid:
    blocked = np.zeros((h, w), dtype=bool)
    return OccupancyGrid(np.zeros(2), 0.05, blocked, ~blocked)


def test_one_cm_table_top_is_an_obstacle_and_floor_is_not() -> None:
    cfg = NavigationConfig()
    top = _box_voxels((1.0, 1.0, 0.74), (1.6, 1.4, 0.75))  # a single 1 cm layer
    floor = _box_voxels((0.0, 0.0, 0.0), (3.0, 3.0, 0.01))
    grid = build_grid([top, floor], cfg)
    xs = np.array([[1.3, 1.2], [1.02, 1.02], [2.5, 2.5], [0.5, 2.0]])
    blocked = grid.blocked[tuple(grid.cell_of(xs).T)]
    assert blocked.tolist() == [True, True, False, False]
    # a 5 cm cell of a 1 cm-voxel top holds 25 voxels: k must stay below that
    assert cfg.min_voxels_per_cell <= 25
    # above the band (a 1.5 m shelf) does not block
    shelf = _box_voxels((0.5, 0.5, 1.5), (0.8, 0.8, 1.51))
    g2 = build_grid([shelf, floor], cfg)
    assert not g2.blocked[tuple(g2.cell_of([0.6, 0.6]))]


def test_sparse_cells_below_k_are_free() -> None:
    pts = np.array([[1.0, 1.0, 0.5], [1.001, 1.001, 0.6], [0, 0, 0.0], [2, 2, 0.0]])
    grid = build_grid([VoxelSet.from_points(pts, size=0.01)])
    assert not grid.blocked[tuple(grid.cell_of([1.0, 1.0]))]


def test_unobserved_cells_are_blocked() -> None:
    walls = _room(3.0, 3.0)
    grid = build_grid(walls, margin_m=0.5)
    assert grid.blocked[tuple(grid.cell_of([-0.3, 1.5]))]  # outside the map: unknown
    assert not grid.observed[tuple(grid.cell_of([-0.3, 1.5]))]
    assert not grid.blocked[tuple(grid.cell_of([1.5, 1.5]))]
    mask = np.ones(grid.shape, dtype=bool)
    mask[grid.cell_of([1.5, 1.5])[0], :] = False
    g2 = build_grid(walls, observed=mask, margin_m=0.5)
    assert g2.blocked[tuple(g2.cell_of([1.5, 1.5]))]
    with pytest.raises(NavigationError, match="observed mask"):
        build_grid(walls, observed=np.ones((2, 2), dtype=bool))
    with pytest.raises(NavigationError, match="no voxels"):
        build_grid([])


def test_inflation_by_radius() -> None:
    g = _open_grid(41, 41)
    g.blocked[20, 20] = True
    free = g.traversable(0.2)
    inner = np.argwhere(~free[10:31, 10:31]) + 10  # away from the border ring
    d = np.linalg.norm(g.centre_of(inner) - g.centre_of([20, 20]), axis=1)
    # every cell the disc cannot use is within radius + half a cell of the obstacle centre
    assert d.max() <= 0.2 + 0.05 + 1e-9 and len(inner) > 9
    assert not free[20, 24] and free[20, 26]
    assert not free[0, :].any()  # the grid border counts as unknown beyond


def test_astar_optimal_length_on_open_grid_and_no_corner_cutting() -> None:
    free = np.ones((30, 30), dtype=bool)
    cost = np.ones((30, 30))
    path = astar(free, cost, (0, 0), (10, 20))
    assert path is not None and path[0] == (0, 0) and path[-1] == (10, 20)
    steps = np.abs(np.diff(np.asarray(path), axis=0))
    length = float(np.sum(np.where(steps.sum(axis=1) == 2, np.sqrt(2), 1.0)))
    assert length == pytest.approx(10 * np.sqrt(2) + 10)
    assert steps.max() == 1
    free2 = np.ones((3, 3), dtype=bool)
    free2[0, 1] = free2[1, 0] = False
    assert astar(free2, np.ones((3, 3)), (0, 0), (1, 1)) is None
    wall = np.ones((10, 10), dtype=bool)
    wall[:, 5] = False
    assert astar(wall, np.ones((10, 10)), (0, 0), (0, 9)) is None
    with pytest.raises(NavigationError):
        astar(wall, np.ones((10, 10)), (0, 5), (0, 9))


def test_astar_detours_around_a_wall_and_prefers_clearance() -> None:
    g = _open_grid(60, 60)
    g.blocked[10:50, 30] = True
    free = g.traversable(0.1)
    path = astar(free, cost_map(g), (30, 10), (30, 50))
    assert path is not None
    arr = np.asarray(path)
    assert free[arr[:, 0], arr[:, 1]].all()
    assert arr[:, 0].min() < 10 or arr[:, 0].max() > 49  # went round an end
    # with a zero obstacle weight the path hugs the inflated edge more closely
    clear = g.clearance_m()
    from dovsg.navigation import PlanCosts

    tight = astar(free, cost_map(g, PlanCosts(obstacle_weight=0.0)), (30, 10), (30, 50))
    assert tight is not None
    t = np.asarray(tight)
    assert clear[arr[:, 0], arr[:, 1]].mean() > clear[t[:, 0], t[:, 1]].mean()


def test_line_of_sight_shortening() -> None:
    free = np.ones((20, 20), dtype=bool)
    cells = [(0, i) for i in range(20)]
    assert shorten(free, cells) == [(0, 0), (0, 19)]
    free[5:15, 10] = False
    path = astar(free, np.ones((20, 20)), (10, 0), (10, 19))
    assert path is not None
    short = shorten(free, path)
    assert short[0] == (10, 0) and short[-1] == (10, 19) and len(short) < len(path)
    for a, b in itertools.pairwise(short):
        assert line_free(free, a, b)
    assert not line_free(free, (10, 0), (10, 19))


def test_plan_path_reaches_a_standoff_facing_the_target() -> None:
    cfg = NavigationConfig()
    table = _box_voxels((2.6, 2.6, 0.70), (3.2, 3.2, 0.72), 0.02)
    grid = build_grid([*_room(4.0, 4.0), table], cfg)
    target = np.array([[2.9, 2.9, 0.75]])
    plan = plan_path(grid, 0.2, (0.5, 0.5), target, cfg.standoff_m)
    gx, gy = plan.goal.x, plan.goal.y
    free = grid.traversable(0.2)
    assert free[tuple(grid.cell_of([gx, gy]))]
    assert plan.goal.distance_m == pytest.approx(cfg.standoff_m, abs=0.05)
    look = np.arctan2(2.9 - gy, 2.9 - gx)
    assert abs((plan.goal.yaw - look + np.pi) % (2 * np.pi) - np.pi) < 1e-6
    assert np.allclose(plan.waypoints[0], [0.5, 0.5])
    assert np.allclose(plan.waypoints[-1], [gx, gy])
    with pytest.raises(NavigationError, match="obstacle"):
        plan_path(grid, 0.2, (0.02, 2.0), target, cfg.standoff_m)


def test_pid_follower_drives_a_unicycle_to_the_goal() -> None:
    cfg = NavigationConfig()
    pose = (0.0, 0.0, np.pi / 2)
    wp = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    f = PathFollower(wp, goal_yaw=np.pi, cfg=cfg)
    speeds: list[tuple[float, float]] = []

    def send(v: float, w: float, dt: float) -> tuple[bool, str]:
        nonlocal pose
        speeds.append((v, w))
        pose = unicycle_step(pose, v, w, dt)
        return True, ""

    res = drive(f, lambda: pose, send)
    assert res.reached and not res.collided
    assert np.hypot(pose[0] - 1.0, pose[1] - 1.0) < 0.06
    assert abs((pose[2] - np.pi + np.pi) % (2 * np.pi) - np.pi) < np.deg2rad(3.5)
    s = np.asarray(speeds)
    assert s[:, 0].max() <= cfg.max_linear_mps + 1e-9 and s[:, 0].min() >= 0
    assert np.abs(s[:, 1]).max() <= np.deg2rad(cfg.max_angular_deg_s) + 1e-9
    # 2 m at <= 0.3 m/s plus turns: more than 2 / 0.3 s of 20 Hz ticks
    assert res.steps > 2 / 0.3 * cfg.control_hz


def test_drive_stops_on_collision() -> None:
    f = PathFollower(np.array([[0.0, 0.0], [1.0, 0.0]]), goal_yaw=None)
    res = drive(f, lambda: (0.0, 0.0, 0.0), lambda v, w, dt: (False, "stopped: wall"))
    assert res.collided and not res.reached and res.message == "stopped: wall"
