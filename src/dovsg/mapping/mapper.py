"""The incremental object mapper: ``integrate(frame, detections)`` per view, ``finalize()``.

Per frame: drop the robot's and the held object's pixels, lift every detection to denoised
voxels, score it against the map objects whose boxes it touches, and fuse it into its best
match or start a new object. Every ``max(20, N / 5)`` frames (N = the scan's frame count when
known) all objects are denoised. ``finalize`` merges similar objects, resolves voxel
ownership, denoises once more and filters by voxel and detection counts. A memory update
builds it with ``present_first=True``: the objects it starts from are stored ones, and the
final clean-ups weigh the update's own views above the stored ones (see
:mod:`dovsg.mapping.fusion`).

Bad input never raises: a frame without a pose or valid depth, an empty or wrong-size mask,
NaN/inf features or a non-finite score is skipped and counted in :attr:`Mapper.warnings`
(the first occurrence of each reason is logged).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.association import ObjectTable, greedy_assign, score_matrix
from dovsg.mapping.fusion import (
    denoise_object,
    filter_objects,
    fuse,
    merge_similar,
    new_object,
    resolve_ownership,
)
from dovsg.mapping.lifting import (
    LiftedDetection,
    denoise_voxels,
    depth_edges,
    mask_voxels,
    voxel_extent,
)
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.perception.base import Detection
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)


@dataclass
class FrameReport:
    detections: int = 0
    lifted: int = 0
    fused: int = 0
    created: int = 0
    skipped: Counter[str] = field(default_factory=Counter)


@dataclass
class FinalReport:
    merges: int
    voxels_reassigned: int
    removed: list[str]
    objects: int


def lift_depth_max(config: Config) -> float:
    """The farthest depth the mapper lifts: ``mapping.lift_depth_max_m`` or the scan's cap,
    whichever is larger (a memory update raises the scan's to ``change.lift_depth_max_m``)."""
    return max(config.scan.depth_max_m, config.mapping.lift_depth_max_m)


def _feature_ok(f: NDArray[np.float32] | None) -> bool:
    return f is None or (f.ndim == 1 and f.size > 0 and bool(np.all(np.isfinite(f))))


class Mapper:
    """Builds (or extends) an :class:`ObjectMap` from posed frames and their detections."""

    def __init__(
        self,
        config: Config,
        object_map: ObjectMap | None = None,
        expected_frames: int | None = None,
        present_first: bool = False,
    ) -> None:
        self.config = config
        self.cfg = config.mapping
        self.map = object_map if object_map is not None else ObjectMap()
        m = self.cfg
        n = expected_frames or 0
        self.denoise_every = max(m.denoise_every_min, int(n * m.denoise_every_fraction))
        self.frames = 0
        self.warnings: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()
        self._extents: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._dirty: set[str] = set(self.map.ids())
        self._parts = set(config.classes.parts)
        self._floor_like = set(config.classes.floor_like)
        # the stored voxel counts of the objects an update starts from (None: a scan)
        self._stored: dict[str, VoxelSet] | None = (
            {o.id: o.voxels for o in self.map} if present_first else None
        )

    # ---- bookkeeping ------------------------------------------------------------------
    def _warn(self, reason: str, report: FrameReport, detail: str, detections: int = 1) -> None:
        """Count one skipped input (a frame skips all its ``detections``)."""
        if not self.warnings[reason]:
            log.warning("skipped (%s): %s; further cases are only counted", reason, detail)
        self.warnings[reason] += 1
        report.skipped[reason] += detections

    def _extent(self, obj: MapObject) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ext = self._extents.get(obj.id)
        if ext is None:
            ext = voxel_extent(obj.voxels)
            self._extents[obj.id] = ext
        return ext

    def _table(self) -> ObjectTable:
        objs = [o for o in self.map if len(o.voxels)]
        return ObjectTable.build(objs, [self._extent(o) for o in objs])

    # ---- per frame --------------------------------------------------------------------
    def lift(
        self, frame: RGBDFrame, detections: Sequence[Detection]
    ) -> tuple[list[LiftedDetection], FrameReport]:
        """Validate and lift a frame's detections (no map change)."""
        report = FrameReport(detections=len(detections))
        if frame.pose is None or not np.all(np.isfinite(frame.pose)):
            self._warn("frame without pose", report, f"frame {frame.frame_id}", len(detections))
            return [], report
        scan = self.config.scan
        depth_max = lift_depth_max(self.config)
        depth = frame.depth
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(depth) & (depth >= scan.depth_min_m) & (depth <= depth_max)
        if not valid.any():
            self._warn(
                "frame without valid depth", report, f"frame {frame.frame_id}", len(detections)
            )
            return [], report
        usable = valid & ~frame.excluded_mask
        if self.cfg.lift_edge_margin_px > 0:
            usable &= ~depth_edges(depth, self.cfg.lift_edge_jump_m, self.cfg.lift_edge_margin_px)
        shape = depth.shape
        size = self.config.voxel.size_m
        lifted: list[LiftedDetection] = []
        for det in detections:
            mask = np.asarray(det.mask)
            if mask.shape != shape:
                self._warn("mask of the wrong size", report, f"{mask.shape} vs image {shape}")
                continue
            mask = mask.astype(bool, copy=False)
            if not mask.any():
                self._warn("empty mask", report, f"frame {frame.frame_id}, label {det.label!r}")
                continue
            if not (_feature_ok(det.visual_feature) and _feature_ok(det.text_feature)):
                self._warn("non-finite feature", report, f"label {det.label!r}")
                continue
            if not np.isfinite(det.score):
                self._warn("non-finite score", report, f"label {det.label!r}")
                continue
            if det.label in self._floor_like:
                report.skipped["floor-like label"] += 1
                continue
            lifted_px = mask & usable
            ppv = self.cfg.lift_pixels_per_voxel
            if np.count_nonzero(lifted_px) > self.cfg.lift_large_mask_fraction * mask.size:
                ppv = self.cfg.lift_pixels_per_voxel_large
            vox = mask_voxels(
                frame,
                lifted_px,
                size,
                scan.depth_min_m,
                depth_max,
                ppv,
                one_per_view=True,
            )
            if len(vox) < self.cfg.min_voxels:
                report.skipped["under min voxels"] += 1
                continue
            vox = denoise_voxels(vox, self.cfg)
            if len(vox) < self.cfg.min_voxels:
                report.skipped["under min voxels after denoising"] += 1
                continue
            # one observation per voxel and view (mask_voxels' one_per_view): counts become
            # "views that saw it in this object", the evidence ownership is decided by
            # (pixels per voxel vary with range)
            lifted.append(
                LiftedDetection.of(
                    vox,
                    det.label,
                    float(det.score),
                    det.visual_feature,
                    det.text_feature,
                    is_part=det.label in self._parts,
                )
            )
        report.lifted = len(lifted)
        self.skipped.update(report.skipped)
        return lifted, report

    def integrate_lifted(self, lifted: Sequence[LiftedDetection], report: FrameReport) -> None:
        """Associate and fuse already-lifted detections (all scored against the map as it was)."""
        table = self._table()
        scores = score_matrix(lifted, table, self.cfg, self.cfg.association)
        match = greedy_assign(scores, self.cfg.sim_threshold)
        for det, j in zip(lifted, match.tolist(), strict=True):
            if j >= 0:
                obj = table.objects[j]
                fuse(obj, det)
                # fusion only adds voxels: a known box grows to cover the detection's
                box = self._extents.get(obj.id)
                if box is not None:
                    self._extents[obj.id] = (np.minimum(box[0], det.lo), np.maximum(box[1], det.hi))
                self._dirty.add(obj.id)
                report.fused += 1
            else:
                obj = new_object(self.map.new_id(), det)
                self.map.add(obj)
                self._extents[obj.id] = (det.lo, det.hi)
                self._dirty.add(obj.id)
                report.created += 1

    def integrate(self, frame: RGBDFrame, detections: Sequence[Detection]) -> FrameReport:
        """Add one posed frame's detections to the map."""
        lifted, report = self.lift(frame, detections)
        if lifted:
            self.integrate_lifted(lifted, report)
        self.frames += 1
        if self.frames % self.denoise_every == 0:
            self.denoise()
        return report

    def denoise(self, everything: bool = False) -> None:
        """Denoise the objects changed since the last pass (all with ``everything``).

        Objects untouched since their last denoising are skipped (ours): they were already
        reduced to their largest cluster, so the periodic pass costs what changed, not the
        map size. Objects left under the voxel minimum are dropped.
        """
        for obj in self.map:
            if everything or obj.id in self._dirty:
                denoise_object(obj, self.cfg)
                self._extents.pop(obj.id, None)
        self._dirty.clear()
        filter_objects(self.map, self.cfg.min_voxels, 0)

    # ---- end of scan ------------------------------------------------------------------
    def finalize(self, min_detections: int | None = None) -> tuple[ObjectMap, FinalReport]:
        """Merge, resolve ownership, denoise and filter; returns the map and what happened.

        ``min_detections`` defaults to ``mapping.min_detections`` (3); memory updates pass
        ``mapping.min_detections_update`` (2).
        """
        need = self.cfg.min_detections if min_detections is None else min_detections
        # halo voxels (a mask bleeding onto its neighbour) go to the object that saw them most
        # before merging, so they cannot make a mug look like part of its table
        stored = self._stored
        moved = resolve_ownership(self.map, self.cfg.ownership_ties, stored)
        # a stored object that may have moved keeps its moved copy apart (furniture does not)
        movable = self.config.change.reid_unseen_max_extent_m
        merges = merge_similar(self.map, self.cfg, stored, movable)
        moved += resolve_ownership(self.map, self.cfg.ownership_ties, stored)
        self.denoise(everything=True)
        removed = filter_objects(self.map, self.cfg.min_voxels, need)
        self._extents.clear()
        for obj in self.map:
            obj.is_part = obj.label in self._parts
        if self.warnings:
            log.warning(
                "mapping skipped input: %s",
                ", ".join(f"{k} x{v}" for k, v in sorted(self.warnings.items())),
            )
        return self.map, FinalReport(merges, moved, removed, len(self.map))


def object_voxel_count(objects: ObjectMap) -> int:
    return int(sum(len(o.voxels) for o in objects))


__all__ = ["FinalReport", "FrameReport", "Mapper", "lift_depth_max", "object_voxel_count"]
