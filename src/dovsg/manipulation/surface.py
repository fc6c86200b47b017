"""Where on the target to put the held object down, and how (ours, around the paper's formula).

The paper's place (:mod:`dovsg.manipulation.place`) drops from 0.1 m above the highest point
between the robot and the target's median, with the gripper pointing down. In the simulator
that failed three ways: the median of a deep counter lies beyond the arm's reach; a top-down
gripper turns a side-grasped can onto its side, which then rolls off; and a median near an
edge (or on another object) leaves the object hanging over it. Here:

1. **Upright**: the held object keeps the orientation it had when it was grasped, turned only
   about the vertical (a side grasp approaches the drop point horizontally, as it approached
   the object).
2. **Drop point**: the target's top surface is a 2 cm height image (per cell the highest
   target point); a centre is valid where the held object's footprint (plus
   ``place_edge_margin_m``) lies wholly on occupied, flat cells (height spread <=
   ``place_flat_tol_m``) not taken by other objects. Valid centres are ranked: those within
   ``place_max_radius_m`` of the base first, the most central (nearest the paper's drop
   point: the target's median, or the median of its reachable part) first; beyond that
   radius the nearest to the base first. A few well-spread ones are
   returned so that the executor can try the next when the arm cannot reach one.
3. **Heights**: the pre-place pose is the paper's drop height (0.1 m above the highest target
   point in the strip between the robot and the drop point), raised if needed so that the
   object's bottom clears that strip; the release pose is straight below it, the object's
   bottom ``place_release_clearance_m`` above the surface under its footprint (dropped from
   0.1 m the simulated objects bounce and topple).

Without a valid surface centre (a container, a small or cluttered top) the paper's pose is the
only candidate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ManipulationConfig
from dovsg.manipulation.grasp import GraspError
from dovsg.manipulation.place import place_position
from dovsg.types import Pose


@dataclass(frozen=True)
class HeldObject:
    """What the gripper holds: its points in the TCP frame and the TCP's rotation (base frame)
    at the grasp, from which any place pose tells where the object will be."""

    points_tcp: NDArray[np.float64]  # (N, 3)
    grasp_rotation: NDArray[np.float64]  # (3, 3) TCP rotation in the base frame at the grasp
    kind: str = "top"  # the grasp's kind


@dataclass(frozen=True)
class PlaceCandidate:
    pre: Pose  # the paper's drop pose (TCP, base frame): reached first
    release: Pose  # straight below it: where the gripper opens
    centre_xy: NDArray[np.float64]  # where the object's footprint centre lands (base frame)
    kind: str  # "surface" (a valid centre on the top) | "formula" (the paper's pose as is)
    surface_z: float  # the height the object will stand on


def held_from_grasp(points_base: NDArray[np.float64], grasp: Pose, kind: str) -> HeldObject:
    """The object's points (base frame, at the grasp) carried into the grasp's TCP frame."""
    rot, pos = grasp[:3, :3], grasp[:3, 3]
    pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 3)
    return HeldObject((pts - pos) @ rot, rot.copy(), kind)


def _rz(theta: float) -> NDArray[np.float64]:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def upright_rotation(held: HeldObject | None, bearing: float) -> NDArray[np.float64]:
    """The TCP rotation that keeps the held object as it stood at the grasp; a side grasp is
    turned about the vertical so that it approaches along ``bearing`` (radians, base frame)."""
    if held is None:  # nothing known: the paper's top-down gripper
        return _top_down(0.0)
    rot = held.grasp_rotation
    approach = rot[:, 2]
    if np.hypot(approach[0], approach[1]) < 0.5:  # roughly top-down: keep the wrist's yaw
        return rot
    turn = bearing - float(np.arctan2(approach[1], approach[0]))
    return _rz(turn) @ rot


def _top_down(yaw: float) -> NDArray[np.float64]:
    y = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    return np.stack([np.cross(y, z), y, z], axis=1)


def _disc(radius_cells: int) -> NDArray[np.bool_]:
    r = max(0, radius_cells)
    g = np.arange(-r, r + 1)
    return np.asarray(g[:, None] ** 2 + g[None, :] ** 2 <= r * r + 1e-9)


def surface_centres(
    target: NDArray[np.float64],
    footprint_radius_m: float,
    cfg: ManipulationConfig,
    obstacles: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Valid footprint centres on the target's top, ``(K, 2)`` xy, and the surface height
    under each ``(K,)`` (the highest target point under the footprint)."""
    from scipy import ndimage

    cell = cfg.place_cell_m
    xy = target[:, :2]
    lo = xy.min(axis=0) - cell
    idx = np.floor((xy - lo) / cell).astype(np.int64)
    shape = tuple(int(v) + 2 for v in idx.max(axis=0))
    height = np.full(shape, -np.inf)
    np.maximum.at(height, (idx[:, 0], idx[:, 1]), target[:, 2])
    occupied = np.isfinite(height)
    # one-cell holes of a sparse map are part of the top
    closed = ndimage.binary_closing(occupied, structure=np.ones((3, 3), bool))
    filled = ndimage.maximum_filter(height, size=3)
    height = np.where(occupied, height, np.where(closed, filled, -np.inf))
    occupied = np.isfinite(height)
    if obstacles is not None and len(obstacles):
        ob = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
        oi = np.floor((ob[:, :2] - lo) / cell).astype(np.int64)
        inside = (oi >= 0).all(axis=1) & (oi[:, 0] < shape[0]) & (oi[:, 1] < shape[1])
        oi, oz = oi[inside], ob[inside, 2]
        above = oz > height[oi[:, 0], oi[:, 1]] + cfg.place_flat_tol_m
        taken = np.zeros(shape, dtype=bool)
        taken[oi[above, 0], oi[above, 1]] = True
        occupied &= ~taken
    disc = _disc(int(np.ceil((footprint_radius_m + cfg.place_edge_margin_m) / cell)))
    fits = ndimage.binary_erosion(occupied, structure=disc, border_value=0)
    top = ndimage.maximum_filter(np.where(occupied, height, -np.inf), footprint=disc)
    bottom = ndimage.minimum_filter(np.where(occupied, height, np.inf), footprint=disc)
    valid = fits & (top - bottom <= cfg.place_flat_tol_m)
    cells = np.argwhere(valid)
    centres = lo + (cells + 0.5) * cell
    return centres, top[valid]


def _spread(order: NDArray[np.int64], xy: NDArray[np.float64], k: int, gap: float) -> list[int]:
    """Up to ``k`` indices in ``order``, each at least ``gap`` from those taken before."""
    out: list[int] = []
    for i in order:
        if all(np.hypot(*(xy[i] - xy[j])) >= gap for j in out):
            out.append(int(i))
            if len(out) == k:
                break
    return out


def place_candidates(
    target: NDArray[np.float64],
    held: HeldObject | None,
    cfg: ManipulationConfig | None = None,
    obstacles: NDArray[np.float64] | None = None,
) -> list[PlaceCandidate]:
    """Place poses to try in order (see the module's docstring); raises :class:`GraspError`
    when the target has no points in front of the robot at all."""
    cfg = cfg or ManipulationConfig()
    pts = np.asarray(target, dtype=np.float64).reshape(-1, 3)
    paper = place_position(pts, cfg)  # the formula's point (raises on bad input)
    if held is not None and len(held.points_tcp):
        body = held.points_tcp
    else:
        body = np.array([[0.0, 0.0, 0.0]])
    out: list[PlaceCandidate] = []
    # "central": near the paper's drop point (the target's median, or the median of its part
    # within place_max_radius_m when the median is out of reach)
    median = paper[:2]
    radius = 0.03
    if held is not None and len(held.points_tcp):
        # the footprint's radius about the object's centre does not depend on the yaw
        rot0 = upright_rotation(held, 0.0)
        flat = body @ rot0.T
        radius = float(np.max(np.hypot(*(flat[:, :2] - flat[:, :2].mean(axis=0)).T)))
    centres, heights = surface_centres(pts, radius, cfg, obstacles)
    if len(centres):
        dist = np.hypot(centres[:, 0], centres[:, 1])
        near = dist <= cfg.place_max_radius_m
        # within the comfortable reach: the most central first; beyond it: the nearest first
        key = np.lexsort((np.where(near, np.hypot(*(centres - median).T), dist), ~near))
        for i in _spread(key, centres, cfg.place_candidates, cfg.place_candidate_gap_m):
            out.append(_candidate(pts, centres[i], float(heights[i]), held, body, cfg))
    # the paper's pose last: when no surface centre is valid it is the only one
    out.append(_candidate(pts, paper[:2], float(paper[2]) - cfg.place_height_m, held, body, cfg))
    out[-1] = PlaceCandidate(
        out[-1].pre, out[-1].pre, out[-1].centre_xy, "formula", out[-1].surface_z
    )
    return out


def _candidate(
    pts: NDArray[np.float64],
    centre: NDArray[np.float64],
    surface_z: float,
    held: HeldObject | None,
    body: NDArray[np.float64],
    cfg: ManipulationConfig,
) -> PlaceCandidate:
    rot = upright_rotation(held, float(np.arctan2(centre[1], centre[0])))
    obj = body @ rot.T  # the object's points about the TCP, as it will hang
    # the TCP sits where the object's footprint centre lands on ``centre``
    tcp_xy = centre - obj[:, :2].mean(axis=0) if held is not None else centre
    below = max(0.0, -float(obj[:, 2].min()))  # how far the object hangs below the TCP
    # the paper's drop height over the strip between the robot and the drop point
    strip = (
        (pts[:, 0] >= 0.0)
        & (pts[:, 0] <= max(centre[0], 0.0))
        & (np.abs(pts[:, 1] - centre[1]) < cfg.place_band_m)
    )
    rim = float(pts[strip, 2].max()) if strip.any() else surface_z
    pre_z = max(
        rim + cfg.place_height_m, max(rim, surface_z) + below + cfg.place_release_clearance_m
    )
    rel_z = min(pre_z, surface_z + below + cfg.place_release_clearance_m)
    pre, release = np.eye(4), np.eye(4)
    pre[:3, :3] = release[:3, :3] = rot
    pre[:3, 3] = [tcp_xy[0], tcp_xy[1], pre_z]
    release[:3, 3] = [tcp_xy[0], tcp_xy[1], rel_z]
    return PlaceCandidate(pre, release, np.asarray(centre, dtype=np.float64), "surface", surface_z)


def out_of_reach_by(cands: list[PlaceCandidate], radius_m: float) -> float:
    """How much closer the base must come for the nearest candidate's drop centre to lie
    within ``radius_m`` of it (0 when one does): the executor's step, and what a navigation
    retry needs to know."""
    if not cands:
        raise GraspError("no place candidates")
    d = min(float(np.hypot(*c.centre_xy)) for c in cands)
    return max(0.0, d - radius_m)


__all__ = [
    "HeldObject",
    "PlaceCandidate",
    "held_from_grasp",
    "out_of_reach_by",
    "place_candidates",
    "surface_centres",
    "upright_rotation",
]
