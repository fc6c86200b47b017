"""Obsolete-voxel removal (method step 11): stored voxels the new views see through.

Every stored voxel is projected into each relocalised view. Where the view observes a surface
*farther* than the voxel's own depth, the voxel is no longer there. Each voxel is compared with
its own depth (the release compared the pixel's front-most voxel, so everything behind it was
deleted too). A voxel behind a nearer observed surface (dz < 0) is hidden, not evidence of
absence, and is kept. Only pixels with valid depth outside the robot and held-object masks take
part; the nearest surface in a small pixel window is used (ours: a voxel on a silhouette projects
onto the background by a pixel of pose error). Pure numpy; one vectorised pass per view.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.camera import backproject, project, project_to_pixels, sample_views
from dovsg.geometry.transforms import invert
from dovsg.geometry.voxels import VoxelSet, point_keys
from dovsg.mapping.lifting import depth_edges
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import RGBDFrame


@dataclass(frozen=True)
class RemovalThresholds:
    """The method's deletion rule, from ``config.change`` and ``config.scan``."""

    delta_z_m: float
    delta_z_colour_m: float
    delta_colour: float
    depth_min_m: float
    depth_max_m: float
    edge_jump_m: float
    edge_margin_px: int
    voxel_size_m: float
    keep_radius_vox: int
    window_px: int
    keep_footprints: float
    keep_radius_max_vox: int
    disparity_noise_px: float = 0.0
    stereo_baseline_m: float = 0.0

    def depth_noise_m(self, z: NDArray[np.float64], fx: float) -> NDArray[np.float64]:
        """Stereo depth noise at depth ``z`` (disparity noise x z^2 / (f b)); 0 when off."""
        if self.disparity_noise_px <= 0 or self.stereo_baseline_m <= 0:
            return np.zeros_like(z)
        return self.disparity_noise_px * z * z / (fx * self.stereo_baseline_m)

    @classmethod
    def of(cls, cfg: Config) -> RemovalThresholds:
        c = cfg.change
        return cls(
            c.delta_z_m,
            c.delta_z_colour_m,
            c.delta_colour,
            cfg.scan.depth_min_m,
            max(cfg.scan.depth_max_m, c.removal_depth_max_m),
            c.removal_edge_jump_m,
            c.removal_edge_margin_px,
            cfg.voxel.size_m,
            c.removal_keep_radius_vox,
            c.removal_window_px,
            c.removal_keep_footprints,
            c.removal_keep_radius_max_vox,
            c.removal_disparity_noise_px,
            c.removal_stereo_baseline_m,
        )


def _box_corners(lo: NDArray[np.float64], hi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(..., 8, 3) corners of boxes [lo, hi] (..., 3)."""
    bits = ((np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1).astype(bool)
    return np.where(bits, hi[..., None, :], lo[..., None, :])


def _camera_depth_range(
    lo: NDArray[np.float64], hi: NDArray[np.float64], view: RGBDFrame
) -> tuple[float, float]:
    """Lowest and highest camera depth of the box [lo, hi], padded far beyond rounding."""
    assert view.pose is not None
    w2c = invert(np.asarray(view.pose, dtype=np.float64))
    z = _box_corners(lo, hi) @ w2c[2, :3] + w2c[2, 3]
    return float(z.min()) - 1e-6, float(z.max()) + 1e-6


def _pixel_window(
    lo: NDArray[np.float64], hi: NDArray[np.float64], view: RGBDFrame
) -> tuple[slice, slice] | None:
    """(rows, columns) holding every pixel whose back-projected point can lie in the box
    [lo, hi] (its corners' image bounds plus a pixel); None when the box reaches behind
    the camera (its image is unbounded) or the window is the whole image."""
    assert view.pose is not None
    intr = view.intrinsics
    w2c = invert(np.asarray(view.pose, dtype=np.float64))
    cam = _box_corners(lo, hi) @ w2c[:3, :3].T + w2c[:3, 3]
    if not cam[:, 2].min() > 1e-3:
        return None
    u = intr.fx * cam[:, 0] / cam[:, 2] + intr.cx
    v = intr.fy * cam[:, 1] / cam[:, 2] + intr.cy
    u0, u1 = int(max(0, np.floor(u.min()) - 1)), int(min(intr.width, np.ceil(u.max()) + 2))
    v0, v1 = int(max(0, np.floor(v.min()) - 1)), int(min(intr.height, np.ceil(v.max()) + 2))
    if u0 >= u1 or v0 >= v1:
        return slice(0, 0), slice(0, 0)
    if (u0, v0, u1, v1) == (0, 0, intr.width, intr.height):
        return None
    return slice(v0, v1), slice(u0, u1)


def obsolete_in_view(
    centres: NDArray[np.float64],
    colours: NDArray[np.float32],
    view: RGBDFrame,
    th: RemovalThresholds,
) -> NDArray[np.bool_]:
    """(N,) bool: voxels (world centres, RGB in [0, 1]) that the posed ``view`` sees through."""
    if view.pose is None:
        raise ValueError(f"view {view.frame_id} has no pose: relocalise it first")
    n = centres.shape[0]
    out = np.zeros(n, dtype=bool)
    if n == 0:
        return out
    intr = view.intrinsics
    idx, u, v, z = project_to_pixels(centres, intr, view.pose)
    if idx.size == 0:
        return out
    depth = np.asarray(view.depth, dtype=np.float32)
    with np.errstate(invalid="ignore"):
        usable = np.isfinite(depth) & (depth >= th.depth_min_m) & (depth <= th.depth_max_m)
    usable &= ~view.excluded_mask
    if th.edge_margin_px > 0:
        usable &= ~depth_edges(depth, th.edge_jump_m, th.edge_margin_px)
    ok = usable[v, u]
    idx, u, v, z = idx[ok], u[ok], v[ok], z[ok]
    nearest: NDArray[np.float32] = depth
    if th.window_px > 0:
        # ours: the nearest valid surface in a small window must lie behind the voxel, so a
        # silhouette voxel a pixel off (pose error) is not seen through the object's edge
        k = 2 * th.window_px + 1
        nearest = np.asarray(
            cv2.erode(np.where(usable, depth, np.inf).astype(np.float32), np.ones((k, k))),
            dtype=np.float32,
        )
    dz = nearest[v, u].astype(np.float64) - z
    # ours: a stereo camera's depth noise grows with z^2 (1.8 cm at 2 m, 3.9 cm at 3 m for a
    # D455 at 320x240): the fixed gaps are the method's at close range, noise sets them beyond
    noise = th.depth_noise_m(z, float(intr.fx))
    gone = dz > np.maximum(th.delta_z_m, noise)
    # the colour test only decides the smaller gaps: compare colours there alone (few voxels)
    by_colour = np.flatnonzero(~gone & (dz > np.maximum(th.delta_z_colour_m, noise)))
    if by_colour.size:
        observed = view.rgb[v[by_colour], u[by_colour]].astype(np.float32) / np.float32(255.0)
        cdist = np.linalg.norm(observed - colours[idx[by_colour]], axis=1)
        gone[by_colour] = cdist > th.delta_colour
    cand = idx[gone]
    if cand.size and th.keep_radius_vox >= 0:
        # ours: a voxel centre floats up to half a voxel off its surface, so at grazing angles
        # the ray through it meets the surface centimetres behind (h / sin(angle)); a voxel the
        # view still observes a point at (within keep_radius voxels) is not seen through
        # the observed points are one pixel footprint (z / f) apart, more on slanted surfaces:
        # the radius grows with depth (keep_footprints pixels), at least keep_radius_vox
        footprint = z[gone] / min(intr.fx, intr.fy)
        radius = np.clip(
            np.ceil(th.keep_footprints * footprint / th.voxel_size_m),
            th.keep_radius_vox,
            max(th.keep_radius_vox, th.keep_radius_max_vox),
        ).astype(np.int64)
        # only points within the largest radius of some candidate can keep it: voxelising
        # the rest of the image (most of it, for a few candidates) changed nothing
        reach = (float(radius.max()) + 1.0) * th.voxel_size_m
        lo, hi = centres[cand].min(axis=0) - reach, centres[cand].max(axis=0) + reach
        window = _pixel_window(lo, hi, view)
        near_box = usable
        if window is not None:  # the pixels whose rays can meet that box
            near_box = np.zeros_like(usable)
            near_box[window] = usable[window]
        # and whose depth lies in the box's range of camera depth (the corners bound it: depth
        # is linear in the point), so only the pixels that may fall in the box are lifted
        z_lo, z_hi = _camera_depth_range(lo, hi, view)
        near_box &= (depth >= z_lo) & (depth <= z_hi)
        pts, _ = backproject(depth, intr, mask=near_box, pose=view.pose)
        pts = pts[np.all((pts >= lo) & (pts <= hi), axis=1)]
        seen = VoxelSet.from_points(pts, size=th.voxel_size_m)
        keep = np.zeros(cand.size, dtype=bool)
        cand_keys = point_keys(centres[cand], th.voxel_size_m)
        for r in np.unique(radius):
            sel = radius == r
            probe = VoxelSet.from_keys(cand_keys[sel], size=seen.size)
            near = probe.has_neighbour(seen, int(r))
            keep[sel] = near[probe.lookup(cand_keys[sel])]
        cand = cand[~keep]
    out[cand] = True
    return out


@dataclass
class RemovalOutcome:
    """What removal did. ``objects`` is a new map (the input map is not modified)."""

    objects: ObjectMap
    voxels_removed: dict[str, int] = field(default_factory=dict)
    voxels_before: dict[str, int] = field(default_factory=dict)
    deleted: dict[str, MapObject] = field(default_factory=dict)

    @property
    def touched(self) -> set[str]:
        """Ids of objects that lost voxels (deleted ones included)."""
        return {oid for oid, k in self.voxels_removed.items() if k > 0}


CULL_CHUNK = 512
"""Voxels per box of the view cull (consecutive rows; keys sort by x, so a box is a slab)."""

CULL_MARGIN_PX = 1.0
"""Pixels beyond the image a box must lie to be skipped: far more than any rounding."""


def _chunk_boxes(
    centres: NDArray[np.float64], chunk: int = CULL_CHUNK
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Row starts and the lowest / highest centre of each run of ``chunk`` rows."""
    starts = np.arange(0, centres.shape[0], chunk, dtype=np.int64)
    lo = np.minimum.reduceat(centres, starts, axis=0)
    hi = np.maximum.reduceat(centres, starts, axis=0)
    return starts, lo, hi


def boxes_in_view(
    lo: NDArray[np.float64], hi: NDArray[np.float64], view: RGBDFrame, th: RemovalThresholds
) -> NDArray[np.bool_]:
    """(M,) bool: axis-aligned boxes [lo, hi] (M, 3) that may hold a voxel ``view`` sees
    through. False only when the whole box lies behind the camera, beyond
    ``depth_max_m`` or more than :data:`CULL_MARGIN_PX` past one image edge: a linear test
    on the box's 8 corners, exact for every point inside, so no voxel of a False box passes
    :func:`obsolete_in_view`'s ``inside`` (or, beyond the depth range, its depth gap)."""
    if view.pose is None:
        raise ValueError(f"view {view.frame_id} has no pose: relocalise it first")
    intr = view.intrinsics
    pad = 1e-6  # metres: the corners round differently from the voxels they bound
    corners = _box_corners(lo - pad, hi + pad)
    w2c = invert(np.asarray(view.pose, dtype=np.float64))
    cam = corners @ w2c[:3, :3].T + w2c[:3, 3]
    x, y, z = cam[..., 0], cam[..., 1], cam[..., 2]
    tol, m = 1e-6, CULL_MARGIN_PX
    # u < -0.5 - m  <=>  fx x + (cx + 0.5 + m) z < 0 for z > 0 (points at z <= 0 are out)
    out = (
        (z.max(axis=1) >= -tol)
        & ((intr.fx * x + (intr.cx + 0.5 + m) * z).max(axis=1) >= -tol)
        & ((intr.fx * x + (intr.cx - intr.width + 0.5 - m) * z).min(axis=1) <= tol)
        & ((intr.fy * y + (intr.cy + 0.5 + m) * z).max(axis=1) >= -tol)
        & ((intr.fy * y + (intr.cy - intr.height + 0.5 - m) * z).min(axis=1) <= tol)
    )
    if min(th.delta_z_m, th.delta_z_colour_m) >= 0:
        # a usable pixel is nearer than depth_max_m, so a voxel beyond it has dz < 0
        out &= z.min(axis=1) <= th.depth_max_m + 1e-3
    return np.asarray(out, dtype=bool)


def obsolete_mask(
    objects: ObjectMap, views: Sequence[RGBDFrame], th: RemovalThresholds
) -> tuple[list[str], NDArray[np.int64], NDArray[np.bool_]]:
    """All stored voxels at once: (object ids, owner row per voxel, obsolete per voxel).

    Each view tests only the voxels of the boxes :func:`boxes_in_view` keeps (ours: most
    of the map lies outside a stop's views; the result is the same as testing them all)."""
    objs = [o for o in objects if len(o.voxels)]
    ids = [o.id for o in objs]
    if not objs:
        return ids, np.zeros(0, np.int64), np.zeros(0, bool)
    centres = np.concatenate([o.voxels.centres() for o in objs])
    colours = np.concatenate([o.voxels.colours for o in objs]).astype(np.float32)
    owner = np.repeat(np.arange(len(objs)), [len(o.voxels) for o in objs])
    gone = np.zeros(centres.shape[0], dtype=bool)
    starts, lo, hi = _chunk_boxes(centres)
    sizes = np.diff(np.append(starts, centres.shape[0]))
    for view in views:
        live = boxes_in_view(lo, hi, view, th)
        if live.all():
            gone |= obsolete_in_view(centres, colours, view, th)
        elif live.any():
            rows = np.flatnonzero(np.repeat(live, sizes))
            gone[rows] |= obsolete_in_view(centres[rows], colours[rows], view, th)
    return ids, owner, gone


def seen_empty_before(
    centres: NDArray[np.float64],
    colours: NDArray[np.float32],
    keyframes: Sequence[RGBDFrame],
    th: RemovalThresholds,
) -> NDArray[np.bool_]:
    """(N,) bool: points that some earlier view saw through (the space was empty then).

    The same test as removal, run backwards: a new object whose voxels the stored keyframes
    saw through appeared; one the keyframes never saw (occluded, out of view) was only found.
    """
    out = np.zeros(centres.shape[0], dtype=bool)
    for kf in keyframes:
        if kf.pose is None or not project(centres, kf.intrinsics, kf.pose)[2].any():
            continue
        out |= obsolete_in_view(centres, colours, kf, th)
    return out


def other_surface_votes(
    centres: NDArray[np.float64],
    colours: NDArray[np.float32],
    views: Sequence[RGBDFrame],
    th: RemovalThresholds,
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """Per point: how many posed views measured a surface at its depth (within the removal's
    gap, noise included), and how many of those saw that surface in another colour (ours;
    see :func:`other_surface_before`)."""
    at = np.zeros(centres.shape[0], dtype=np.int32)
    differs = np.zeros(centres.shape[0], dtype=np.int32)
    for kf, idx, u, v, z, depth in sample_views(centres, views):
        intr = kf.intrinsics
        with np.errstate(invalid="ignore"):
            usable = np.isfinite(depth) & (depth >= th.depth_min_m) & (depth <= th.depth_max_m)
        usable &= ~kf.excluded_mask[v, u]
        gap = np.maximum(th.delta_z_m, th.depth_noise_m(z, float(intr.fx)))
        k = np.flatnonzero(usable & (np.abs(depth - z) <= gap))
        if k.size == 0:
            continue
        observed = kf.rgb[v[k], u[k]].astype(np.float32) / np.float32(255.0)
        at[idx[k]] += 1
        differs[idx[k]] += np.linalg.norm(observed - colours[idx[k]], axis=1) > th.delta_colour
    return at, differs


def other_surface_before(
    centres: NDArray[np.float64],
    colours: NDArray[np.float32],
    keyframes: Sequence[RGBDFrame],
    th: RemovalThresholds,
) -> NDArray[np.bool_]:
    """(N,) bool: points where most earlier views that measured a surface at their depth
    (within the removal's gap, noise included) saw it in another colour (ours).

    A thin object laid on a surface (keys, a remote, a notebook: 1-3 cm) lies within the
    removal's depth gap of that surface, so no stored view sees *through* it: the views saw
    the surface below, in the surface's colour (keys on a drawer's bottom: 75 % of their
    voxels, 0 % seen through). An object that was there all along, unmapped, was seen in its
    own colour; a textured one differs from its mean colour in some views, hence the majority.
    """
    at, differs = other_surface_votes(centres, colours, keyframes, th)
    return 2 * differs > at


def remove_obsolete(objects: ObjectMap, views: Sequence[RGBDFrame], cfg: Config) -> RemovalOutcome:
    """Drop the voxels the views see through; delete objects losing more than
    ``change.object_removed_fraction`` of their voxels (kept aside in ``deleted``)."""
    th = RemovalThresholds.of(cfg)
    ids, owner, gone = obsolete_mask(objects, views, th)
    n_before = np.bincount(owner, minlength=len(ids))
    n_gone = np.bincount(owner, weights=gone, minlength=len(ids)).astype(np.int64)
    out = ObjectMap(next_index=objects.next_index)
    result = RemovalOutcome(out)
    starts = np.concatenate(([0], np.cumsum(n_before)))
    by_id = {oid: k for k, oid in enumerate(ids)}
    for obj in objects:
        k = by_id.get(obj.id)
        if k is None:  # an empty object: nothing to see through
            out.add(obj)
            continue
        result.voxels_before[obj.id] = int(n_before[k])
        result.voxels_removed[obj.id] = int(n_gone[k])
        if n_gone[k] == 0:
            out.add(obj)
            continue
        if n_gone[k] > cfg.change.object_removed_fraction * n_before[k]:
            result.deleted[obj.id] = obj
            continue
        keep = ~gone[starts[k] : starts[k + 1]]
        out.add(
            MapObject(
                obj.id,
                obj.label,
                obj.voxels.select(keep),
                obj.visual_feature,
                obj.text_feature,
                obj.n_detections,
                dict(obj.label_votes),
                obj.is_part,
                dict(obj.meta),
            )
        )
    return result


__all__ = [
    "RemovalOutcome",
    "RemovalThresholds",
    "boxes_in_view",
    "obsolete_in_view",
    "obsolete_mask",
    "other_surface_before",
    "other_surface_votes",
    "remove_obsolete",
    "seen_empty_before",
]
