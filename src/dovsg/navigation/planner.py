"""Goal selection, 8-connected A* with an obstacle-distance cost, line-of-sight shortening.

Step cost = step length x (1 + ``obstacle_weight`` x max(0, 1 - clearance / ``comfort_m``)):
paths keep away from furniture where there is room, and still squeeze through where there is
not. The heuristic (octile distance) never overestimates that cost, so A* stays optimal.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from dovsg.navigation.grid import NavigationError, OccupancyGrid

_SQRT2 = float(np.sqrt(2.0))
FACE_PREFERENCE_M = 0.1  # ours: how much stand-off error a goal square to a face is worth
_STEPS = [(-1, -1, _SQRT2), (-1, 0, 1.0), (-1, 1, _SQRT2), (0, -1, 1.0), (0, 1, 1.0)]
_STEPS += [(1, -1, _SQRT2), (1, 0, 1.0), (1, 1, _SQRT2)]


@dataclass(frozen=True)
class PlanCosts:
    obstacle_weight: float = 2.0  # ours: doubles the cost of a step touching the inflated edge
    comfort_m: float = 0.3  # ours: clearance beyond which a cell costs nothing extra


@dataclass(frozen=True)
class NavGoal:
    x: float
    y: float
    yaw: float  # facing the nearest target point
    distance_m: float  # from the goal to the nearest target point


def cost_map(grid: OccupancyGrid, costs: PlanCosts | None = None) -> NDArray[np.float64]:
    """(H, W) per-cell cost multiplier (>= 1) from the clearance."""
    c = costs or PlanCosts()
    clear = grid.clearance_m()
    return np.asarray(1.0 + c.obstacle_weight * np.clip(1.0 - clear / c.comfort_m, 0.0, 1.0))


def astar(
    free: NDArray[np.bool_],
    cost: NDArray[np.float64],
    start: tuple[int, int],
    goal: tuple[int, int],
) -> list[tuple[int, int]] | None:
    """8-connected A* over ``free`` cells; a diagonal move needs both side cells free (no
    corner cutting). Returns the (row, col) cells from start to goal, or None."""
    h, w = free.shape
    for name, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < h and 0 <= c < w) or not free[r, c]:
            raise NavigationError(f"{name} cell {(r, c)} is not free")
    # plain lists: element access in the search loop is several times faster than numpy's
    g = [float("inf")] * (h * w)
    parent = [-1] * (h * w)
    closed = [False] * (h * w)
    gr, gc = goal
    s = start[0] * w + start[1]
    g[s] = 0.0
    heap: list[tuple[float, float, int]] = [(0.0, 0.0, s)]
    free_flat = free.reshape(-1).tolist()
    cost_flat = cost.reshape(-1).astype(float).tolist()
    cmin = float(cost.min()) if cost.size else 1.0
    goal_i = gr * w + gc
    while heap:
        _, gs, i = heapq.heappop(heap)
        if closed[i]:
            continue
        closed[i] = True
        if i == goal_i:
            break
        r, c = divmod(i, w)
        for dr, dc, step in _STEPS:
            nr, nc = r + dr, c + dc
            if nr < 0 or nr >= h or nc < 0 or nc >= w:
                continue
            j = nr * w + nc
            if closed[j] or not free_flat[j]:
                continue
            if dr and dc and not (free_flat[r * w + nc] and free_flat[nr * w + c]):
                continue
            ng = gs + step * 0.5 * (cost_flat[i] + cost_flat[j])
            if ng < g[j]:
                g[j] = ng
                parent[j] = i
                ar, ac = abs(nr - gr), abs(nc - gc)
                hh = cmin * (max(ar, ac) + (_SQRT2 - 1.0) * min(ar, ac))
                heapq.heappush(heap, (ng + hh, ng, j))
    if not closed[goal_i]:
        return None
    path = [goal_i]
    while path[-1] != s:
        path.append(int(parent[path[-1]]))
    return [divmod(int(i), w) for i in reversed(path)]


def line_free(free: NDArray[np.bool_], a: tuple[int, int], b: tuple[int, int]) -> bool:
    """Whether the straight segment between two cell centres crosses free cells only
    (sampled at a third of a cell, plus the cells either side of each sample's corner)."""
    n = int(np.ceil(3 * max(abs(b[0] - a[0]), abs(b[1] - a[1])))) + 1
    t = np.linspace(0.0, 1.0, n)
    rr = a[0] + t * (b[0] - a[0]) + 0.5
    cc = a[1] + t * (b[1] - a[1]) + 0.5
    # a sample near a cell corner must clear every cell it is within 0.25 cells of
    cells = [
        (np.floor(rr + dr).astype(np.int64), np.floor(cc + dc).astype(np.int64))
        for dr in (-0.25, 0.25)
        for dc in (-0.25, 0.25)
    ]
    h, w = free.shape
    for r, c in cells:
        if r.min() < 0 or c.min() < 0 or r.max() >= h or c.max() >= w:
            return False
        if not free[r, c].all():
            return False
    return True


def shorten(
    free: NDArray[np.bool_],
    cells: list[tuple[int, int]],
    turn_free: NDArray[np.bool_] | None = None,
) -> list[tuple[int, int]]:
    """Greedy line-of-sight shortening: from each kept cell jump to the farthest later cell
    in sight. Keeps the first and last cells.

    ``turn_free`` (optional): cells where the robot may turn in place (for a robot whose arm
    sticks out in front); the jump then goes to the farthest visible such cell when there is
    one, so the corners of the path are where turning is safe."""
    if len(cells) <= 2:
        return list(cells)
    out = [cells[0]]
    i = 0
    last = len(cells) - 1
    while i < last:
        j = last
        while j > i + 1 and not line_free(free, cells[i], cells[j]):
            j -= 1
        if turn_free is not None and j < last:
            k = j
            while k > i + 1 and not turn_free[cells[k]]:
                k -= 1
            j = k if turn_free[cells[k]] else j
        out.append(cells[j])
        i = j
    return out


def reachable_from(free: NDArray[np.bool_], start: tuple[int, int]) -> NDArray[np.bool_]:
    """(H, W) free cells A* can reach from ``start``: 4-connected components, since a
    diagonal step needs both side cells free (no corner cutting)."""
    labels, _ = ndimage.label(free)
    lab = labels[start]
    if lab == 0:
        raise NavigationError(f"start cell {start} is not free")
    return np.asarray(labels == lab)


def select_goal(
    grid: OccupancyGrid,
    free: NDArray[np.bool_],
    start_xy: tuple[float, float],
    target_points: NDArray[np.float64],
    standoff_m: float,
    max_distance_m: float | None = None,
    goal_ok: NDArray[np.bool_] | None = None,
    face_m: float | None = 0.05,
    face_tol_m: float = 0.025,
) -> NavGoal:
    """The reachable free cell whose distance to the target's nearest point is closest to
    ``standoff_m`` (ties broken by the straight distance from the start), facing that point.

    ``max_distance_m`` (optional) rejects cells farther than that from the target;
    ``goal_ok`` (optional, (H, W)) restricts the goal to those cells (e.g. where the robot can
    turn in place to face the target).

    ``face_m`` (None: off): cells that face a *face* of the target rank first: the target's
    points continue ``face_m`` to either side of the nearest point, square to the bearing
    (within ``face_tol_m``). Facing a corner or an end, a part the map misses (the far end of
    a desk, a stand's side) can be the true nearest point, far off the robot's heading; in
    front of a face it cannot. Targets under ``4 * face_m`` across (small objects) have no
    face: the rule is off for them.
    """
    tp = np.asarray(target_points, dtype=np.float64).reshape(-1, 3)[:, :2]
    if not len(tp):
        raise NavigationError("target has no points")
    start_rc = tuple(int(v) for v in grid.cell_of(start_xy))
    if not bool(grid.inside(np.asarray(start_rc))):
        raise NavigationError(f"start {start_xy} lies outside the grid")
    reach = reachable_from(free, (start_rc[0], start_rc[1]))
    rc = np.argwhere(reach)
    xy = grid.centre_of(rc)
    d, nearest = cKDTree(tp).query(xy)
    ok = np.ones(len(rc), dtype=bool) if max_distance_m is None else d <= max_distance_m
    if goal_ok is not None:
        ok &= goal_ok[rc[:, 0], rc[:, 1]]
    if not ok.any():
        raise NavigationError(
            f"no reachable goal cell (max distance {max_distance_m} m, goal mask applied: "
            f"{goal_ok is not None})"
        )
    score = np.abs(d - standoff_m) + 1e-3 * np.linalg.norm(xy - np.asarray(start_xy), axis=1)
    if face_m is not None and float(np.ptp(tp, axis=0).max()) >= 4 * face_m:
        # square to a face beats a corner cell up to 0.1 m closer to the stand-off
        score += np.where(_faces(tp, xy, nearest, ok, face_m, face_tol_m), 0.0, FACE_PREFERENCE_M)
    score[~ok] = np.inf
    k = int(np.argmin(score))
    look = tp[nearest[k]] - xy[k]
    return NavGoal(
        float(xy[k, 0]), float(xy[k, 1]), float(np.arctan2(look[1], look[0])), float(d[k])
    )


def _faces(
    tp: NDArray[np.float64],
    xy: NDArray[np.float64],
    nearest: NDArray[np.int64],
    ok: NDArray[np.bool_],
    side_m: float,
    tol_m: float,
) -> NDArray[np.bool_]:
    """(N,) whether the target's points continue ``side_m`` to both sides of each cell's
    nearest point, square to the bearing (only the ``ok`` cells are checked)."""
    out = np.zeros(len(xy), dtype=bool)
    idx = np.flatnonzero(ok)
    if not len(idx):
        return out
    near = tp[nearest[idx]]
    look = near - xy[idx]
    look /= np.maximum(np.linalg.norm(look, axis=1, keepdims=True), 1e-9)
    side = np.stack([-look[:, 1], look[:, 0]], axis=1) * side_m
    tree = cKDTree(tp)
    d_left, _ = tree.query(near + side)
    d_right, _ = tree.query(near - side)
    out[idx] = (d_left <= tol_m) & (d_right <= tol_m)
    return out


@dataclass(frozen=True)
class Plan:
    cells: list[tuple[int, int]]  # the raw A* cells
    waypoints: NDArray[np.float64]  # (N, 2) world x, y after shortening, start first
    goal: NavGoal
    length_m: float


def plan_path(
    grid: OccupancyGrid,
    radius_m: float,
    start_xy: tuple[float, float],
    target_points: NDArray[np.float64],
    standoff_m: float,
    costs: PlanCosts | None = None,
    max_distance_m: float | None = None,
    free: NDArray[np.bool_] | None = None,
    turn_free: NDArray[np.bool_] | None = None,
    fallback_distance_m: float | None = None,
    escape_m: float = 0.3,
) -> Plan:
    """Inflate, choose the goal, search, shorten. The start cell is freed if the robot sits
    inside the inflated margin (after a drift) so it can always drive out.

    ``free`` (optional) replaces ``grid.traversable(radius_m)``, e.g. the AND of several
    height bands each inflated by the robot's radius there (:func:`layered_traversable`);
    ``turn_free`` (optional) marks cells where turning in place is safe: the goal must be one
    the robot turns there to face the target) and path corners prefer them.

    ``fallback_distance_m`` (optional): when no goal cell lies within ``max_distance_m``, one
    within this distance will do (a target deep on a table). A start inside the inflated
    margin (after a drift, or backed off after a bump) may leave through the cells within
    ``escape_m`` that are at least as clear as the start, so a plan can always drive out
    without going closer to what it is near."""
    free = grid.traversable(radius_m) if free is None else free
    start_rc = grid.cell_of(start_xy)
    if not bool(grid.inside(start_rc)):
        raise NavigationError(f"start {start_xy} lies outside the grid")
    sr, sc = int(start_rc[0]), int(start_rc[1])
    if not free[sr, sc]:
        if grid.blocked[sr, sc]:
            raise NavigationError(f"start {start_xy} is on an obstacle or unobserved cell")
        clear = grid.clearance_m()
        h, w = grid.shape
        rr, cc = np.ogrid[:h, :w]
        near = (rr - sr) ** 2 + (cc - sc) ** 2 <= (escape_m / grid.cell_m) ** 2
        free = free | (near & ~grid.blocked & (clear >= clear[sr, sc] - 1e-9))
        free[sr, sc] = True
    try:
        goal = select_goal(
            grid, free, start_xy, target_points, standoff_m, max_distance_m, turn_free
        )
    except NavigationError:
        if fallback_distance_m is None or max_distance_m is None:
            raise
        if fallback_distance_m <= max_distance_m:
            raise
        goal = select_goal(
            grid, free, start_xy, target_points, standoff_m, fallback_distance_m, turn_free
        )
    goal_rc = grid.cell_of((goal.x, goal.y))
    cells = astar(free, cost_map(grid, costs), (sr, sc), (int(goal_rc[0]), int(goal_rc[1])))
    if cells is None:  # select_goal only picks reachable cells
        raise NavigationError("no path to the goal")
    short = shorten(free, cells, turn_free)
    wp = grid.centre_of(np.asarray(short, dtype=np.int64))
    wp[0] = start_xy
    length = float(np.linalg.norm(np.diff(wp, axis=0), axis=1).sum()) if len(wp) > 1 else 0.0
    return Plan(cells, wp, goal, length)
