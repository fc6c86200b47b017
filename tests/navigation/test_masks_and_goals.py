"""The executor's masks (low parts, overhangs, sparse tops, bumps) and goal selection."""

from __future__ import annotations

import numpy as np

from dovsg.config import NavigationConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.graph.layouts import box_voxels
from dovsg.navigation import (
    BandRadius,
    NavigationError,
    OccupancyGrid,
    RobotMasks,
    build_grid,
    plan_path,
    robot_masks,
    select_goal,
)

# a robot like the simulated one: a 0.25 m base up to 0.4 m, a narrow column above it
PROFILE = [BandRadius(0.1, 0.4, 0.27), BandRadius(0.4, 1.3, 0.2)]


def _walls(w: float = 4.0, d: float = 4.0) -> list:
    t, h, s = 0.05, 1.2, 0.02
    return [
        box_voxels((0, 0, 0), (w, t, h), s),
        box_voxels((0, d - t, 0), (w, d, h), s),
        box_voxels((0, 0, 0), (t, d, h), s),
        box_voxels((w - t, 0, 0), (w, d, h), s),
    ]


def _free_at(masks: RobotMasks, xy: tuple[float, float]) -> bool:
    return bool(masks.free[tuple(masks.grid.cell_of(xy))])


def test_a_low_drawer_front_blocks_the_base() -> None:
    drawer = box_voxels((1.5, 1.8, 0.15), (2.5, 2.0, 0.35), 0.01, surface=True)
    m = robot_masks([*_walls(), drawer], PROFILE, 0.25)
    # 0.2 m in front of the drawer: the base's 0.25 m disc would touch it
    assert not _free_at(m, (2.0, 1.6))
    assert _free_at(m, (2.0, 1.2))


def test_the_base_never_plans_under_a_table_top() -> None:
    # a top at 0.75 m (its legs unmapped): only the narrow column band holds it, yet the base
    # must not drive under it (the legs the views missed stand there)
    top = box_voxels((1.0, 1.0, 0.74), (3.0, 3.0, 0.75), 0.01)
    m = robot_masks([*_walls(), top], PROFILE, 0.25)
    assert not _free_at(m, (1.2, 2.0))  # 0.2 m under the top's edge
    assert not _free_at(m, (0.8, 2.0))  # base edge 0.05 m under it
    assert _free_at(m, (0.6, 2.0))  # 0.4 m away: clear of it with the margin


def test_a_sparse_table_top_has_no_holes() -> None:
    # a 1 cm-voxel top at 0.75 m where every third 5 cm cell kept only 5 voxels (< k = 10),
    # as a 320x240 map leaves it
    ix, iy = np.meshgrid(np.arange(100, 200), np.arange(100, 200), indexing="ij")
    thin = ((ix // 5) + (iy // 5)) % 3 == 0
    keep = ~thin | ((ix % 5) + 5 * (iy % 5) < 5)
    pts = np.stack([(ix[keep] + 0.5) * 0.01, (iy[keep] + 0.5) * 0.01], axis=1)
    sparse = VoxelSet.from_points(np.c_[pts, np.full(len(pts), 0.745)], size=0.01)
    bounds = ((0.5, 0.5), (2.5, 2.5))
    inside = build_grid([sparse], NavigationConfig(), bounds=bounds)
    cells = inside.cell_of(np.array([[x, 1.5] for x in np.arange(1.075, 1.95, 0.05)]))
    assert inside.blocked[cells[:, 0], cells[:, 1]].all()
    open_grid = build_grid([sparse], NavigationConfig(close_gap_cells=0), bounds=bounds)
    assert not open_grid.blocked[cells[:, 0], cells[:, 1]].all()  # the gaps were there


def test_a_bump_blocks_what_the_map_does_not_hold() -> None:
    m0 = robot_masks(_walls(), PROFILE, 0.25)
    m1 = robot_masks(_walls(), PROFILE, 0.25, obstacles_xy=np.array([[2.0, 2.0]]))
    assert _free_at(m0, (2.0, 2.2)) and not _free_at(m1, (2.0, 2.2))


def test_a_start_inside_the_margin_drives_out() -> None:
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[:, 30:32] = True  # a wall at x = 1.5 m
    grid = OccupancyGrid(np.zeros(2), 0.05, blocked, np.ones_like(blocked))
    target = np.array([[0.5, 2.0, 0.5]])
    start = (1.35, 1.0)  # 0.15 m from the wall: inside a 0.25 m margin
    plan = plan_path(grid, 0.25, start, target, 0.45)
    assert plan.waypoints[-1][0] < 1.25 and abs(plan.goal.distance_m - 0.45) < 0.05


def test_goal_fallback_when_the_standoff_ring_is_blocked() -> None:
    blocked = np.zeros((60, 60), dtype=bool)
    blocked[20:40, 20:40] = True  # a 1 m table; the target 0.3 m inside its edge
    grid = OccupancyGrid(np.zeros(2), 0.05, blocked, np.ones_like(blocked))
    target = np.array([[1.5, 1.3, 0.75]])
    free = grid.traversable(0.27)
    try:
        select_goal(grid, free, (0.3, 0.3), target, 0.45, 0.5)
        raise AssertionError("no cell within 0.5 m should exist")
    except NavigationError:
        pass
    plan = plan_path(
        grid, 0.27, (0.3, 0.3), target, 0.45, max_distance_m=0.5, fallback_distance_m=0.6
    )
    assert 0.5 < plan.goal.distance_m <= 0.6


def test_goals_face_a_face_not_a_corner() -> None:
    blocked = np.zeros((60, 60), dtype=bool)
    grid = OccupancyGrid(np.zeros(2), 0.05, blocked, np.ones_like(blocked))
    # a long box's footprint points; the start off its corner
    xs, ys = np.meshgrid(np.arange(1.0, 2.0, 0.01), np.arange(1.0, 1.4, 0.01))
    pts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.5)], axis=1)
    free = grid.traversable(0.2)
    faced = select_goal(grid, free, (0.4, 0.4), pts, 0.45)
    nearest = select_goal(grid, free, (0.4, 0.4), pts, 0.45, face_m=None)
    # without the rule: off the corner, facing diagonally; with it: square to a face
    look = np.rad2deg(faced.yaw) % 90
    assert min(look, 90 - look) < 1.0
    look0 = np.rad2deg(nearest.yaw) % 90
    assert min(look0, 90 - look0) > 10.0
    # a small object (no face) is approached as before
    can = np.array([[1.0, 1.0, 0.5], [1.02, 1.0, 0.5], [1.0, 1.02, 0.5]])
    a = select_goal(grid, free, (0.4, 0.4), can, 0.45)
    b = select_goal(grid, free, (0.4, 0.4), can, 0.45, face_m=None)
    assert (a.x, a.y) == (b.x, b.y)


def test_floor_evidence_does_not_grow_into_a_wall_at_the_grid_edge() -> None:
    # floor seen up to x = 2 m; one voxel at x = 2.07 m (a wall-mounted thing) stretches the
    # grid past it: the cells between, where the wall stands, stay unobserved
    xs, ys = np.meshgrid(np.arange(0.025, 2.0, 0.05), np.arange(0.025, 2.0, 0.05))
    floor = np.stack([xs.ravel(), ys.ravel()], axis=1)
    thing = VoxelSet.from_points(np.array([[2.07, 1.0, 0.5]]), size=0.01)
    raw = build_grid([thing], NavigationConfig(floor_edge_erode_cells=0), floor_xy=floor)
    grid = build_grid([thing], NavigationConfig(), floor_xy=floor)
    for y in (0.3, 1.5):
        assert raw.observed[tuple(raw.cell_of((1.97, y)))]
        assert not raw.observed[tuple(raw.cell_of((2.02, y)))]
        assert not raw.observed[tuple(raw.cell_of((2.07, y)))]
        # by default the floor's edge cell is not trusted either (noise reaches into walls)
        assert grid.observed[tuple(grid.cell_of((1.92, y)))]
        assert not grid.observed[tuple(grid.cell_of((1.97, y)))]
