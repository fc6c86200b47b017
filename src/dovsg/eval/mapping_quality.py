"""Quality of an object map against a simulated scan's ground truth (issue 6, item 10).

Ground truth: every instance (furniture, parts and small objects; never floor or walls) with
>= ``min_voxels`` voxels visible in the scan's ground-truth masks in >= ``min_frames``
frames. An instance's voxels are the union over frames of its exact mask lifted with the
scan's own depth and the mapper's depth range, so the map and the truth see the same space.

Map objects and instances are matched one-to-one (Hungarian, maximising voxel IoU) and a
pair counts at IoU >= 0.5. precision = matches / map objects, recall = matches /
instances, over-segmentation = share of instances overlapped >= 25 % (of the instance's
voxels) by two or more map objects, label accuracy = share of matches whose map label is in
the instance class's synonym set.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.lifting import mask_voxels
from dovsg.mapping.mapper import lift_depth_max
from dovsg.mapping.objects import ObjectMap
from dovsg.perception.synonyms import synonym_set
from dovsg.types import RGBDFrame


@dataclass
class GroundTruthInstance:
    instance: int
    label: str
    voxels: VoxelSet
    frames_visible: int


@dataclass
class MappingScores:
    precision: float
    recall: float
    oversegmentation: float
    label_accuracy: float
    n_objects: int
    n_instances: int
    n_matched: int
    matches: list[tuple[str, int, float]]

    def as_dict(self) -> dict[str, Any]:
        return {
            "precision": self.precision,
            "recall": self.recall,
            "oversegmentation": self.oversegmentation,
            "label_accuracy": self.label_accuracy,
            "n_objects": self.n_objects,
            "n_instances": self.n_instances,
            "n_matched": self.n_matched,
        }


def ground_truth_instances(
    views: Iterable[tuple[RGBDFrame, NDArray[np.integer[Any]]]],
    instances: Mapping[int, Mapping[str, Any]],
    cfg: Config,
    min_voxels: int = 10,
    min_frames: int = 3,
) -> list[GroundTruthInstance]:
    """Instances visible enough in ``views`` (frame, instance mask), with their voxels."""
    skip = set(cfg.classes.floor_like)
    acc: dict[int, list[VoxelSet]] = {}
    seen: dict[int, int] = {}
    s = cfg.scan
    depth_max = lift_depth_max(cfg)  # the range the mapper lifts
    for frame, inst in views:
        ids = np.unique(inst)
        for iid in ids.tolist():
            rec = instances.get(int(iid))
            if rec is None or rec.get("label") in skip or rec.get("category") == "structure":
                continue
            vox = mask_voxels(frame, inst == iid, cfg.voxel.size_m, s.depth_min_m, depth_max)
            if len(vox) >= min_voxels:
                seen[iid] = seen.get(iid, 0) + 1
            if len(vox):
                acc.setdefault(iid, []).append(vox)
    out = []
    for iid, parts in sorted(acc.items()):
        if seen.get(iid, 0) < min_frames:
            continue
        union = parts[0]
        for p in parts[1:]:
            union = union.union(p)
        out.append(GroundTruthInstance(iid, str(instances[iid]["label"]), union, seen[iid]))
    return out


def intersections(objects: Sequence[VoxelSet], truth: Sequence[VoxelSet]) -> NDArray[np.int64]:
    """(n_obj, n_gt) shared voxel counts, through one sorted key table of the truth."""
    out = np.zeros((len(objects), len(truth)), dtype=np.int64)
    if not objects or not truth:
        return out
    keys = np.concatenate([t.keys for t in truth])
    owner = np.concatenate([np.full(len(t), j) for j, t in enumerate(truth)])
    order = np.argsort(keys, kind="stable")
    keys, owner = keys[order], owner[order]
    # truth sets may share a voxel (views disagree at borders): count each pair once per key
    for i, o in enumerate(objects):
        lo = np.searchsorted(keys, o.keys, side="left")
        hi = np.searchsorted(keys, o.keys, side="right")
        hit = hi > lo
        if not hit.any():
            continue
        counts = hi[hit] - lo[hit]
        idx = np.repeat(lo[hit], counts) + (
            np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        )
        out[i] += np.bincount(owner[idx], minlength=len(truth))
    return out


def score_map(
    omap: ObjectMap,
    truth: Sequence[GroundTruthInstance],
    iou_threshold: float = 0.5,
    overlap_share: float = 0.25,
) -> MappingScores:
    objs = list(omap)
    inter = intersections([o.voxels for o in objs], [t.voxels for t in truth]).astype(float)
    size_o = np.array([len(o.voxels) for o in objs], dtype=float)
    size_t = np.array([len(t.voxels) for t in truth], dtype=float)
    union = size_o[:, None] + size_t[None, :] - inter
    iou = np.where(union > 0, inter / np.maximum(union, 1), 0.0)
    matches: list[tuple[str, int, float]] = []
    correct = 0
    if iou.size:
        rows, cols = linear_sum_assignment(-iou)
        for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
            if iou[r, c] >= iou_threshold:
                matches.append((objs[r].id, truth[c].instance, float(iou[r, c])))
                correct += objs[r].label in synonym_set(truth[c].label)
    over = 0
    if size_t.size and size_o.size:
        share = inter / np.maximum(size_t[None, :], 1)
        over = int(((share >= overlap_share).sum(axis=0) >= 2).sum())
    n_m = len(matches)
    return MappingScores(
        precision=n_m / len(objs) if objs else 0.0,
        recall=n_m / len(truth) if truth else 0.0,
        oversegmentation=over / len(truth) if truth else 0.0,
        label_accuracy=correct / n_m if n_m else 0.0,
        n_objects=len(objs),
        n_instances=len(truth),
        n_matched=n_m,
        matches=matches,
    )


__all__ = [
    "GroundTruthInstance",
    "MappingScores",
    "ground_truth_instances",
    "intersections",
    "score_map",
]
