"""Class-agnostic geometric segmentation of a floor-aligned RGB-D frame (no models).

For real scans with no detector weights offline. Per frame, at ``geometric.pixel_stride``:

1. **Large planes** (Open3D RANSAC on the world points, successive remainders, each holding
   >= ``min_plane_fraction`` of the points) are classified by their normal against world +z
   (the floor-aligned frame): horizontal below ``floor_height_m`` -> ``floor``, horizontal
   above -> ``table`` (a table or counter top), vertical -> ``wall``; oblique planes are left
   to step 2. A plane's inliers are split into image-connected pieces, one segment each (two
   tables at the same height are two segments).
2. **Everything else** is clustered on the pixel grid: neighbouring pixels join when their
   3-D distance is under ``edge_abs_m + edge_rel * depth`` and their CIE Lab colour differs
   by less than ``colour_delta`` (connected components). Components of at least
   ``min_segment_px`` working pixels become ``object`` segments.

Segments become :class:`Detection` records at full resolution with pixel-statistics visual
features (:mod:`dovsg.perception.pixelstats`, masked/padded crop mix as for CLIP) and text
features of their label; the mapper never maps ``floor`` or ``wall``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from dovsg.config import Config, GeometricConfig
from dovsg.perception.base import Detection, TextEncoder
from dovsg.perception.pixelstats import PixelStatsEncoder
from dovsg.perception.postprocess import (
    PostprocessParams,
    boxes_from_masks,
    fuse_visual,
)
from dovsg.types import RGBDFrame

OBJECT, FLOOR, WALL, TABLE = "object", "floor", "wall", "table"


@dataclass
class Segment:
    mask: NDArray[np.bool_]
    """Working-resolution mask."""
    label: str


def plane_label(normal: NDArray[np.float64], height: float, cfg: GeometricConfig) -> str | None:
    """floor / table / wall from a unit normal and the plane's height; None when oblique."""
    up = abs(float(normal[2]))
    if up >= np.cos(np.radians(cfg.horizontal_deg)):
        return FLOOR if height < cfg.floor_height_m else TABLE
    if up <= np.sin(np.radians(cfg.vertical_deg)):
        return WALL
    return None


def _components(mask: NDArray[np.bool_], min_px: int) -> list[NDArray[np.bool_]]:
    n, lab = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    if n <= 1:
        return []
    sizes = np.bincount(lab.reshape(-1), minlength=n)
    return [lab == k for k in range(1, n) if sizes[k] >= min_px]


def _area_m2(mask: NDArray[np.bool_], cam: NDArray[np.float64], focal: float, stride: int) -> float:
    """Surface area seen by the pixels of ``mask`` (fronto-parallel approximation)."""
    z = cam[..., 2][mask]
    return float(np.sum((z * stride / focal) ** 2))


def extract_plane_segments(
    points: NDArray[np.float64],
    cam: NDArray[np.float64],
    valid: NDArray[np.bool_],
    cfg: GeometricConfig,
    focal: float,
    stride: int,
    seed: int = 0,
) -> list[Segment]:
    """Large planes of organised (H, W, 3) world and camera point images (module docstring).

    A plane piece must cover ``min_plane_area_m2``: a box lid is an object, not a table top.
    """
    import open3d as o3d

    h, w = valid.shape
    flat = np.flatnonzero(valid)
    total = flat.size
    remaining = flat
    out: list[Segment] = []
    o3d.utility.random.seed(seed)
    min_inliers = max(50, int(cfg.min_plane_fraction * total))
    for _ in range(cfg.max_planes):
        if remaining.size < min_inliers:
            break
        pts = points.reshape(-1, 3)[remaining]
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
        model, idx = cloud.segment_plane(
            distance_threshold=cfg.plane_distance_m, ransac_n=3, num_iterations=cfg.plane_iterations
        )
        idx = np.asarray(idx, dtype=np.int64)
        if idx.size < min_inliers:
            break
        normal = np.asarray(model[:3], dtype=np.float64)
        normal /= max(float(np.linalg.norm(normal)), 1e-12)
        inlier_pixels = remaining[idx]
        label = plane_label(normal, float(np.median(pts[idx, 2])), cfg)
        keep = np.ones(remaining.size, dtype=bool)
        if label is not None:
            plane_mask = np.zeros(h * w, dtype=bool)
            plane_mask[inlier_pixels] = True
            pieces = [
                p
                for p in _components(plane_mask.reshape(h, w), cfg.min_segment_px)
                if _area_m2(p, cam, focal, stride) >= cfg.min_plane_area_m2
            ]
            for piece in pieces:
                out.append(Segment(piece, label))
            taken = np.zeros(h * w, dtype=bool)
            for piece in pieces:
                taken |= piece.reshape(-1)
            keep = ~taken[remaining]
        else:
            keep[idx] = False  # oblique: its pixels stay free for clustering; next plane
        remaining = remaining[keep]
    return out


def cluster_rest(
    points: NDArray[np.float64],
    lab: NDArray[np.float32],
    free: NDArray[np.bool_],
    cfg: GeometricConfig,
) -> list[Segment]:
    """Pixel-graph components of the ``free`` pixels, split at 3-D gaps and colour edges."""
    h, w = free.shape
    dist = np.linalg.norm(points, axis=-1)  # range from the camera: the noise scale
    rows, cols = [], []
    idx = np.arange(h * w).reshape(h, w)
    # right, down, and both diagonals: 8-connectivity with each pair once
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        lo, hi = max(0, -dx), w - max(0, dx)
        a = (slice(0, h - dy), slice(lo, hi))
        b = (slice(dy, h), slice(lo + dx, hi + dx))
        both = free[a] & free[b]
        gap = np.linalg.norm(points[a] - points[b], axis=-1)
        near = gap < cfg.edge_abs_m + cfg.edge_rel * np.minimum(dist[a], dist[b])
        similar = np.linalg.norm(lab[a] - lab[b], axis=-1) < cfg.colour_delta
        ok = both & near & similar
        rows.append(idx[a][ok])
        cols.append(idx[b][ok])
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    graph = coo_matrix((np.ones(r.size, np.int8), (r, c)), shape=(h * w, h * w))
    _, comp = connected_components(graph, directed=False)
    comp = comp.reshape(h, w)
    labels_free = comp[free]
    if labels_free.size == 0:
        return []
    sizes = np.bincount(labels_free)
    big = np.flatnonzero(sizes >= cfg.min_segment_px)
    return [Segment(free & (comp == k), OBJECT) for k in big.tolist()]


def segment_frame(frame: RGBDFrame, config: Config, seed: int = 0) -> list[Segment]:
    """Working-resolution segments of one posed frame (world assumed floor-aligned)."""
    cfg = config.geometric
    if frame.pose is None:
        return []
    s = max(1, cfg.pixel_stride)
    depth = np.asarray(frame.depth, dtype=np.float64)[::s, ::s]
    h, w = depth.shape
    intr = frame.intrinsics
    v, u = np.mgrid[0:h, 0:w] * s
    with np.errstate(invalid="ignore"):
        valid = (
            np.isfinite(depth)
            & (depth >= config.scan.depth_min_m)
            & (depth <= config.scan.depth_max_m)
        )
    valid &= ~frame.excluded_mask[::s, ::s]
    if valid.sum() < cfg.min_segment_px:
        return []
    d = np.where(valid, depth, 0.0)
    cam = np.stack([(u - intr.cx) / intr.fx * d, (v - intr.cy) / intr.fy * d, d], axis=-1)
    pose = np.asarray(frame.pose)
    world = cam @ pose[:3, :3].T + pose[:3, 3]
    focal = min(intr.fx, intr.fy)
    planes = extract_plane_segments(world, cam, valid, cfg, focal, s, seed)
    free = valid.copy()
    for seg in planes:
        free &= ~seg.mask
    rgb = np.ascontiguousarray(frame.rgb[::s, ::s]).astype(np.float32) / 255.0
    lab = np.asarray(cv2.cvtColor(rgb, cv2.COLOR_RGB2LAB), dtype=np.float32)
    return planes + cluster_rest(cam, lab, free, cfg)


def upsample(
    masks: NDArray[np.bool_], stride: int, depth: NDArray[np.float64], cfg: GeometricConfig
) -> NDArray[np.bool_]:
    """(N, h, w) working masks -> (N, H, W) full-resolution masks.

    Nearest-neighbour, then a full pixel is kept only where its depth agrees with the working
    pixel it inherits from: otherwise every silhouette would gain a one-pixel halo of
    whatever lies behind it.
    """
    h_full, w_full = depth.shape
    rows = np.minimum(np.arange(h_full) // stride, masks.shape[1] - 1)
    cols = np.minimum(np.arange(w_full) // stride, masks.shape[2] - 1)
    out = masks[:, rows][:, :, cols]
    rep = depth[::stride, ::stride][np.ix_(rows, cols)]
    with np.errstate(invalid="ignore"):
        agree = np.abs(depth - rep) < cfg.edge_abs_m + cfg.edge_rel * rep
    return out & agree[None]


class GeometricSegmenter:
    """``frame(frame) -> list[Detection]``: the geometric back end of ``dovsg map``."""

    def __init__(self, config: Config, text_encoder: TextEncoder) -> None:
        self.config = config
        self.text_encoder = text_encoder
        self.visual = PixelStatsEncoder()
        self.params = PostprocessParams.from_config(config.perception)

    def frame(self, frame: RGBDFrame) -> list[Detection]:
        segs = segment_frame(frame, self.config, seed=frame.index)
        if not segs:
            return []
        s = max(1, self.config.geometric.pixel_stride)
        depth = np.asarray(frame.depth, dtype=np.float64)
        masks = upsample(np.stack([g.mask for g in segs]), s, depth, self.config.geometric)
        boxes = boxes_from_masks(masks)
        # the masked and plain crops' features (postprocess.crops), from one pass over the image
        masked, plain = self.visual.encode_regions(
            frame.rgb, masks, boxes, self.params.crop_padding_px
        )
        visual = fuse_visual(masked, plain, self.params.masked_crop_weight)
        labels = [g.label for g in segs]
        names = list(dict.fromkeys(labels))
        text = dict(zip(names, self.text_encoder.encode_text(names), strict=True))
        return [
            Detection(
                mask=masks[k],
                box=boxes[k],
                label=labels[k],
                score=1.0,
                visual_feature=visual[k],
                text_feature=text[labels[k]],
                meta={"source": "geometric"},
            )
            for k in range(len(segs))
        ]


__all__ = [
    "GeometricSegmenter",
    "Segment",
    "cluster_rest",
    "extract_plane_segments",
    "segment_frame",
]
