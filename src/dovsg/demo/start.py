"""Where the demo's robot starts: a pose from which the executor can plan to every target.

The trial draw (:mod:`dovsg.sim.trials`) checks its start on grids built from the map's voxels
alone; the executor plans on the same voxels **with** the floor its keyframes saw
(:attr:`dovsg.robot.memory_link.Memory.floor_xy`): floor no view saw is blocked there. In the
kitchen that split the free space, and the drawn start lay in a pocket that reaches no goal
cell near the can ("no reachable goal cell"). So the demo checks the start on the executor's
own masks and, when it falls short, moves it to the nearest cell that does reach a goal near
every target (the robot then drives the whole instruction within one free-space component).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import cKDTree

from dovsg.navigation.grid import RobotMasks


def goal_components(
    masks: RobotMasks, points: NDArray[np.float64], max_distance_m: float
) -> set[int]:
    """Labels of the drive mask's components (4-connected, as A* moves without cutting
    corners) that hold a turn-safe cell within ``max_distance_m`` of the target's ``points``
    (the cells :func:`dovsg.navigation.planner.select_goal` may choose)."""
    labels = _labels(masks)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, np.shape(points)[-1])[:, :2]
    rc = np.argwhere(masks.free & masks.turn_free)
    if not len(rc) or not len(pts):
        return set()
    d, _ = cKDTree(pts).query(masks.grid.centre_of(rc))
    near = rc[d <= max_distance_m]
    return {int(v) for v in np.unique(labels[near[:, 0], near[:, 1]]) if v > 0}


def reaching_starts(
    masks: RobotMasks,
    targets: Sequence[NDArray[np.float64]],
    prefer_xy: Sequence[float],
    max_distance_m: float,
    limit: int = 20,
) -> NDArray[np.float64]:
    """(K, 2) start positions, nearest to ``prefer_xy`` first, from which the executor finds a
    goal near each of ``targets`` ((N, 2|3) points each): turn-safe cells of one drive-mask
    component that holds such a goal for every target. The preferred position comes first
    when it qualifies itself; empty when no component serves all targets."""
    comps: set[int] | None = None
    for pts in targets:
        got = goal_components(masks, pts, max_distance_m)
        comps = got if comps is None else comps & got
    if not comps:
        return np.zeros((0, 2))
    ok = masks.free & masks.turn_free & np.isin(_labels(masks), sorted(comps))
    rc = np.argwhere(ok)
    xy = masks.grid.centre_of(rc)
    prefer = np.asarray(prefer_xy, dtype=np.float64)[:2]
    pc = masks.grid.cell_of(prefer)
    first = bool(masks.grid.inside(pc)) and bool(ok[pc[0], pc[1]])
    order = np.argsort(np.linalg.norm(xy - prefer, axis=1), kind="stable")[:limit]
    out = xy[order]
    if first:
        out = np.vstack([prefer[None], out])
    return np.asarray(out, dtype=np.float64)


def target_points(
    objects: Sequence[Any], label: str, lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The points the executor plans to for a target with the true box ``lo``..``hi``: the
    voxel centres of the map objects of that ``label`` whose centre lies in the box (5 cm
    slack); the box's footprint (2 cm samples) when the map holds none."""
    near = [
        o.voxels.centres()
        for o in objects
        if o.label == label
        and len(o.voxels)
        and np.all(o.centroid() >= lo - 0.05)
        and np.all(o.centroid() <= hi + 0.05)
    ]
    if near:
        return np.asarray(np.concatenate(near), dtype=np.float64)
    axes = [
        np.linspace(lo[i], hi[i], max(2, int(np.ceil((hi[i] - lo[i]) / 0.02)) + 1)) for i in (0, 1)
    ]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 2)


def _labels(masks: RobotMasks) -> NDArray[np.int32]:
    labels, _ = ndimage.label(masks.free)
    return np.asarray(labels, dtype=np.int32)


__all__ = [
    "goal_components",
    "reaching_starts",
    "target_points",
]
