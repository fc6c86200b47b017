"""Floor seen by the memory's views as the grid's free-space evidence (mapped memories hold
no walls)."""

from __future__ import annotations

import numpy as np

from dovsg import fixtures
from dovsg.config import NavigationConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.navigation import build_grid, layered_traversable
from dovsg.navigation.evidence import floor_cells, merge_floor
from dovsg.navigation.grid import BandRadius
from dovsg.types import RGBDFrame


def _table() -> VoxelSet:
    g = np.stack(
        np.meshgrid(np.arange(1.4, 2.6, 0.01), np.arange(1.0, 2.0, 0.01), [0.74], indexing="ij"),
        axis=-1,
    ).reshape(-1, 3)
    return VoxelSet.from_points(g, size=0.01)


def test_floor_cells_of_the_fixture_room_lie_on_its_floor_and_not_under_the_table() -> None:
    intr = fixtures.default_intrinsics(160, 120)
    views = []
    for pose in fixtures.orbit_poses(8):
        rgb, depth, _ = fixtures.render(pose, intr)
        views.append((RGBDFrame(rgb, depth, intr, pose, "f", 0), pose))
    cells = floor_cells(views, NavigationConfig())
    assert len(cells) > 200
    # (the walls' bottom 3 cm count as floor: at most one cell beyond the walls)
    assert np.all(cells >= -0.05) and np.all(cells[:, 0] <= 4.05) and np.all(cells[:, 1] <= 3.05)
    inside = (cells[:, 0] > 0) & (cells[:, 0] < 4) & (cells[:, 1] > 0) & (cells[:, 1] < 3)
    assert inside.mean() > 0.9
    under = (
        (cells[:, 0] > 1.45) & (cells[:, 0] < 2.55) & (cells[:, 1] > 1.05) & (cells[:, 1] < 1.95)
    )
    assert not under.any()  # the solid table hides its floor
    again = merge_floor(cells, cells[:10])
    assert len(again) == len(cells)


def test_floor_evidence_replaces_the_map_extent() -> None:
    cfg = NavigationConfig()
    floor = np.stack(
        np.meshgrid(np.arange(0.025, 4.0, 0.05), np.arange(0.025, 3.0, 0.05)), axis=-1
    ).reshape(-1, 2)
    floor = floor[(floor[:, 0] < 1.0) | (floor[:, 0] > 1.3)]  # a strip never seen (a hole)
    plain = build_grid([_table()], cfg)
    seen = build_grid([_table()], cfg, floor_xy=floor)
    # without floor evidence the grid ends at the table; with it, it covers the seen floor
    assert plain.shape[1] * plain.cell_m < 1.3 and seen.shape[1] * seen.cell_m > 3.9
    start = seen.cell_of((0.5, 0.5))
    assert not seen.blocked[int(start[0]), int(start[1])]
    hole = seen.cell_of((1.15, 0.5))
    assert seen.blocked[int(hole[0]), int(hole[1])]  # never seen: unknown = obstacle
    table = seen.cell_of((2.0, 1.5))
    assert seen.blocked[int(table[0]), int(table[1])]  # the table top is an obstacle
    _, free = layered_traversable([_table()], [BandRadius(0.0, 2.0, 0.2)], cfg, floor_xy=floor)
    assert free[int(start[0]), int(start[1])] and not free[int(hole[0]), int(hole[1])]


def test_small_enclosed_floor_shadows_count_as_seen_and_nothing_else_does() -> None:
    cfg = NavigationConfig()
    floor = np.stack(
        np.meshgrid(np.arange(0.025, 4.0, 0.05), np.arange(0.025, 3.0, 0.05)), axis=-1
    ).reshape(-1, 2)
    x, y = floor[:, 0], floor[:, 1]
    shadow = (x > 0.5) & (x < 0.9) & (y > 0.5) & (y < 0.9)  # 0.16 m2, ringed by floor
    big = (x > 2.0) & (x < 3.0) & (y > 0.5) & (y < 1.5)  # 1 m2: more than a chair hides
    edge = (x > 3.7) & (y > 2.0)  # open to the grid's edge (a wall's corner)
    seen = floor[~(shadow | big | edge)]
    grid = build_grid([], cfg, floor_xy=seen)

    def blocked(p: tuple[float, float]) -> bool:
        rc = grid.cell_of(p)
        return bool(grid.blocked[int(rc[0]), int(rc[1])])

    assert not blocked((0.7, 0.7))  # the shadow is floor
    assert blocked((2.5, 1.0)) and blocked((3.9, 2.9))  # unknown stays an obstacle
    # a mapped object in a filled shadow still blocks its cells
    box = VoxelSet.from_points(np.array([[0.71, 0.71, 0.5], [0.72, 0.72, 0.5]]), size=0.01)
    cfg_k1 = NavigationConfig(min_voxels_per_cell=1)
    assert build_grid([box], cfg_k1, floor_xy=seen).blocked[tuple(grid.cell_of((0.715, 0.715)))]
    off = build_grid([], NavigationConfig(floor_hole_max_m2=0.0), floor_xy=seen)
    assert off.blocked[tuple(off.cell_of((0.715, 0.715)))]
