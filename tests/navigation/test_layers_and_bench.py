from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import Config, NavigationConfig
from dovsg.geometry.voxels import VoxelSet
from dovsg.navigation import BandRadius, NavigationError, build_grid, layered_traversable
from dovsg.navigation.planner import select_goal, shorten


def _slab(lo: tuple[float, float], hi: tuple[float, float], z: float) -> VoxelSet:
    xs, ys = np.arange(lo[0], hi[0], 0.01) + 0.005, np.arange(lo[1], hi[1], 0.01) + 0.005
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return VoxelSet.from_points(np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, z)], size=0.01)


def test_each_band_is_inflated_by_its_own_radius() -> None:
    cfg = NavigationConfig()
    frame = [_slab((0, 0), (3, 0.05), 0.5), _slab((0, 2.95), (3, 3), 0.5)]
    low = _slab((1.0, 1.0), (1.1, 1.1), 0.3)  # a post below 0.6 m
    high = _slab((2.0, 1.0), (2.1, 1.1), 1.1)  # a shelf edge at 1.1 m
    voxels = [*frame, low, high]
    profile = [BandRadius(0.1, 0.6, 0.2), BandRadius(0.6, 1.3, 0.5)]
    grid, free = layered_traversable(voxels, profile, cfg)
    assert free.shape == grid.shape
    at = lambda x, y: bool(free[tuple(grid.cell_of([x, y]))])  # noqa: E731
    assert at(1.05, 1.4) and not at(1.05, 1.2)  # 0.3 m from the post: free; 0.1 m: not
    assert not at(2.05, 1.4)  # 0.3 m from the shelf edge: inside its 0.5 m radius
    assert at(2.05, 1.75)
    with pytest.raises(NavigationError, match="profile"):
        layered_traversable(voxels, [], cfg)


def test_goal_mask_and_turn_safe_corners() -> None:
    grid = build_grid([_slab((0, 0), (4, 4), 0.05)], bounds=((0, 0), (4, 4)))
    free = np.ones(grid.shape, dtype=bool)
    target = np.array([[2.0, 2.0, 0.8]])
    g = select_goal(grid, free, (0.5, 0.5), target, 0.45)
    assert g.distance_m == pytest.approx(0.45, abs=0.04)
    mask = np.zeros(grid.shape, dtype=bool)
    mask[tuple(grid.cell_of([2.0, 3.0]))] = True
    g2 = select_goal(grid, free, (0.5, 0.5), target, 0.45, goal_ok=mask)
    assert (g2.x, g2.y) == pytest.approx((2.025, 3.025))
    assert g2.yaw == pytest.approx(np.arctan2(2.0 - 3.025, 2.0 - 2.025))
    with pytest.raises(NavigationError, match="goal"):
        select_goal(grid, free, (0.5, 0.5), target, 0.45, goal_ok=np.zeros_like(mask))
    # an L-shaped corridor: the corner is kept on a turn-safe cell when one is in sight
    f = np.zeros((12, 12), dtype=bool)
    f[0:3, :] = True
    f[:, 9:12] = True
    cells = [(1, c) for c in range(11)] + [(r, 10) for r in range(2, 12)]
    turn = np.zeros_like(f)
    turn[1, 9] = True
    out = shorten(f, cells, turn)
    assert out[0] == (1, 0) and out[-1] == (11, 10) and (1, 9) in out


def test_navigation_bench_one_room() -> None:
    pytest.importorskip("pybullet")
    from dovsg.navigation.bench import run_room

    episodes, unreachable = run_room("office", 0, Config(), pairs=2)
    assert len(episodes) + len(unreachable) == 2 and episodes
    for e in episodes:
        assert not e.collided, e.message
        assert e.success == (e.distance_m <= 0.6 and e.yaw_error_deg <= 15.0)
    assert sum(e.success for e in episodes) >= len(episodes) - 1
