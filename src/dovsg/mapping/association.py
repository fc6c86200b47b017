"""Association of a frame's detections with map objects (step 7 of the method).

For detection i and map object j whose 3-D boxes intersect:

- ``s_geo`` = share of the detection's voxels with a voxel of the object within one voxel
  (Chebyshev, the 27-neighbourhood): a sorted-key lookup in the voxel hash, O(n log m) per
  pair and no tree to build. Detections above ``mapping.assoc_geo_sample`` voxels are scored
  on an even sample of that many (ours: the share's error stays ~1 %, the cost stops growing
  with the view);
- ``s_vis``, ``s_text`` = (cos + 1) / 2 of the unit features (the paper's normalisation);
- ``s = w_g s_geo + w_v s_vis + w_t s_text`` (0.5 / 0.4 / 0.1).

A feature missing on either side drops its term and the remaining weights are renormalised
(ours: a back end without text features must not be punished by a constant 0). A part
(handle, knob, ...) is never associated with a non-part or vice versa (ours: a handle lies
entirely against its cabinet, so s_geo = 1 would otherwise glue it to the cabinet).

Label gate (ours, ``mapping.min_text_similarity`` = 0.7, 0 restores the paper's rule): a pair
whose s_text is under the gate is not a candidate. A flat or small object lying on furniture
(keys on a nightstand) has every voxel within one voxel of the furniture, so s_geo = 1 and
s >= 0.75 for any visual score above 0.5: without the gate it is swallowed. With MiniLM,
unrelated labels score 0.55-0.68 and 85 % of the synonym pairs >= 0.7. On the simulated kitchen
and bedroom the gate raised recall from 0.89 / 0.72 to 0.94 / 0.88 at about equal precision
(over-segmentation rose from 0.06 / 0.03 to 0.08 / 0.19: those objects now exist, but their
support still holds some of their voxels).

Small beside large (ours, ``mapping.small_beside_large_ratio`` = 0.2 and
``small_beside_large_min_text`` = 0.8): when one side has fewer voxels than a fifth of the
other's, the gate rises to 0.8. A spoon on a table is adjacent to the table everywhere, and
MiniLM scores thing-on-furniture label pairs up to 0.76 (spoon / dining table 0.72, mug /
coffee table 0.76), so the plain gate let a memory update merge a mapped spoon into the
table, whose label then drifted to "spoon". Partial views of furniture keep joining it under
their usual names (table / dining table 0.84).

Each detection joins its best-scoring object if s > delta_sim (0.75), else it starts a new
object (greedy, many detections may join one object, as in the release).

:func:`bruteforce_geometric` is the baseline the benchmark compares against: a k-d tree per
map object, built for every query and asked for every object, as the release does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from dovsg.config import MappingConfig
from dovsg.geometry.voxels import VoxelError, VoxelSet, column_offsets
from dovsg.mapping.lifting import LiftedDetection
from dovsg.mapping.objects import MapObject

METHODS = ("hash", "kdtree")


@dataclass
class ObjectTable:
    """Stacked extents and features of the map objects, in a fixed order."""

    objects: list[MapObject]
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    @classmethod
    def build(
        cls,
        objects: Sequence[MapObject],
        extents: Sequence[tuple[NDArray[np.float64], NDArray[np.float64]]],
    ) -> ObjectTable:
        objs = list(objects)
        if not objs:
            return cls([], np.zeros((0, 3)), np.zeros((0, 3)))
        return cls(
            objs,
            np.array([e[0] for e in extents], dtype=np.float64),
            np.array([e[1] for e in extents], dtype=np.float64),
        )

    def __len__(self) -> int:
        return len(self.objects)


def feature_similarity(
    a: NDArray[np.float32] | None, b: NDArray[np.float32] | None
) -> float | None:
    """(cos + 1) / 2 of two unit vectors; None when either is missing or shapes differ."""
    if a is None or b is None or a.shape != b.shape:
        return None
    return float((np.dot(a, b) + 1.0) / 2.0)


def labels_compatible(text: float | None, n_a: int, n_b: int, cfg: MappingConfig) -> bool:
    """Whether two label features (their (cos + 1) / 2, None when missing) may associate or
    merge: the plain gate, raised for a pair where one side is far smaller than the other."""
    if text is None:
        return True
    need = cfg.min_text_similarity
    if min(n_a, n_b) < cfg.small_beside_large_ratio * max(n_a, n_b):
        need = max(need, cfg.small_beside_large_min_text)
    return text >= need


def combine(geo: float, vis: float | None, text: float | None, cfg: MappingConfig) -> float:
    """The weighted score; missing terms drop out and the weights are renormalised."""
    total = cfg.w_geometric * geo
    weight = cfg.w_geometric
    if vis is not None:
        total += cfg.w_visual * vis
        weight += cfg.w_visual
    if text is not None:
        total += cfg.w_text * text
        weight += cfg.w_text
    return total / weight if weight > 0 else 0.0


def boxes_overlap(
    lo: NDArray[np.float64], hi: NDArray[np.float64], table: ObjectTable, margin: float
) -> NDArray[np.int64]:
    """Indices of the table's objects whose box intersects [lo - margin, hi + margin]."""
    if not len(table):
        return np.zeros(0, dtype=np.int64)
    hit = np.all((table.lo <= hi + margin) & (table.hi >= lo - margin), axis=1)
    return np.flatnonzero(hit)


def any_neighbour(
    keys: NDArray[np.int64], target: NDArray[np.int64], radius: int
) -> NDArray[np.bool_]:
    """(len(keys),) bool: a key of ``target`` (sorted, unique) within ``radius`` voxels
    (Chebyshev) of each key. Voxels differing only in k have consecutive keys, so each of the
    (2r+1)^2 neighbour columns is one key range, tested with one sorted search."""
    hit = np.zeros(keys.shape[0], dtype=bool)
    if not target.size or not keys.size:
        return hit
    last = target.shape[0] - 1
    for delta in column_offsets(radius).tolist():
        q = keys + delta
        at = np.minimum(np.searchsorted(target, q - radius), last)
        found = target[at]
        hit |= (found >= q - radius) & (found <= q + radius)
    return hit


def hash_geometric(
    det: VoxelSet,
    obj: VoxelSet,
    radius: int,
    det_centres: NDArray[np.float64] | None = None,
    obj_box: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> float:
    """Share of ``det``'s voxels with a voxel of ``obj`` within ``radius`` voxels.

    With the detection's voxel centres and the object's box, only the voxels inside the box
    grown by ``radius`` voxels are looked up (the others cannot have a neighbour): a table-wide
    detection tested against a mug costs the voxels near the mug, not the whole table.
    """
    n = len(det)
    if not n:
        return 0.0
    if not np.isclose(det.size, obj.size, rtol=0, atol=1e-12):
        raise VoxelError(f"voxel sizes differ: {det.size} m vs {obj.size} m")
    if det_centres is None or obj_box is None:
        return float(any_neighbour(det.keys, obj.keys, radius).mean())
    grow = radius * det.size
    near = np.all((det_centres >= obj_box[0] - grow) & (det_centres <= obj_box[1] + grow), axis=1)
    if not near.any():
        return 0.0
    keys = det.keys if near.all() else det.keys[near]
    return float(any_neighbour(keys, obj.keys, radius).sum()) / n


def geometry_sample(det: VoxelSet, sample: int) -> VoxelSet:
    """An evenly strided ``sample`` of a detection's voxels (all of them when it has fewer).

    s_geo is a share, so a sample estimates it with standard deviation <= 0.5 / sqrt(sample)
    (1.1 % at 2048) at a cost that no longer grows with the detection (ours): a close view of
    a table holds 3 x 10^4 voxels, and the association threshold is not that sharp.
    """
    if sample <= 0 or len(det) <= sample:
        return det
    return det.select(np.linspace(0, len(det) - 1, sample).astype(np.int64))


def bruteforce_geometric(det: VoxelSet, obj: VoxelSet, radius: int) -> float:
    """The same score with a k-d tree over the object's voxel centres (the baseline)."""
    if not len(det) or not len(obj):
        return 0.0
    tree = cKDTree(obj.centres())
    # Chebyshev distance <= radius voxels is exactly the (2r+1)^3 neighbourhood
    d, _ = tree.query(det.centres(), k=1, p=np.inf, distance_upper_bound=(radius + 0.5) * det.size)
    return float(np.isfinite(d).mean())


def score_matrix(
    dets: Sequence[LiftedDetection], table: ObjectTable, cfg: MappingConfig, method: str = "hash"
) -> NDArray[np.float64]:
    """(n_det, n_obj) association scores; -inf where boxes do not intersect or kinds differ."""
    out = np.full((len(dets), len(table)), -np.inf)
    if method not in METHODS:
        raise ValueError(f"unknown association method {method!r}; known: {', '.join(METHODS)}")
    margin = cfg.nn_radius_voxels * (dets[0].voxels.size if dets else 0.0)
    for i, det in enumerate(dets):
        if method == "hash":
            cand = boxes_overlap(det.lo, det.hi, table, margin)
            probe = geometry_sample(det.voxels, cfg.assoc_geo_sample)
            centres = probe.centres() if len(cand) else None
        else:  # the baseline looks at every object
            cand = np.arange(len(table))
        for j in cand:
            obj = table.objects[j]
            if obj.is_part != det.is_part:
                continue
            text = feature_similarity(det.text_feature, obj.text_feature)
            if not labels_compatible(text, len(det.voxels), len(obj.voxels), cfg):
                continue  # gated before the geometry, in both methods
            if method == "hash":
                geo = hash_geometric(
                    probe,
                    obj.voxels,
                    cfg.nn_radius_voxels,
                    centres,
                    (table.lo[j], table.hi[j]),
                )
            else:
                geo = bruteforce_geometric(det.voxels, obj.voxels, cfg.nn_radius_voxels)
            vis = feature_similarity(det.visual_feature, obj.visual_feature)
            out[i, j] = combine(geo, vis, text, cfg)
    return out


def greedy_assign(scores: NDArray[np.float64], threshold: float) -> NDArray[np.int64]:
    """Best object per detection if its score exceeds ``threshold``, else -1."""
    if scores.shape[1] == 0:
        return np.full(scores.shape[0], -1, dtype=np.int64)
    best = scores.argmax(axis=1)
    ok = scores[np.arange(scores.shape[0]), best] > threshold
    return np.where(ok, best, -1).astype(np.int64)
