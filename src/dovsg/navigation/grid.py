"""A 2-D occupancy grid of the floor from the memory's voxels, pure numpy.

A cell (``cell_m``, 5 cm) is an **obstacle** when it holds at least ``min_voxels_per_cell``
voxel centres inside the height band ``[band_min_m, band_max_m]`` (the robot's body). Floor
voxels and anything above the robot are ignored.

**Observed** cells: the map keeps object voxels only (no free-space rays), so the evidence that
floor was seen is the extent of the map itself. By default a cell is observed when it lies in
the 2-D bounding box of all map voxels (walls and furniture bound a scanned room); a caller
with better evidence passes its own ``observed`` mask, which is intersected with that box, or
the floor its views saw (``floor_xy``, from the memory's keyframes), which replaces the box:
walls are never seen as floor, so they stay unobserved (blocked) although the map holds no
wall objects. Unobserved cells are obstacles: the robot never plans into space
it has not seen.

Inflation: a cell is **traversable** when its distance to the nearest obstacle or unobserved
cell is at least the base radius (exact Euclidean distance transform), so the base's disc
fits there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from dovsg.config import NavigationConfig
from dovsg.errors import DovsgError
from dovsg.geometry.voxels import VoxelSet


class NavigationError(DovsgError):
    """A grid, start or goal the planner cannot use."""


@dataclass(frozen=True)
class OccupancyGrid:
    """``blocked[r, c]`` (obstacle or unobserved) for the cell whose lower corner is
    ``origin + (c, r) * cell_m``; rows run along y, columns along x."""

    origin: NDArray[np.float64]  # (2,) world x, y of cell (0, 0)'s lower corner
    cell_m: float
    blocked: NDArray[np.bool_]  # (H, W) obstacle or unknown
    observed: NDArray[np.bool_]  # (H, W)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.blocked.shape[0]), int(self.blocked.shape[1]))

    def cell_of(self, xy: NDArray[np.float64] | Sequence[float]) -> NDArray[np.int64]:
        """(N, 2) or (2,) world x, y -> (N, 2) or (2,) integer (row, col)."""
        p = np.asarray(xy, dtype=np.float64)
        rc = np.floor((p - self.origin) / self.cell_m).astype(np.int64)[..., ::-1]
        return np.ascontiguousarray(rc)

    def centre_of(self, rc: NDArray[np.int64] | Sequence[int]) -> NDArray[np.float64]:
        """(N, 2) or (2,) (row, col) -> world x, y of the cell centres."""
        ij = np.asarray(rc, dtype=np.float64)[..., ::-1]
        return np.asarray(self.origin + (ij + 0.5) * self.cell_m, dtype=np.float64)

    def inside(self, rc: NDArray[np.int64]) -> NDArray[np.bool_]:
        r = np.asarray(rc)
        h, w = self.shape
        return np.asarray((r[..., 0] >= 0) & (r[..., 0] < h) & (r[..., 1] >= 0) & (r[..., 1] < w))

    def clearance_m(self) -> NDArray[np.float64]:
        """(H, W) distance from each cell centre to the nearest blocked cell (0 on one).
        Outside the grid counts as blocked (the grid is padded by one blocked ring)."""
        padded = np.pad(~self.blocked, 1, constant_values=False)
        d = ndimage.distance_transform_edt(padded)
        return np.asarray(d[1:-1, 1:-1], dtype=np.float64) * self.cell_m

    def traversable(self, radius_m: float) -> NDArray[np.bool_]:
        """(H, W) cells where a disc of ``radius_m`` around the centre touches no blocked cell.

        A blocked cell at centre distance d (in cells) reaches within d - 0.5 cells of our
        centre, so the disc fits when clearance - cell/2 >= radius."""
        return np.asarray(self.clearance_m() - 0.5 * self.cell_m >= radius_m)


def _centres(voxels: Sequence[VoxelSet]) -> NDArray[np.float64]:
    parts = [v.centres() for v in voxels if len(v)]
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def build_grid(
    voxels: Sequence[VoxelSet],
    cfg: NavigationConfig | None = None,
    *,
    bounds: tuple[Sequence[float] | NDArray[np.float64], Sequence[float] | NDArray[np.float64]]
    | None = None,
    observed: NDArray[np.bool_] | None = None,
    margin_m: float = 0.0,
    floor_xy: NDArray[np.float64] | None = None,
    obstacles_xy: NDArray[np.float64] | None = None,
) -> OccupancyGrid:
    """Occupancy grid of the voxels' floor extent (or ``bounds`` = ((xmin, ymin), (xmax, ymax))).

    ``observed`` (same shape as the grid, optional) narrows the bounding-box evidence; see the
    module docstring. ``margin_m`` pads the grid with unobserved cells. ``floor_xy`` ((M, 2),
    optional: where views saw the floor, see :func:`dovsg.navigation.evidence.floor_cells`)
    replaces the bounding box: observed = cells with floor seen or with map voxels (holes of
    one cell closed), and the grid's extent covers the floor too. ``obstacles_xy`` ((K, 2),
    optional): points whose cells are obstacles whatever the voxels say (contacts)."""
    cfg = cfg or NavigationConfig()
    pts = _centres(voxels)
    floor = None if floor_xy is None else np.asarray(floor_xy, np.float64).reshape(-1, 2)
    if bounds is None:
        if not len(pts) and (floor is None or not len(floor)):
            raise NavigationError("no voxels to build an occupancy grid from")
        xy = pts[:, :2] if floor is None else np.concatenate([pts[:, :2], floor])
        lo, hi = xy.min(axis=0), xy.max(axis=0)
    else:
        lo, hi = np.asarray(bounds[0], np.float64), np.asarray(bounds[1], np.float64)
        if np.any(hi <= lo):
            raise NavigationError(f"empty grid bounds {bounds}")
    cell = cfg.cell_m
    origin = np.floor((lo - margin_m) / cell) * cell
    w, h = (np.floor((hi + margin_m - origin) / cell).astype(np.int64) + 1).tolist()
    grid_obs = np.zeros((h, w), dtype=bool)
    if floor is not None:
        for xy in (floor, pts[:, :2]):
            cr = np.floor((xy - origin) / cell).astype(np.int64)
            ok = (cr[:, 0] >= 0) & (cr[:, 0] < w) & (cr[:, 1] >= 0) & (cr[:, 1] < h)
            grid_obs[cr[ok, 1], cr[ok, 0]] = True
        # sparse floor samples leave single-cell holes; closing fills them without growing.
        # Padded with unobserved cells: closing with the outside counted as observed grew the
        # floor two cells into a wall at the grid's edge (the arm then hit the wall)
        padded = np.pad(grid_obs, 2, constant_values=False)
        grid_obs = ndimage.binary_closing(padded, np.ones((3, 3), bool))[2:-2, 2:-2]
        if cfg.floor_edge_erode_cells > 0:
            # the floor's edge is where a wall (never mapped) stands: depth noise puts floor
            # samples a few cm into it, so the edge cells are not trusted
            size = 2 * cfg.floor_edge_erode_cells + 1
            grid_obs = ndimage.binary_erosion(grid_obs, np.ones((size, size), bool))
        grid_obs = fill_floor_shadows(grid_obs, cfg.floor_hole_max_m2 / cell**2)
    elif len(pts):
        # observed = the bounding box of the map voxels (walls and furniture bound the room)
        vr = np.floor((pts[:, :2] - origin) / cell).astype(np.int64)
        c0, r0 = np.clip(vr.min(axis=0), 0, [w - 1, h - 1])
        c1, r1 = np.clip(vr.max(axis=0), 0, [w - 1, h - 1])
        grid_obs[r0 : r1 + 1, c0 : c1 + 1] = True
    elif bounds is not None:
        grid_obs[:] = True
    if observed is not None:
        if observed.shape != grid_obs.shape:
            raise NavigationError(f"observed mask {observed.shape} != grid shape {grid_obs.shape}")
        grid_obs &= observed.astype(bool)
    band = pts[(pts[:, 2] >= cfg.band_min_m) & (pts[:, 2] <= cfg.band_max_m)] if len(pts) else pts
    counts = np.zeros(h * w, dtype=np.int64)
    if len(band):
        cr = np.floor((band[:, :2] - origin) / cell).astype(np.int64)
        ok = (cr[:, 0] >= 0) & (cr[:, 0] < w) & (cr[:, 1] >= 0) & (cr[:, 1] < h)
        flat = cr[ok, 1] * w + cr[ok, 0]
        counts = np.bincount(flat, minlength=h * w)
    occupied = counts.reshape(h, w) >= cfg.min_voxels_per_cell
    if cfg.close_gap_cells > 0:
        # a sparse map (320x240 views) leaves cells of a table top below k: close the gaps
        # between occupied cells (a gap this narrow is no way through for a robot anyway)
        size = 2 * cfg.close_gap_cells + 1
        occupied = occupied | ndimage.binary_closing(
            occupied, np.ones((size, size), bool), border_value=0
        )
    if obstacles_xy is not None and len(obstacles_xy):
        # obstacles known without voxels (where the base bumped into something)
        ob = np.asarray(obstacles_xy, np.float64).reshape(-1, 2)
        cr = np.floor((ob - origin) / cell).astype(np.int64)
        ok = (cr[:, 0] >= 0) & (cr[:, 0] < w) & (cr[:, 1] >= 0) & (cr[:, 1] < h)
        occupied[cr[ok, 1], cr[ok, 0]] = True
    return OccupancyGrid(
        origin=np.asarray(origin, dtype=np.float64),
        cell_m=cell,
        blocked=occupied | ~grid_obs,
        observed=grid_obs,
    )


def fill_floor_shadows(observed: NDArray[np.bool_], max_cells: float) -> NDArray[np.bool_]:
    """``observed`` with its enclosed unseen patches of at most ``max_cells`` cells marked
    seen. The keyframes miss the floor behind chairs and table legs; such a patch, ringed by
    seen floor or mapped objects, is floor (an object standing there would be mapped: its
    voxels still block the cells). Patches open to the grid's edge (walls, the room's
    outside) and larger ones stay unseen."""
    if max_cells < 1:
        return observed
    holes = ndimage.binary_fill_holes(observed) & ~observed
    labels, n = ndimage.label(holes)
    if not n:
        return observed
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    small = sizes <= max_cells
    small[0] = False
    return np.asarray(observed | small[labels])


@dataclass(frozen=True)
class BandRadius:
    """The robot's floor-plane radius for obstacles between two heights (a robot is often
    narrow low down and wider where its arm sticks out)."""

    z_min_m: float
    z_max_m: float
    radius_m: float


def layered_traversable(
    voxels: Sequence[VoxelSet],
    profile: Sequence[BandRadius],
    cfg: NavigationConfig | None = None,
    *,
    observed: NDArray[np.bool_] | None = None,
    floor_xy: NDArray[np.float64] | None = None,
    obstacles_xy: NDArray[np.float64] | None = None,
    margin_m: float = 0.0,
) -> tuple[OccupancyGrid, NDArray[np.bool_]]:
    """One grid per height band on a common frame, each inflated by its own radius; a cell is
    traversable when it is in all of them. Returns (the grid of the whole band, the mask)."""
    cfg = cfg or NavigationConfig()
    if not profile:
        raise NavigationError("empty robot height profile")
    full = build_grid(voxels, cfg, observed=observed, floor_xy=floor_xy, obstacles_xy=obstacles_xy)
    h, w = full.shape
    hi = full.origin + (np.array([w, h]) - 0.5) * full.cell_m
    bounds = (full.origin + 0.5 * full.cell_m, hi)
    free = np.ones(full.shape, dtype=bool)
    for band in profile:
        sub = NavigationConfig(
            **{**cfg.__dict__, "band_min_m": band.z_min_m, "band_max_m": band.z_max_m}
        )
        g = build_grid(
            voxels,
            sub,
            bounds=bounds,
            observed=full.observed,
            floor_xy=floor_xy,
            obstacles_xy=obstacles_xy,
        )
        if g.shape != full.shape:
            raise NavigationError(f"band grid {g.shape} != {full.shape}")
        free &= g.traversable(band.radius_m + margin_m)
    return full, free


def split_profile(
    profile: list[BandRadius], base_radius_m: float, wide_m: float = 0.08
) -> tuple[list[BandRadius], list[BandRadius]]:
    """(bands below the first one wider than the base by ``wide_m``, the rest): the robot
    drives with the first (the forward-reaching arm tip stays over the path ahead while it
    drives straight) and needs all of them to turn in place."""
    for i, b in enumerate(profile):
        if b.radius_m > base_radius_m + wide_m:
            return profile[:i] or profile[:1], profile[i:]
    return profile, []


@dataclass(frozen=True)
class RobotMasks:
    """What the executor plans on: the grid of the whole band, where the base may drive and
    where it may also turn in place (a goal, a path corner)."""

    grid: OccupancyGrid
    free: NDArray[np.bool_]
    turn_free: NDArray[np.bool_]


def robot_masks(
    voxels: Sequence[VoxelSet],
    profile: Sequence[BandRadius] | None,
    base_radius_m: float,
    cfg: NavigationConfig | None = None,
    *,
    floor_xy: NDArray[np.float64] | None = None,
    obstacles_xy: NDArray[np.float64] | None = None,
) -> RobotMasks:
    """The drive and turn masks of a robot with per-height radii ``profile`` (None: a disc of
    ``base_radius_m``); the base's disc grown by ``navigation.safety_margin_m`` (the profile's
    radii carry their own margin: :func:`dovsg.navigation.bench.height_profile`).

    Driving needs the drive bands of :func:`split_profile` **and** the base's disc clear of
    everything in the whole band: a mapped table top or counter edge stands for the legs,
    drawer fronts and plinths under it that the views rarely see (the camera looks down on
    them), so the base never plans under an overhang, and a low top (a coffee table at 0.4 m)
    counts for the base at its own height. Turning needs every band. The same masks serve the
    executor, the trial draw and the benchmarks, so that what is drawn as reachable is what
    the executor can plan."""
    cfg = cfg or NavigationConfig()
    margin = cfg.safety_margin_m
    grid = build_grid(voxels, cfg, floor_xy=floor_xy, obstacles_xy=obstacles_xy)
    base_free = grid.traversable(base_radius_m + margin)
    if not profile:
        return RobotMasks(grid, base_free, base_free)
    drive_bands, _ = split_profile(list(profile), base_radius_m)
    _, drive = layered_traversable(
        voxels, drive_bands, cfg, floor_xy=floor_xy, obstacles_xy=obstacles_xy
    )
    _, turn = layered_traversable(
        voxels, profile, cfg, floor_xy=floor_xy, obstacles_xy=obstacles_xy
    )
    free = drive & base_free
    return RobotMasks(grid, free, turn & free)
