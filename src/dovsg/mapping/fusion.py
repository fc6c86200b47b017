"""Fusion of detections into objects and the whole-map clean-ups (step 8 of the method).

- :func:`fuse` adds a detection to an object: detection-count-weighted feature means
  (renormalised), voxel union (colour and observation counts), score-weighted label votes.
- :func:`denoise_object` keeps the largest adaptive-eps DBSCAN cluster of an object.
- :func:`merge_similar` merges object pairs whose similarity exceeds 0.80. It runs in passes
  until a pass merges nothing, so one failing pair never stops the loop (the release's loop
  stopped at the first pair below the threshold).
- :func:`resolve_ownership` gives every voxel claimed by several objects to the one that
  observed it in most views (then the one with most detections). Parts take part too (ours):
  the release let parts overlap their parent, but a handle's voxels must be the handle's for
  grasping and for the ground truth, and the evidence rule keeps them with the handle.
- :func:`filter_objects` drops objects under the voxel and detection minimums.

In a memory update (ours) the objects taken from the memory come with their stored voxel
counts (``stored``: id -> the voxels as loaded). The two clean-ups then weigh what the
current views observed above what the stored views did: ownership ranks claims by the views
of this update first, and box containment never joins a stored object with one made from the
current views. Without ``stored`` (the initial mapping) both behave exactly as before.
"""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import MappingConfig
from dovsg.geometry.voxels import VoxelError, VoxelSet, sorted_lookup
from dovsg.mapping.association import combine, feature_similarity, labels_compatible
from dovsg.mapping.lifting import LiftedDetection, denoise_voxels, voxel_extent
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.perception.base import normalise_rows


def _weighted_mean(
    a: NDArray[np.float32] | None, wa: float, b: NDArray[np.float32] | None, wb: float
) -> NDArray[np.float32] | None:
    if a is None or (b is not None and a.shape != b.shape):
        return b
    if b is None:
        return a
    return normalise_rows(a * wa + b * wb)


def top_label(votes: dict[str, float], fallback: str) -> str:
    """Arg-max of the votes; ties go to the alphabetically first name (deterministic)."""
    if not votes:
        return fallback
    return min(votes, key=lambda k: (-votes[k], k))


def new_object(oid: str, det: LiftedDetection) -> MapObject:
    return MapObject(
        id=oid,
        label=det.label,
        voxels=det.voxels,
        visual_feature=det.visual_feature,
        text_feature=det.text_feature,
        n_detections=1,
        label_votes={det.label: float(det.score)},
        is_part=det.is_part,
    )


def add_view(obj: VoxelSet, view: VoxelSet) -> VoxelSet:
    """``obj.union(view)`` for a view that is small next to the object, or mostly inside it.

    Only the shared voxels are re-averaged (float32, count-weighted) and the new ones are
    inserted into the sorted arrays: the cost is one sorted search of the view plus a copy
    of the object, with no float64 pass over the whole object (ours, for furniture that
    gains a 3 x 10^4-voxel view every frame).
    """
    if not np.isclose(obj.size, view.size, rtol=0, atol=1e-12):
        raise VoxelError(f"voxel sizes differ: {obj.size} m vs {view.size} m")
    if not len(obj):
        return view
    found, idx = sorted_lookup(obj.keys, view.keys)
    shared = idx[found]
    counts = obj.counts.copy()
    colours = obj.colours.copy()
    mine = obj.counts[shared].astype(np.float32)[:, None]
    theirs = view.counts[found].astype(np.float32)[:, None]
    colours[shared] = (colours[shared] * mine + view.colours[found] * theirs) / (mine + theirs)
    counts[shared] += view.counts[found]
    new = np.flatnonzero(~found)
    if not new.size:
        return VoxelSet(_frozen(obj.keys), _frozen(colours), _frozen(counts), obj.size)
    # the merged arrays: the new voxels go to their sorted places, the old ones fill the rest
    at = np.searchsorted(obj.keys, view.keys[new]) + np.arange(new.size)
    old = np.ones(len(obj) + new.size, dtype=bool)
    old[at] = False
    keys = np.empty(old.shape[0], dtype=np.int64)
    keys[at], keys[old] = view.keys[new], obj.keys
    merged_counts = np.empty(old.shape[0], dtype=np.int64)
    merged_counts[at], merged_counts[old] = view.counts[new], counts
    merged_colours = np.empty((old.shape[0], 3), dtype=np.float32)
    merged_colours[at], merged_colours[old] = view.colours[new], colours
    return VoxelSet(_frozen(keys), _frozen(merged_colours), _frozen(merged_counts), obj.size)


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


def fuse(obj: MapObject, det: LiftedDetection) -> None:
    """Fold one detection into ``obj`` (in place)."""
    n = obj.n_detections
    obj.visual_feature = _weighted_mean(obj.visual_feature, n, det.visual_feature, 1)
    obj.text_feature = _weighted_mean(obj.text_feature, n, det.text_feature, 1)
    obj.voxels = add_view(obj.voxels, det.voxels)
    obj.n_detections = n + 1
    obj.label_votes[det.label] = obj.label_votes.get(det.label, 0.0) + float(det.score)
    obj.label = top_label(obj.label_votes, obj.label)


def absorb(keep: MapObject, other: MapObject) -> None:
    """Merge ``other`` into ``keep`` (in place), weighting features by detection counts."""
    na, nb = keep.n_detections, other.n_detections
    keep.visual_feature = _weighted_mean(keep.visual_feature, na, other.visual_feature, nb)
    keep.text_feature = _weighted_mean(keep.text_feature, na, other.text_feature, nb)
    keep.voxels = keep.voxels.union(other.voxels)
    keep.n_detections = na + nb
    for k, v in other.label_votes.items():
        keep.label_votes[k] = keep.label_votes.get(k, 0.0) + v
    keep.label = top_label(keep.label_votes, keep.label)


def denoise_object(obj: MapObject, cfg: MappingConfig) -> None:
    obj.voxels = denoise_voxels(obj.voxels, cfg)


def box_containment(
    a: tuple[NDArray[np.float64], NDArray[np.float64]],
    b: tuple[NDArray[np.float64], NDArray[np.float64]],
) -> float:
    """Share of the smaller box's volume inside the other box."""
    inter = np.clip(np.minimum(a[1], b[1]) - np.maximum(a[0], b[0]), 0.0, None).prod()
    smaller = min(float(np.prod(a[1] - a[0])), float(np.prod(b[1] - b[0])))
    return float(inter) / smaller if smaller > 0 else 0.0


def pair_score(a: MapObject, b: MapObject, cfg: MappingConfig, containment: bool = True) -> float:
    """Object-object similarity: the association score with a symmetric overlap.

    With ``merge_containment`` > 0 (ours), a pair where the smaller object's box lies at least
    that much inside the other's counts as fully overlapping: two views of a bed from
    opposite sides share only an edge of voxels, yet one piece sits inside the whole's box.
    Containment only counts for labels that agree closely (``merge_containment_min_text``):
    objects on a shelf lie inside its box, and a looser gate lets the shelf swallow them.
    ``containment=False`` scores the voxel overlap alone.
    """
    if a.is_part != b.is_part or not len(a.voxels) or not len(b.voxels):
        return -np.inf
    vis = feature_similarity(a.visual_feature, b.visual_feature)
    text = feature_similarity(a.text_feature, b.text_feature)
    if not labels_compatible(text, len(a.voxels), len(b.voxels), cfg):
        return -np.inf  # a spoon beside the table it lies on stays a spoon
    r = cfg.nn_radius_voxels
    geo = max(
        float(a.voxels.has_neighbour(b.voxels, r).mean()),
        float(b.voxels.has_neighbour(a.voxels, r).mean()),
    )
    same_kind = text is None or text >= cfg.merge_containment_min_text
    if containment and cfg.merge_containment > 0 and geo < 1.0 and same_kind:
        inside = box_containment(voxel_extent(a.voxels), voxel_extent(b.voxels))
        if inside >= cfg.merge_containment:
            geo = 1.0
    return combine(geo, vis, text, cfg)


def _overlapping_pairs(objs: list[MapObject], margin: float) -> list[tuple[int, int]]:
    if len(objs) < 2:
        return []
    ext = [voxel_extent(o.voxels) for o in objs]
    lo = np.array([e[0] for e in ext])
    hi = np.array([e[1] for e in ext])
    hit = np.all(
        (lo[:, None, :] <= hi[None, :, :] + margin) & (hi[:, None, :] >= lo[None, :, :] - margin),
        axis=2,
    )
    i, j = np.nonzero(np.triu(hit, k=1))
    return list(zip(i.tolist(), j.tolist(), strict=True))


def merge_similar(
    omap: ObjectMap,
    cfg: MappingConfig,
    stored: MutableMapping[str, VoxelSet] | None = None,
    movable_extent_m: float = np.inf,
) -> int:
    """Merge pairs scoring > ``merge_threshold`` until none is left; returns merges done.

    With ``stored`` (a memory update, ours), a pair of one stored object up to
    ``movable_extent_m`` large and one made from the current views is scored without box
    containment: association has just compared that new object with the stored one on this
    update's own views and kept it apart, and an object moved a few centimetres still lies
    inside its old box, so containment would fold the moved copy back into the stale one.
    Furniture does not wander: a wardrobe's side seen for the first time still joins it.
    ``stored`` follows the merges (the kept object holds the stored counts of both).
    """
    merges = 0
    stored = stored if stored is not None else {}

    def containment(a: MapObject, b: MapObject) -> bool:
        if (a.id in stored) == (b.id in stored):
            return True
        lo, hi = voxel_extent((a if a.id in stored else b).voxels)
        return float(np.max(hi - lo)) > movable_extent_m

    while True:
        objs = [o for o in omap if len(o.voxels)]
        margin = cfg.nn_radius_voxels * (objs[0].voxels.size if objs else 0.0)
        scored = [
            (pair_score(objs[i], objs[j], cfg, containment(objs[i], objs[j])), i, j)
            for i, j in _overlapping_pairs(objs, margin)
        ]
        scored = [t for t in scored if t[0] > cfg.merge_threshold]
        if not scored:
            return merges
        used: set[int] = set()
        # best pairs first; each object merges at most once per pass, then scores are redone
        for _, i, j in sorted(scored, key=lambda t: (-t[0], t[1], t[2])):
            if i in used or j in used:
                continue
            a, b = objs[i], objs[j]
            keep, gone = (a, b) if a.n_detections >= b.n_detections else (b, a)
            absorb(keep, gone)
            omap.remove(gone.id)
            if gone.id in stored:
                gone_counts = stored.pop(gone.id)
                mine = stored.get(keep.id)
                stored[keep.id] = gone_counts if mine is None else mine.union(gone_counts)
            used.update((i, j))
            merges += 1


def present_counts(obj: MapObject, stored: VoxelSet | None) -> NDArray[np.int64]:
    """Per voxel of ``obj``: the views that saw it in it beyond its ``stored`` counts (all of
    them for an object without stored counts)."""
    counts = np.asarray(obj.voxels.counts, dtype=np.int64)
    if stored is None or not len(stored):
        return counts
    found, idx = sorted_lookup(stored.keys, obj.voxels.keys)
    before = np.where(found, stored.counts[np.where(found, idx, 0)], 0)
    return np.clip(counts - before, 0, None)


def resolve_ownership(
    omap: ObjectMap, ties: str = "detections", stored: Mapping[str, VoxelSet] | None = None
) -> int:
    """One owner per voxel: the object that observed it most; returns voxels taken away.

    Ties (equal views) go to the object with most detections (``ties="detections"``, the
    evidence rule) or to the smaller object (``"smaller"``, ours): a big mask that covers a
    small object's pixels (a shelf behind a bottle, each seen once) is the common error, while
    a small mask can only take a small object's worth of its neighbour.

    With ``stored`` (a memory update, ours), the copies of one label, stored and new, rank
    their claims by the views of this update first (:func:`present_counts`) and by all views
    only on a tie: where a phone moved a few centimetres, the scan's nine views of its old
    voxels outvoted the stop's two of the new copy, which kept 61 of its 173 voxels. Other
    objects claim with all their views, as in a scan: a remote found on a bed does not take
    the bed's voxels its mask bled onto. Without ``stored`` the order is the evidence rule's.
    """
    if ties not in ("detections", "smaller"):
        raise ValueError(f"unknown ownership tie rule {ties!r}; known: detections, smaller")
    objs = [o for o in omap if len(o.voxels)]
    if len(objs) < 2:
        return 0
    keys = np.concatenate([o.voxels.keys for o in objs])
    owner = np.concatenate([np.full(len(o.voxels), i) for i, o in enumerate(objs)])
    if ties == "smaller":
        second = np.concatenate([np.full(len(o.voxels), len(o.voxels)) for o in objs])
    else:
        second = np.concatenate([np.full(len(o.voxels), -o.n_detections) for o in objs])
    counts = np.concatenate([o.voxels.counts for o in objs])
    stored = stored or {}
    twins = {o.label for o in objs if o.id in stored} & {
        o.label for o in objs if o.id not in stored
    }
    present = np.concatenate(
        [present_counts(o, stored.get(o.id)) if o.label in twins else o.voxels.counts for o in objs]
    )
    # sort by key, then most observations of the voxel now, then in all, then the tie rule,
    # then order
    order = np.lexsort((owner, second, -counts, -present, keys))
    k = keys[order]
    first = np.concatenate(([True], k[1:] != k[:-1]))
    losers = order[~first]
    if losers.size == 0:
        return 0
    lose_mask = np.zeros(keys.shape[0], dtype=bool)
    lose_mask[losers] = True
    start = 0
    for o in objs:
        n = len(o.voxels)
        m = lose_mask[start : start + n]
        if m.any():
            o.voxels = o.voxels.select(~m)
        start += n
    return int(losers.size)


def filter_objects(omap: ObjectMap, min_voxels: int, min_detections: int) -> list[str]:
    """Remove objects with fewer voxels or detections than the minimums; returns their ids."""
    gone = [o.id for o in omap if len(o.voxels) < min_voxels or o.n_detections < min_detections]
    for oid in gone:
        omap.remove(oid)
    return gone
