"""Lift one 2-D detection to a denoised 3-D voxel set (step 6 of the method).

Masked pixels with valid depth become world points, the points become 1 cm voxels, and an
adaptive-eps DBSCAN over the voxel centres keeps the largest cluster. eps is the 95th
percentile, over voxels, of the distance to the 10th nearest neighbour, so the radius follows
the sampling density (near surfaces are dense, far ones sparse) without a tuned constant.

DBSCAN runs on voxel centres rather than raw pixels (ours): a 640x480 mask holds up to ~10^5
points but only ~10^3-10^4 voxels, and the 1 cm grid is the resolution the map keeps anyway.

Cost (ours, issue 6 speed): a close view of furniture covers ~2 x 10^5 pixels and ~3 x 10^4
voxels. The mapper lifts it with one pixel per voxel before sorting (:func:`first_pixels`,
same voxel set); eps and the neighbour pairs come from a dense index of the voxel box
(:class:`_Grid`, exact, no k-d tree); and sets over ``mapping.dbscan_coarse_above`` voxels,
or mostly empty boxes (bleed onto a far wall), run DBSCAN on 2 or 4 cm cells.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from dovsg.config import MappingConfig
from dovsg.geometry.components import connected_labels
from dovsg.geometry.filters import depth_edge_mask
from dovsg.geometry.voxels import (
    BITS,
    INDEX_MAX,
    INDEX_MIN,
    OFFSET,
    VoxelError,
    VoxelSet,
)
from dovsg.types import RGBDFrame


@dataclass
class LiftedDetection:
    """A detection in the world: its voxels, extent and the features it votes with."""

    voxels: VoxelSet
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]
    label: str
    score: float
    visual_feature: NDArray[np.float32] | None
    text_feature: NDArray[np.float32] | None
    is_part: bool = False

    @classmethod
    def of(
        cls,
        voxels: VoxelSet,
        label: str,
        score: float,
        visual: NDArray[np.float32] | None,
        text: NDArray[np.float32] | None,
        is_part: bool = False,
    ) -> LiftedDetection:
        lo, hi = voxel_extent(voxels)
        return cls(voxels, lo, hi, label, score, visual, text, is_part)


def voxel_extent(voxels: VoxelSet) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(min, max) corners of the occupied space (centres padded by half a voxel).

    Read from the keys: they sort by i first, so its range is the first and last key's,
    and j and k take one integer pass each (no float centres of every voxel)."""
    keys = voxels.keys
    if not keys.size:
        raise VoxelError("an empty voxel set has no bounds")
    field = (1 << BITS) - 1
    j, k = (keys >> BITS) & field, keys & field
    lo = np.array([keys[0] >> (2 * BITS), j.min(), k.min()], dtype=np.int64) - OFFSET
    hi = np.array([keys[-1] >> (2 * BITS), j.max(), k.max()], dtype=np.int64) - OFFSET
    size = np.float64(voxels.size)
    return lo.astype(np.float64) * size, (hi + 1).astype(np.float64) * size


EPS_SAMPLE = 4096
"""Points whose k-th neighbour distance estimates eps (ours): a percentile needs a sample,
not every point; the tree still holds all points, so each sampled distance is exact."""

STRIDE_SAMPLE = 8192
"""Pixels whose depth percentile picks a mask's lifting stride (an even sample, ours)."""

GRID_MAX_CELLS = 8_000_000
"""Largest padded bounding box (in voxels) indexed densely by :func:`grid_pairs`."""

GRID_MAX_RADIUS = 4
"""Largest DBSCAN radius (voxels) done on the 1 cm grid; wider ones go to 2 cm cells."""

COARSE_MAX_RADIUS = 8
"""Largest radius (cells) on the 2 cm grid: a thin line of bleed has its 10th neighbour 5
cells away at any cell size; wider ones fall back to the k-d tree on the 1 cm voxels."""

SPARSE_CELLS_PER_POINT = 64
"""A 1 cm box with more cells per voxel than this (a detection with bleed metres away) is
denoised on 2 cm cells: the dense index would cost more than the points."""

PAIR_CHUNK_CELLS = 1 << 15
"""Cells gathered at once when listing neighbour pairs of small sets (wide radii)."""


def adaptive_eps(
    points: NDArray[Any], knn: int, percentile: float, sample: int = EPS_SAMPLE
) -> float:
    """The ``percentile`` of the distance of each point to its ``knn``-th nearest neighbour.

    Above ``sample`` points the distances of an evenly strided ``sample`` of them are used
    (deterministic; the neighbours are still searched among all points).
    """
    pts = np.asarray(points, dtype=np.float64)
    k = min(knn, pts.shape[0] - 1)
    if k < 1:
        return 0.0
    dist, _ = cKDTree(pts).query(pts[_sample_rows(pts.shape[0], sample)], k=k + 1)
    return float(np.percentile(dist[:, k], percentile))


NUMPY_COMPONENTS_MAX_PAIRS = 20_000
"""Up to this many core pairs DBSCAN's components come from numpy rounds (ours: scipy's
sparse-matrix checks cost ~0.2 ms a call, most of the work for a small detection); above
it scipy's search is faster. Both number components alike, so the result is the same."""


def _scipy_components(
    n: int, a: NDArray[np.int64], b: NDArray[np.int64], both: NDArray[np.bool_], split: int
) -> NDArray[np.int64]:
    """Components of the core pairs ``both`` by scipy: from the first ``split`` pairs, then
    the other pairs only join components (one gather each, no graph of their own)."""
    first = np.flatnonzero(both[:split])
    graph = coo_matrix((np.ones(first.shape[0], np.int8), (a[first], b[first])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    if split < a.shape[0]:
        rest = np.flatnonzero(both[split:]) + split
        ca, cb = comp[a[rest]], comp[b[rest]]
        joins = ca != cb
        if joins.any():
            m = int(comp.max()) + 1
            links = coo_matrix(
                (np.ones(int(joins.sum()), np.int8), (ca[joins], cb[joins])), shape=(m, m)
            )
            _, merged = connected_components(links, directed=False)
            comp = merged[comp]
    return np.asarray(comp, dtype=np.int64)


def _largest_from_pairs(
    n: int, pairs: NDArray[np.int64], min_samples: int, near: int | None = None
) -> NDArray[np.bool_]:
    """DBSCAN's largest cluster given all unordered neighbour pairs within eps.

    With ``near``, the first ``near`` pairs already connect every core point to its
    neighbours in the 26-neighbourhood: on scipy's path the components come from those, and
    the other pairs only join components.
    """
    keep = np.zeros(n, dtype=bool)
    a, b = pairs[:, 0], pairs[:, 1]
    degree = np.bincount(pairs.reshape(-1), minlength=n) + 1
    core = degree >= min_samples
    if not core.any():
        return keep
    core_a, core_b = core[a], core[b]
    both = core_a & core_b
    split = pairs.shape[0] if near is None else near
    first = np.flatnonzero(both[:split])
    if first.shape[0] <= NUMPY_COMPONENTS_MAX_PAIRS:
        # numbered by lowest node as scipy numbers them, so ties in "largest" fall alike
        sel = np.concatenate([first, np.flatnonzero(both[split:]) + split])
        comp = connected_labels(n, a[sel], b[sel])
    else:
        comp = _scipy_components(n, a, b, both, split)
    label = np.where(core, comp, -1)
    if not core.all():
        # border points: take the cluster of any core neighbour
        border_a = ~core_a & core_b
        border_b = core_a & ~core_b
        label[a[border_a]] = comp[b[border_a]]
        label[b[border_b]] = comp[a[border_b]]
    members = label[label >= 0]
    best = np.bincount(members).argmax()
    return label == best


def largest_dbscan_cluster(points: NDArray[Any], eps: float, min_samples: int) -> NDArray[np.bool_]:
    """Membership (N,) bool of the largest DBSCAN cluster (all False when there is none).

    Core points have >= ``min_samples`` points (themselves included) within ``eps``; clusters
    are connected components of core points; border points join a neighbouring core's cluster.
    """
    pts = np.asarray(points, dtype=np.float64)
    n = pts.shape[0]
    if n < min_samples or not eps > 0:
        return np.zeros(n, dtype=bool)
    pairs = cKDTree(pts).query_pairs(eps, output_type="ndarray")
    return _largest_from_pairs(n, pairs.astype(np.int64, copy=False), min_samples)


def stencil(radius: float) -> NDArray[np.int64]:
    """Integer offsets o != 0 with |o| <= ``radius``, one of each +-o pair (o > 0 by sign of
    its first non-zero coordinate)."""
    return _stencil(float(radius))


@lru_cache(maxsize=64)
def _stencil(radius: float) -> NDArray[np.int64]:
    r = int(np.floor(radius))
    g = np.arange(-r, r + 1, dtype=np.int64)
    o = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    o = o[(o * o).sum(axis=1) <= radius * radius]
    first = np.where(o[:, 0] != 0, o[:, 0], np.where(o[:, 1] != 0, o[:, 1], o[:, 2]))
    out = o[first > 0]
    out = out[np.argsort((out * out).sum(axis=1), kind="stable")]  # nearest first
    out.flags.writeable = False
    return out


@lru_cache(maxsize=16)
def _shells(radius: int) -> tuple[tuple[int, NDArray[np.int64]], ...]:
    """(squared distance, offsets) of every non-zero offset within ``radius``, nearest first."""
    r = np.arange(-radius, radius + 1, dtype=np.int64)
    o = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    d2 = (o * o).sum(axis=1)
    keep = (d2 > 0) & (d2 <= radius * radius)
    o, d2 = o[keep], d2[keep]
    return tuple((int(v), o[d2 == v]) for v in np.unique(d2).tolist())


class _Grid:
    """A dense index of grid points: their padded bounding box as a flat array of rows.

    The padding (``pad`` cells on every side) keeps every offset up to ``pad`` inside the
    box, so a neighbour lookup is ``table[flat + delta]`` with no bounds test and no wrap.
    """

    def __init__(self, ijk: NDArray[np.int64], pad: int) -> None:
        lo = ijk.min(axis=0) - pad
        dims = ijk.max(axis=0) - lo + 1 + pad
        self.strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
        self.flat = (ijk - lo) @ self.strides
        self.table = np.full(int(np.prod(dims)), -1, dtype=np.int32)
        self.table[self.flat] = np.arange(ijk.shape[0], dtype=np.int32)

    @staticmethod
    def fits(ijk: NDArray[np.int64], pad: int, cells_per_point: float = np.inf) -> bool:
        """Whether the padded box holds at most :data:`GRID_MAX_CELLS` cells and at most
        ``cells_per_point`` per point."""
        dims = ijk.max(axis=0) - ijk.min(axis=0) + 1 + 2 * pad
        cells = float(np.prod(dims.astype(np.float64)))
        return cells <= min(GRID_MAX_CELLS, cells_per_point * ijk.shape[0])

    def knn_distance(
        self, rows: NDArray[np.int64], k: int, radius: int, enough: int | None = None
    ) -> NDArray[np.float64]:
        """Distance of each of ``rows`` to its ``k``-th nearest other point (inf beyond
        ``radius``): occupied cells are counted shell by shell of equal squared distance,
        and a point leaves the loop once it has ``k`` neighbours. Exact on the grid.

        With ``enough``, the loop also stops once that many points are done; the others
        stay inf (they are farther than every finished one, so a percentile that only needs
        the ``enough`` nearest is unchanged).
        """
        out = np.full(rows.shape[0], np.inf)
        count = np.zeros(rows.shape[0], dtype=np.int64)
        active = np.arange(rows.shape[0])
        stop = rows.shape[0] if enough is None else enough
        for d2, offsets in _shells(radius):
            if not active.size or rows.shape[0] - active.size >= stop:
                break
            at = self.flat[rows[active]]
            hits = self.table[at[:, None] + (offsets @ self.strides)[None, :]] >= 0
            count[active] += hits.sum(axis=1)
            done = count[active] >= k
            out[active[done]] = np.sqrt(d2)
            active = active[~done]
        return out

    def pairs(self, radius: float) -> NDArray[np.int64]:
        """All unordered pairs within ``radius`` cells (``radius`` <= the padding)."""
        return self.split_pairs(radius)[0]

    def split_pairs(self, radius: float) -> tuple[NDArray[np.int64], int]:
        """:meth:`pairs`, the 26-neighbour ones (offsets of length <= sqrt 3) first, and how
        many of those there are."""
        offsets = stencil(radius)
        deltas = offsets @ self.strides
        near = int(np.count_nonzero((offsets * offsets).sum(axis=1) <= 3))
        n = self.flat.shape[0]
        rows, cols = [], []
        # few points and many offsets (a wide radius): gather a chunk of offsets at once
        step = max(1, PAIR_CHUNK_CELLS // max(1, n))
        n_near = 0
        for part in (deltas[:near], deltas[near:]):
            for c in range(0, part.shape[0], step):
                if step == 1:
                    other = self.table[self.flat + part[c]]
                    hit = np.flatnonzero(other >= 0)
                    rows.append(hit)
                else:
                    chunk = part[c : c + step]
                    other = self.table[(self.flat[:, None] + chunk[None, :]).reshape(-1)]
                    hit = np.flatnonzero(other >= 0)
                    rows.append(hit // chunk.shape[0])
                cols.append(other[hit].astype(np.int64))
            if not n_near:
                n_near = sum(r.shape[0] for r in rows)
        if not rows:
            return np.zeros((0, 2), dtype=np.int64), 0
        return np.stack([np.concatenate(rows), np.concatenate(cols)], axis=1), n_near


def grid_pairs(ijk: NDArray[np.int64], radius: float) -> NDArray[np.int64] | None:
    """All unordered pairs of grid points within ``radius`` (in cells), by a dense index.

    The points' padded bounding box becomes a flat array holding each point's row, so every
    stencil offset is one gather (no tree, no sort). None when the box is too large or the
    radius too wide for that to pay (the caller falls back to the k-d tree).
    """
    if ijk.shape[0] == 0 or radius > GRID_MAX_RADIUS:
        return None
    pad = int(np.floor(radius))
    if not _Grid.fits(ijk, pad):
        return None
    return _Grid(ijk, pad).pairs(radius)


def _sample_rows(n: int, sample: int) -> NDArray[np.int64]:
    """The evenly strided rows :func:`adaptive_eps` estimates eps from."""
    if sample > 0 and n > sample:
        return np.linspace(0, n - 1, sample).astype(np.int64)
    return np.arange(n, dtype=np.int64)


def _grid_cluster(
    ijk: NDArray[np.int64],
    cfg: MappingConfig,
    max_radius: int = GRID_MAX_RADIUS,
    cells_per_point: float = np.inf,
) -> NDArray[np.bool_] | None:
    """Largest adaptive-eps DBSCAN cluster of integer grid points, all on the dense grid
    (eps from the shell counts, pairs from the stencil); None when eps exceeds
    ``max_radius`` or the box is too large (the caller goes coarser or to the
    k-d tree). Equal to the k-d tree path: same eps sample, same pairs."""
    n = ijk.shape[0]
    if not _Grid.fits(ijk, max_radius, cells_per_point):
        return None
    grid = _Grid(ijk, max_radius)
    k = min(cfg.dbscan_knn, n - 1)
    rows = _sample_rows(n, EPS_SAMPLE)
    # numpy's linear percentile reads the order statistics at floor/ceil of q (m - 1)
    enough = int(np.ceil(cfg.dbscan_eps_percentile / 100 * (rows.shape[0] - 1))) + 1
    dist = grid.knn_distance(rows, k, max_radius, enough)
    with np.errstate(invalid="ignore"):  # inf - inf when eps lies beyond the radius
        eps = float(np.percentile(dist, cfg.dbscan_eps_percentile))
    if not np.isfinite(eps):
        return None
    if not eps > 0:
        return np.zeros(n, dtype=bool)
    # on a regular grid the k-th neighbour distance can equal eps exactly; a hair more keeps
    # the "<= eps" test from depending on rounding
    pairs, near = grid.split_pairs(eps * (1 + 1e-6))
    return _largest_from_pairs(n, pairs, cfg.dbscan_min_samples, near)


def _tree_cluster(ijk: NDArray[np.int64], cfg: MappingConfig) -> NDArray[np.bool_]:
    eps = adaptive_eps(ijk, cfg.dbscan_knn, cfg.dbscan_eps_percentile)
    if not eps > 0:
        return np.zeros(ijk.shape[0], dtype=bool)
    return largest_dbscan_cluster(ijk, eps * (1 + 1e-6), cfg.dbscan_min_samples)


def _coarse_cluster(
    keys: NDArray[np.int64], cfg: MappingConfig, level: int = 1
) -> NDArray[np.bool_] | None:
    """DBSCAN on cells of 2^level voxels a side; a voxel is kept when its cell is."""
    cells, inverse = coarse_cells(keys, level)
    if cells.shape[0] < cfg.dbscan_min_samples:
        return None
    keep = _grid_cluster(cells, cfg, COARSE_MAX_RADIUS)
    return None if keep is None else keep[inverse]


def coarse_cells(
    keys: NDArray[np.int64], level: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The distinct cells of 2^level voxels a side holding the voxels of sorted ``keys``
    (cell indices, in raster order) and each voxel's cell row.

    Works on the key fields: OFFSET is a multiple of 2^level, so a field shifted right is
    the cell index plus a constant. Cells are counted on their dense box when it is small
    (no sort), else by sorting the cell keys.
    """
    field = (1 << BITS) - 1
    shift = OFFSET >> level
    ci = keys >> (2 * BITS + level)  # non-decreasing: keys sort by i first
    cj = ((keys >> BITS) & field) >> level
    ck = (keys & field) >> level
    lo = np.array([ci[0], cj.min(), ck.min()], dtype=np.int64)
    dims = np.array([ci[-1], cj.max(), ck.max()], dtype=np.int64) - lo + 1
    if float(np.prod(dims.astype(np.float64))) > max(1 << 16, 8 * keys.shape[0]):
        cell_keys, inverse = np.unique((ci << (2 * BITS)) | (cj << BITS) | ck, return_inverse=True)
        cells = np.stack(
            [cell_keys >> (2 * BITS), (cell_keys >> BITS) & field, cell_keys & field], axis=1
        )
        return cells - shift, inverse.reshape(-1)
    flat = ((ci - lo[0]) * dims[1] + (cj - lo[1])) * dims[2] + (ck - lo[2])
    occupied = np.bincount(flat, minlength=int(np.prod(dims))) > 0
    rank = np.cumsum(occupied) - 1
    where = np.flatnonzero(occupied)
    cells = np.stack(np.unravel_index(where, tuple(dims.tolist())), axis=1) + (lo - shift)
    return cells.astype(np.int64), rank[flat]


def coarse_level(n: int, coarse_above: int) -> int:
    """Halvings of the grid before DBSCAN for a set of ``n`` voxels: 0 up to
    ``coarse_above``, 1 (2 cm) up to 4x that, then 2 (4 cm); a surface keeps ~1/4 of its
    cells per halving, so the work stays near ``coarse_above`` cells."""
    if coarse_above <= 0 or n <= coarse_above:
        return 0
    return 1 if n <= 4 * coarse_above else 2


def denoise_voxels(voxels: VoxelSet, cfg: MappingConfig) -> VoxelSet:
    """Keep the largest adaptive-eps DBSCAN cluster of a voxel set (empty if none).

    Works in voxel units on the integer grid: the distances between voxel centres are those
    of their indices, so the eps-neighbours are a fixed stencil of offsets and the dense
    :class:`_Grid` finds them, and eps, exactly (the k-d tree only where the grid does not
    fit).

    Sets above ``cfg.dbscan_coarse_above`` voxels run on cells of 2 voxels, above 4x that on
    cells of 4 (:func:`coarse_level`), and sparse ones (a mostly empty box, or eps wider
    than the grid's radius) on cells of 2 (ours): a close view of a table holds ~3 x 10^4
    voxels, and DBSCAN there only has to cut off background that lies metres away, which
    coarser cells do as well at a fraction of the cost.
    """
    n = len(voxels)
    if n < cfg.dbscan_min_samples:
        return VoxelSet.empty(voxels.size)
    coarse_above = cfg.dbscan_coarse_above
    keep = None
    level = coarse_level(n, coarse_above)
    if level:
        keep = _coarse_cluster(voxels.keys, cfg, level)
    if keep is None:
        ijk = voxels.indices()
        # a box mostly empty (bleed onto a far wall) is cheaper on 2 cm cells
        sparse_ok = np.inf if coarse_above <= 0 else SPARSE_CELLS_PER_POINT
        keep = _grid_cluster(ijk, cfg, GRID_MAX_RADIUS, sparse_ok)
        if keep is None and coarse_above > 0 and n <= coarse_above:  # sparse, or eps > 4
            keep = _coarse_cluster(voxels.keys, cfg)
        if keep is None:
            keep = _tree_cluster(ijk, cfg)
    return voxels.select(keep)


def depth_edges(depth: NDArray[Any], jump_m: float, margin_px: int) -> NDArray[np.bool_]:
    """Pixels within ``margin_px`` of a depth discontinuity larger than ``jump_m``.

    A mask that bleeds a few pixels over an object's silhouette picks up the surface behind
    (or in front of) it; those pixels sit next to a depth jump, so dropping this band before
    lifting removes the halo without touching the object's interior.
    """
    edge = depth_edge_mask(np.nan_to_num(np.asarray(depth, np.float32), nan=0.0), jump_m)
    if margin_px > 1 and edge.any():
        k = np.ones((2 * margin_px - 1, 2 * margin_px - 1), np.uint8)
        edge = cv2.dilate(edge.astype(np.uint8), k).astype(bool)
    return edge


def pixel_stride(
    depth: NDArray[Any], focal: float, voxel_size: float, pixels_per_voxel: float
) -> int:
    """Largest pixel step that still puts ``pixels_per_voxel`` samples on a voxel edge at the
    90th-percentile depth of ``depth`` (1 when pixels are coarser than that)."""
    if depth.size == 0 or pixels_per_voxel <= 0:
        return 1
    if depth.size > 2 * STRIDE_SAMPLE:  # a percentile needs a sample, not every pixel
        depth = depth[:: depth.size // STRIDE_SAMPLE]
    far = float(np.percentile(depth, 90))
    if not far > 0:
        return 1
    return int(max(1, min(8, np.floor(voxel_size * focal / (far * pixels_per_voxel)))))


def mask_voxels(
    frame: RGBDFrame,
    mask: NDArray[np.bool_],
    voxel_size: float,
    depth_min: float,
    depth_max: float,
    pixels_per_voxel: float = 0.0,
    one_per_view: bool = False,
) -> VoxelSet:
    """Voxels of the pixels of ``mask`` with depth in [depth_min, depth_max] (world frame).

    With ``pixels_per_voxel > 0`` the mask is subsampled on a regular pixel grid wherever
    pixels are much finer than voxels (:func:`pixel_stride`): the voxels stay the same, the
    cost drops with the square of the stride. Only the mask's pixels are touched (one pass
    over the image to find them), not the whole depth image per detection.

    ``one_per_view`` (the mapper's lifting, ours): every voxel counts one observation and
    takes the colour of one of its pixels, after :func:`first_pixels` drops the pixels whose
    earlier neighbours fell in the same voxel. The voxel set is unchanged, but a close view
    of furniture (~5 pixels per voxel) sorts ~4x fewer keys. (Views still average colours:
    fusion weights them by counts.)
    """
    if frame.pose is None:
        raise ValueError(f"frame {frame.frame_id} has no pose; lifting needs camera-to-world")
    intr = frame.intrinsics
    flat = np.flatnonzero(mask)
    z = frame.depth.reshape(-1)[flat].astype(np.float64)
    # NaN fails both tests, and a positive lower bound rules out z <= 0
    lowest = max(depth_min, float(np.nextafter(0.0, 1.0)))
    with np.errstate(invalid="ignore"):
        ok = (z >= lowest) & (z <= depth_max)
        if not np.isfinite(depth_max):
            ok &= np.isfinite(z)
    if not ok.all():
        flat, z = flat[ok], z[ok]
    v, u = np.divmod(flat, intr.width)
    stride = 1
    if pixels_per_voxel > 0 and z.size:
        stride = pixel_stride(z, min(intr.fx, intr.fy), voxel_size, pixels_per_voxel)
        if stride > 1:
            on_grid = (u % stride == 0) & (v % stride == 0)
            flat, z, u, v = flat[on_grid], z[on_grid], u[on_grid], v[on_grid]
    if flat.size == 0:
        return VoxelSet.empty(voxel_size)
    if not one_per_view:
        cam = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
        pose = np.asarray(frame.pose, dtype=np.float64)
        pts = cam @ pose[:3, :3].T + pose[:3, 3]
        return VoxelSet.from_points(pts, frame.rgb.reshape(-1, 3)[flat], size=voxel_size)
    keys = pixel_keys(u, v, z, frame, voxel_size)
    first = first_pixels(keys, flat, intr.width, intr.height, stride)
    keys, flat = keys[first], flat[first]
    order = np.argsort(keys)
    k = keys[order]
    starts = np.flatnonzero(np.concatenate(([True], k[1:] != k[:-1])))
    colours = frame.rgb.reshape(-1, 3)[flat[order[starts]]].astype(np.float32)
    if frame.rgb.dtype == np.uint8:
        colours /= np.float32(255.0)
    return VoxelSet(
        _frozen(k[starts]),
        _frozen(colours),
        _frozen(np.ones(starts.shape[0], dtype=np.int64)),
        voxel_size,
    )


def pixel_keys(
    u: NDArray[np.int64],
    v: NDArray[np.int64],
    z: NDArray[np.float64],
    frame: RGBDFrame,
    voxel_size: float,
) -> NDArray[np.int64]:
    """Voxel keys of pixels (u, v) at depth z, straight from per-column and per-row tables.

    World coordinate i, in voxels, is ``z * (A_i[u] + B_i[v]) + t_i / size``: the camera ray
    of a pixel is separable in u and v, so each axis costs two small-table gathers, one
    multiply-add and a floor instead of the (N, 3) back-projection, the matrix product and
    the stacking. Agrees with ``point_keys`` of the back-projected points except for points
    within rounding of a voxel face.
    """
    intr = frame.intrinsics
    pose = np.asarray(frame.pose, dtype=np.float64)
    rot, t = pose[:3, :3] / voxel_size, pose[:3, 3] / voxel_size
    ray_u = (np.arange(intr.width, dtype=np.float64) - intr.cx) / intr.fx
    ray_v = (np.arange(intr.height, dtype=np.float64) - intr.cy) / intr.fy
    keys = np.zeros(z.shape[0], dtype=np.int64)
    z_max = float(z.max()) if z.size else 0.0
    for axis in range(3):
        per_u = rot[axis, 0] * ray_u + rot[axis, 2]
        per_v = rot[axis, 1] * ray_v
        # one bound from the small tables instead of a min/max pass over every pixel
        reach = abs(t[axis]) + z_max * (np.abs(per_u).max() + np.abs(per_v).max())
        if not reach < OFFSET - 1:
            raise VoxelError(
                f"voxel index out of the key range [{INDEX_MIN}, {INDEX_MAX}] in frame "
                f"{frame.frame_id}; use a larger voxel size or recentre the poses"
            )
        col = per_u[u]
        col += per_v[v]
        col *= z
        # shifted by OFFSET the index is positive, so truncation is the floor
        col += t[axis] + OFFSET
        keys |= col.astype(np.int64) << (BITS * (2 - axis))
    return keys


def first_pixels(
    keys: NDArray[np.int64], flat: NDArray[np.int64], width: int, height: int, stride: int = 1
) -> NDArray[np.bool_]:
    """Pixels (at flat image index ``flat``, on a ``stride`` grid) whose voxel ``keys`` differ
    from those of their left, upper-left, upper and upper-right neighbours on that grid.

    Every voxel keeps at least one pixel: its first in raster order, since each of those
    neighbours comes earlier in raster order (across a row end too). Far fewer keys remain
    to sort where pixels are finer than voxels.
    """
    row = stride * width
    pad = row + stride
    image = np.full(height * width + 2 * pad, -1, dtype=np.int64)
    at = flat + pad
    image[at] = keys
    keep = image[at - stride] != keys
    for back in (row, row + stride, row - stride):
        keep &= image[at - back] != keys
    return keep


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.flags.writeable = False
    return a
