"""Lift one 2-D detection to a denoised 3-D voxel set (step 6 of the method).

Masked pixels with valid depth become world points, the points become 1 cm voxels, and an
adaptive-eps DBSCAN over the voxel centres keeps the largest cluster. eps is the 95th
percentile, over voxels, of the distance to the 10th nearest neighbour, so the radius follows
the sampling density (near surfaces are dense, far ones sparse) without a tuned constant.

DBSCAN runs on voxel centres rather than raw pixels (ours): a 640x480 mask holds up to ~10^5
points but only ~10^3-10^4 voxels, and the 1 cm grid is the resolution the map keeps anyway.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from dovsg.config import MappingConfig
from dovsg.geometry.filters import depth_edge_mask
from dovsg.geometry.voxels import VoxelSet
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
    """(min, max) corners of the occupied space (centres padded by half a voxel)."""
    lo, hi = voxels.bounds()
    half = voxels.size / 2
    return lo - half, hi + half


EPS_SAMPLE = 4096
"""Points whose k-th neighbour distance estimates eps (ours): a percentile needs a sample,
not every point; the tree still holds all points, so each sampled distance is exact."""

GRID_MAX_CELLS = 8_000_000
"""Largest padded bounding box (in voxels) indexed densely by :func:`grid_pairs`."""

GRID_MAX_RADIUS = 4
"""Largest DBSCAN radius (voxels) done on the grid; wider ones fall back to the k-d tree."""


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
    query = pts
    if sample > 0 and pts.shape[0] > sample:
        query = pts[np.linspace(0, pts.shape[0] - 1, sample).astype(np.int64)]
    dist, _ = cKDTree(pts).query(query, k=k + 1)
    return float(np.percentile(dist[:, k], percentile))


def _largest_from_pairs(n: int, pairs: NDArray[np.int64], min_samples: int) -> NDArray[np.bool_]:
    """DBSCAN's largest cluster given all unordered neighbour pairs within eps."""
    keep = np.zeros(n, dtype=bool)
    degree = np.bincount(pairs.reshape(-1), minlength=n) + 1
    core = degree >= min_samples
    if not core.any():
        return keep
    both = core[pairs[:, 0]] & core[pairs[:, 1]]
    cp = pairs[both]
    graph = coo_matrix((np.ones(cp.shape[0], np.int8), (cp[:, 0], cp[:, 1])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    label = np.where(core, comp, -1)
    # border points: take the cluster of any core neighbour
    a, b = pairs[:, 0], pairs[:, 1]
    border_a = ~core[a] & core[b]
    border_b = core[a] & ~core[b]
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
    r = int(np.floor(radius))
    g = np.arange(-r, r + 1, dtype=np.int64)
    o = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    o = o[(o * o).sum(axis=1) <= radius * radius]
    first = np.where(o[:, 0] != 0, o[:, 0], np.where(o[:, 1] != 0, o[:, 1], o[:, 2]))
    return o[first > 0]


def grid_pairs(ijk: NDArray[np.int64], radius: float) -> NDArray[np.int64] | None:
    """All unordered pairs of grid points within ``radius`` (in cells), by a dense index.

    The points' padded bounding box becomes a flat array holding each point's row, so every
    stencil offset is one gather (no tree, no sort). None when the box is too large or the
    radius too wide for that to pay (the caller falls back to the k-d tree).
    """
    n = ijk.shape[0]
    if n == 0 or radius > GRID_MAX_RADIUS:
        return None
    r = int(np.floor(radius))
    lo = ijk.min(axis=0) - r
    dims = ijk.max(axis=0) - lo + 1 + r
    if float(np.prod(dims.astype(np.float64))) > GRID_MAX_CELLS:
        return None
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    flat = (ijk - lo) @ strides
    table = np.full(int(np.prod(dims)), -1, dtype=np.int32)
    table[flat] = np.arange(n, dtype=np.int32)
    rows, cols = [], []
    for delta in (stencil(radius) @ strides).tolist():
        other = table[flat + delta]
        hit = np.flatnonzero(other >= 0)
        rows.append(hit)
        cols.append(other[hit].astype(np.int64))
    if not rows:
        return np.zeros((0, 2), dtype=np.int64)
    return np.stack([np.concatenate(rows), np.concatenate(cols)], axis=1)


def denoise_voxels(voxels: VoxelSet, cfg: MappingConfig) -> VoxelSet:
    """Keep the largest adaptive-eps DBSCAN cluster of a voxel set (empty if none).

    Works in voxel units on the integer grid: the distances between voxel centres are those
    of their indices, so the eps-neighbours are a fixed stencil of offsets and
    :func:`grid_pairs` finds them exactly (the k-d tree only where the grid does not fit).
    """
    n = len(voxels)
    if n < cfg.dbscan_min_samples:
        return VoxelSet.empty(voxels.size)
    ijk = voxels.indices()
    eps = adaptive_eps(ijk, cfg.dbscan_knn, cfg.dbscan_eps_percentile)
    if not eps > 0:
        return VoxelSet.empty(voxels.size)
    # on a regular grid the k-th neighbour distance can equal eps exactly; a hair more keeps
    # the "<= eps" test from depending on rounding
    eps *= 1 + 1e-6
    pairs = grid_pairs(ijk, eps)
    if pairs is None:
        keep = largest_dbscan_cluster(ijk, eps, cfg.dbscan_min_samples)
    else:
        keep = _largest_from_pairs(n, pairs, cfg.dbscan_min_samples)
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
) -> VoxelSet:
    """Voxels of the pixels of ``mask`` with depth in [depth_min, depth_max] (world frame).

    With ``pixels_per_voxel > 0`` the mask is subsampled on a regular pixel grid wherever
    pixels are much finer than voxels (:func:`pixel_stride`): the voxels stay the same, the
    cost drops with the square of the stride. Only the mask's pixels are touched (one pass
    over the image to find them), not the whole depth image per detection.
    """
    if frame.pose is None:
        raise ValueError(f"frame {frame.frame_id} has no pose; lifting needs camera-to-world")
    intr = frame.intrinsics
    flat = np.flatnonzero(mask)
    z = frame.depth.reshape(-1)[flat].astype(np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z >= depth_min) & (z <= depth_max) & (z > 0)
    flat, z = flat[ok], z[ok]
    v, u = np.divmod(flat, intr.width)
    if pixels_per_voxel > 0 and z.size:
        stride = pixel_stride(z, min(intr.fx, intr.fy), voxel_size, pixels_per_voxel)
        if stride > 1:
            on_grid = (u % stride == 0) & (v % stride == 0)
            flat, z, u, v = flat[on_grid], z[on_grid], u[on_grid], v[on_grid]
    if flat.size == 0:
        return VoxelSet.empty(voxel_size)
    cam = np.stack([(u - intr.cx) / intr.fx * z, (v - intr.cy) / intr.fy * z, z], axis=1)
    pose = np.asarray(frame.pose, dtype=np.float64)
    pts = cam @ pose[:3, :3].T + pose[:3, 3]
    colours = frame.rgb.reshape(-1, 3)[flat]
    return VoxelSet.from_points(pts, colours, size=voxel_size)
