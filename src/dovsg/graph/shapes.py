"""Per-object geometry the relation rules need: extents, rank, XY footprints, 3-D hulls.

Footprints are **rasterised XY occupancy** on a ``footprint_cell_m`` grid, closed by a few cells
and with enclosed holes filled. We chose this over the release's alpha shapes because
(a) a raster cell has area, so a one-voxel-wide (thin) or perfectly collinear footprint is still
a valid, non-empty footprint where a Delaunay-based alpha shape degenerates to nothing; (b) the
hole filling covers the patch of a table that the mug on it hides from every camera (an
enclosed gap in the table's voxels); for supporting surfaces each connected piece is also
filled to its convex hull, which covers the patch a box hides against a wall (seen only from
the front, the surface is a U around it) while separate pieces (table feet) stay apart;
(c) coverage is then an exact set ratio of integer cell keys.

Hulls are convex hulls of the occupied *volume* (voxel centres padded by half a voxel), so a
flat or collinear voxel set still has a full-dimensional hull and a voxel on the boundary
counts as inside (the release's hull test was off by one voxel).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError, cKDTree

from dovsg.geometry.voxels import unpack

_CELL_BITS = 31
_CELL_OFFSET = 1 << 30

CellKeys = NDArray[np.int64]


def cell_keys(ij: NDArray[np.int64]) -> CellKeys:
    """(N, 2) integer XY cells -> (N,) int64 keys (sorting keys sorts cells by (i, j))."""
    ij = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
    return ((ij[:, 0] + _CELL_OFFSET) << _CELL_BITS) | (ij[:, 1] + _CELL_OFFSET)


def cell_indices(keys: CellKeys) -> NDArray[np.int64]:
    k = np.asarray(keys, dtype=np.int64)
    return np.stack(
        [(k >> _CELL_BITS) - _CELL_OFFSET, (k & ((1 << _CELL_BITS) - 1)) - _CELL_OFFSET], 1
    )


def filled_footprint(cells: NDArray[np.int64], closing_cells: int) -> CellKeys:
    """Sorted unique keys of the XY cells ``cells`` (N, 2) cover, closed and hole-filled."""
    if cells.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    lo = cells.min(axis=0)
    pad = closing_cells + 1
    local = cells - lo + pad
    shape = tuple(int(s) for s in local.max(axis=0) + pad + 1)
    grid = np.zeros(shape, dtype=bool)
    grid[local[:, 0], local[:, 1]] = True
    if closing_cells > 0:
        se = np.ones((2 * closing_cells + 1,) * 2, dtype=bool)
        grid = ndimage.binary_closing(grid, structure=se)
    grid = ndimage.binary_fill_holes(grid)
    ij = np.argwhere(grid).astype(np.int64) + lo - pad
    return np.sort(cell_keys(ij))


_SQUARE = np.array([[0, 0], [0, 1], [1, 0], [1, 1]], dtype=np.float64)


def hull_filled_footprint(cells: NDArray[np.int64], closing_cells: int) -> CellKeys:
    """Like :func:`filled_footprint`, and each 8-connected piece also filled to its convex hull.

    For supporting surfaces: the patch an object hides is enclosed only when the camera saw all
    around it; against a wall (the strip behind a box on a shelf is never seen) the visible
    surface is a U around the object, whose hull covers the hidden patch. Separate pieces (the
    four feet of a table) stay separate, so their hulls do not span the gap between them.
    """
    base = filled_footprint(cells, closing_cells)
    if base.size < 3:
        return base
    ij = cell_indices(base)
    lo = ij.min(axis=0)
    local = ij - lo
    grid = np.zeros(tuple(int(v) for v in local.max(axis=0) + 1), dtype=bool)
    grid[local[:, 0], local[:, 1]] = True
    labels, _ = ndimage.label(grid, structure=np.ones((3, 3), dtype=bool))
    out = [base]
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        piece = np.argwhere(labels[sl] == k).astype(np.float64)
        if len(piece) < 3:
            continue
        corners = (piece[:, None, :] + _SQUARE[None]).reshape(-1, 2)
        try:
            eq = ConvexHull(corners).equations
        except (QhullError, ValueError):
            continue
        h, w = labels[sl].shape
        gi, gj = np.meshgrid(np.arange(h), np.arange(w), indexing="ij")
        centres = np.stack([gi.ravel(), gj.ravel()], axis=1).astype(np.float64) + 0.5
        inside = np.all(centres @ eq[:, :2].T + eq[:, 2] <= 1e-9, axis=1)
        sel = centres[inside] - 0.5
        offset = np.array([sl[0].start, sl[1].start], dtype=np.int64) + lo
        out.append(cell_keys(sel.astype(np.int64) + offset))
    return np.unique(np.concatenate(out))


def dilate_cells(keys: CellKeys, radius: int) -> CellKeys:
    """Sorted unique cell keys within ``radius`` cells (Chebyshev) of ``keys``."""
    if radius <= 0 or keys.size == 0:
        return keys
    r = np.arange(-radius, radius + 1, dtype=np.int64)
    di, dj = np.meshgrid(r, r, indexing="ij")
    deltas = (di.reshape(-1) << _CELL_BITS) + dj.reshape(-1)
    return np.unique((keys[:, None] + deltas[None, :]).reshape(-1))


def in_sorted(sorted_keys: NDArray[np.int64], query: NDArray[np.int64]) -> NDArray[np.bool_]:
    if sorted_keys.size == 0:
        return np.zeros(query.shape, dtype=bool)
    idx = np.minimum(np.searchsorted(sorted_keys, query), sorted_keys.size - 1)
    return sorted_keys[idx] == query


@dataclass(frozen=True)
class Hull:
    """Half-spaces ``normals @ p + offsets <= 0`` of a convex hull, and its volume."""

    normals: NDArray[np.float64]
    offsets: NDArray[np.float64]
    volume: float

    def contains(self, points: NDArray[np.float64], tol: float = 1e-9) -> NDArray[np.bool_]:
        return np.all(points @ self.normals.T + self.offsets <= tol, axis=1)


_CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)


def volume_hull(centres: NDArray[np.float64], voxel: float, lift: float = 0.0) -> Hull:
    """Convex hull of the cubes of the voxels (never degenerate: each voxel has volume).

    ``lift`` > 0 also sweeps the hull that far upwards (a container's interior reaching a
    little above its rim).
    """
    try:
        vertices = centres[ConvexHull(centres).vertices]
    except (QhullError, ValueError):  # coplanar / collinear / too few centres
        vertices = centres
    corners = (vertices[:, None, :] + _CUBE[None, :, :] * (voxel / 2)).reshape(-1, 3)
    if lift > 0:
        corners = np.concatenate([corners, corners + np.array([0.0, 0.0, lift])])
    hull = ConvexHull(corners)
    return Hull(hull.equations[:, :3].copy(), hull.equations[:, 3].copy(), float(hull.volume))


_SQUARE = np.array([[x, y] for x in (-1, 1) for y in (-1, 1)], dtype=np.float64)


def prism_hull(centres: NDArray[np.float64], voxel: float, lift: float = 0.0) -> Hull:
    """The XY convex hull of the voxel cubes, swept from their bottom face to their top face
    (+ ``lift``): the interior of an open container whose walls the cameras saw only in part.

    A drawer pulled open is mapped as its front and the bottom board seen from above; the hull
    of those alone is a wedge from the front's top edge down to the board's back edge, which
    leaves the upper half of a cup standing on the board outside it.
    """
    corners = (centres[:, None, :2] + _SQUARE[None, :, :] * (voxel / 2)).reshape(-1, 2)
    corners = corners[ConvexHull(corners).vertices]  # padded squares always span an area
    lo = float(centres[:, 2].min() - voxel / 2)
    hi = float(centres[:, 2].max() + voxel / 2 + lift)
    n = corners.shape[0]
    pts = np.concatenate(
        [np.column_stack([corners, np.full(n, lo)]), np.column_stack([corners, np.full(n, hi)])]
    )
    hull = ConvexHull(pts)
    return Hull(hull.equations[:, :3].copy(), hull.equations[:, 3].copy(), float(hull.volume))


@dataclass(eq=False)
class ObjectShape:
    """What the rules need of one object; computed once per object and version."""

    id: str
    label: str
    is_part: bool
    is_leaf_part: bool
    is_container_class: bool
    centres: NDArray[np.float64]
    voxel: float
    cell: float
    closing_cells: int
    _cache: dict[str, object] = field(default_factory=dict, repr=False)

    @cached_property
    def lo(self) -> NDArray[np.float64]:
        return np.asarray(self.centres.min(axis=0) - self.voxel / 2)

    @cached_property
    def hi(self) -> NDArray[np.float64]:
        return np.asarray(self.centres.max(axis=0) + self.voxel / 2)

    @property
    def bottom(self) -> float:
        return float(self.lo[2])

    @cached_property
    def min_k(self) -> int:
        """Voxel row of the lowest voxel: the exact, float-free height order of the rules."""
        return int(np.floor(self.lo[2] / self.voxel + 0.5))

    @cached_property
    def tops(self) -> NDArray[np.float64]:
        """Top face height of every voxel."""
        return np.asarray(self.centres[:, 2] + self.voxel / 2)

    @cached_property
    def voxel_cells(self) -> CellKeys:
        """XY cell key of every voxel (not unique)."""
        return cell_keys(np.floor(self.centres[:, :2] / self.cell).astype(np.int64))

    @cached_property
    def footprint(self) -> CellKeys:
        return self.layer_footprint(np.ones(self.centres.shape[0], dtype=bool))

    def layer_footprint(self, mask: NDArray[np.bool_]) -> CellKeys:
        ij = cell_indices(np.unique(self.voxel_cells[mask]))
        return filled_footprint(ij, self.closing_cells)

    def surface_footprint(self, mask: NDArray[np.bool_]) -> CellKeys:
        """Footprint of a supporting layer: pieces filled to their hulls (hidden patches)."""
        ij = cell_indices(np.unique(self.voxel_cells[mask]))
        return hull_filled_footprint(ij, self.closing_cells)

    @cached_property
    def hull(self) -> Hull:
        return volume_hull(self.centres, self.voxel)

    def container_hull(self, lift: float) -> Hull:
        """The hull swept ``lift`` upwards (cached per value)."""
        return self._cached_hull(f"hull+{lift!r}", volume_hull, lift)

    def open_hull(self, lift: float) -> Hull:
        """:func:`prism_hull` of the voxels (cached per value)."""
        return self._cached_hull(f"prism+{lift!r}", prism_hull, lift)

    def _cached_hull(self, key: str, build: Callable[..., Hull], lift: float) -> Hull:
        h = self._cache.get(key)
        if not isinstance(h, Hull):
            h = build(self.centres, self.voxel, lift)
            self._cache[key] = h
        return h

    @cached_property
    def kdtree(self) -> cKDTree:
        return cKDTree(self.centres)


def shape_from_voxel_keys(
    oid: str,
    label: str,
    keys: NDArray[np.int64],
    voxel: float,
    *,
    is_part: bool,
    is_leaf_part: bool,
    is_container_class: bool,
    cell: float,
    closing_cells: int,
) -> ObjectShape:
    centres = (unpack(keys).astype(np.float64) + 0.5) * voxel
    return ObjectShape(
        oid, label, is_part, is_leaf_part, is_container_class, centres, voxel, cell, closing_cells
    )
