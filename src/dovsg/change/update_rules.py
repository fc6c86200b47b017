"""The update's object rules: which stored objects the new views show empty or in place,
merges undone, duplicates and re-sighted objects folded in (pure functions on object maps;
:mod:`dovsg.change.update` runs them). The pairing rules of re-identification are in
:mod:`dovsg.change.reid_pairs`, how parts move with their moved owner (a pulled drawer's
handle) in :mod:`dovsg.change.part_motion`, small moves of a few centimetres in
:mod:`dovsg.change.minor_moves`, thin objects that appear or leave in
:mod:`dovsg.change.thin_objects`."""

from __future__ import annotations

from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from dovsg.change.detect import (
    MOVED,
    Change,
    feature_cosine,
    same_kind,
)
from dovsg.change.removal import (
    RemovalOutcome,
    RemovalThresholds,
    other_surface_before,
    seen_empty_before,
)
from dovsg.config import ChangeConfig, Config
from dovsg.geometry.components import connected_labels
from dovsg.geometry.voxels import sorted_lookup
from dovsg.mapping.fusion import absorb
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import RGBDFrame


def seen_empty_shares(
    objects: ObjectMap,
    ids: Sequence[str],
    keyframes: Sequence[RGBDFrame],
    th: RemovalThresholds,
    other_surface: bool = False,
) -> dict[str, float]:
    """Share of each object's voxels that some stored view saw through (one backwards pass
    over the keyframes for all of them); with ``other_surface`` the share where a stored
    view saw another surface in their place instead (see
    :func:`dovsg.change.removal.other_surface_before`)."""
    ids = [c for c in ids if c in objects and len(objects[c].voxels)]
    if not ids:
        return {}
    vox = [objects[c].voxels for c in ids]
    test = other_surface_before if other_surface else seen_empty_before
    seen = test(
        np.concatenate([v.centres() for v in vox]),
        np.concatenate([v.colours for v in vox]),
        keyframes,
        th,
    )
    starts = np.cumsum([0] + [len(v) for v in vox])
    return {c: float(seen[starts[k] : starts[k + 1]].mean()) for k, c in enumerate(ids)}


def observed_in_place_shares(
    objects: Sequence[MapObject],
    views: Sequence[RGBDFrame],
    tolerance_m: float,
    colour_max: float | None = None,
) -> dict[str, float]:
    """Share of each object's voxels whose surface some view measures where it is (inside
    the image, valid depth within ``tolerance_m`` of the voxel's): such an object is still
    there, whether or not a detection associated with it. With ``colour_max`` the observed
    colour must also lie within that RGB distance of the voxel's: a phone or remote 1-2 cm
    thick that left its table has the table's surface measured within the tolerance of its
    old voxels, in the table's colour."""
    from dovsg.geometry.camera import sample_views

    if not objects:
        return {}
    centres = np.concatenate([o.voxels.centres() for o in objects])
    objects_colours = np.concatenate([np.asarray(o.voxels.colours) for o in objects])
    hit = np.zeros(len(centres), dtype=bool)
    for v, idx, u, w, z, d in sample_views(centres, views):
        ok = (d > 0) & (np.abs(d - z) <= tolerance_m) & ~v.excluded_mask[w, u]
        if colour_max is not None:
            seen = np.asarray(v.rgb[w, u], dtype=np.float32) / np.float32(255.0)
            colours = np.asarray(objects_colours[idx], dtype=np.float32)
            ok &= np.linalg.norm(seen - colours, axis=1) <= colour_max
        hit[idx[ok]] = True
    starts = np.cumsum([0] + [len(o.voxels) for o in objects])
    return {
        o.id: float(hit[starts[k] : starts[k + 1]].mean()) if len(o.voxels) else 0.0
        for k, o in enumerate(objects)
    }


def keep_measured_in_place(
    changes: list[Change],
    new_map: ObjectMap,
    old: ObjectMap,
    views: Sequence[RGBDFrame],
    cfg: Config,
) -> list[Change]:
    """Undo a move whose only evidence is seen-through voxels of an object the views still
    measure in place (ours).

    The scan's depth noise maps a large surface as a slab several centimetres thick; a
    nearer, cleaner view sees through its front layer (a fridge door lost 9.5k of 38k voxels
    and was reported moved). Of the old voxels a view either sees through or measures in
    place (within ``change.in_place_tolerance_m``, in its colour within
    ``change.in_place_colour_max``: a remote moved 7 cm left the table's surface 1 cm below
    its old voxels, 0.72 of them in place by depth, 0.12 by depth and colour), an object that
    really moved has few in place; one with at least ``change.moved_max_in_place`` of them
    stays as it was, and so does furniture (larger than ``change.reid_unseen_max_extent_m``)
    not re-identified.
    """
    c = cfg.change
    out = []
    for ch in changes:
        a = old.objects.get(ch.object)
        if ch.kind != MOVED or a is None or ch.evidence.get("reidentified"):
            out.append(ch)
            continue
        removed = int(ch.evidence.get("voxels_removed", 0))
        added = int(ch.evidence.get("voxels_added", 0))
        # furniture does not wander: a large whole object "moved" by partial removal or by
        # more of it seen is a surface the scan mapped thick, a pose residual or its other
        # side (a fridge in 4 kitchen trials, a wardrobe's top); a large part too (a fridge
        # door) unless the move added voxels (a drawer front joined)
        furniture = _extent(a) > c.reid_unseen_max_extent_m and (
            not a.is_part or (removed > 0 and added < c.moved_added_fraction * removed)
        )
        ratio = 0.0
        if removed > 0 and not furniture:
            share = observed_in_place_shares(
                [a], views, c.in_place_tolerance_m, c.in_place_colour_max or None
            )[a.id]
            in_place = share * len(a.voxels)
            ratio = in_place / max(in_place + removed, 1.0)
        if not furniture and (removed == 0 or ratio < c.moved_max_in_place):
            if removed > 0:
                ch = replace(ch, evidence={**ch.evidence, "in_place": round(ratio, 3)})
            out.append(ch)
            continue
        if ch.object in new_map:
            new_map.remove(ch.object)
        new_map.add(replace(a, label_votes=dict(a.label_votes), meta=dict(a.meta)))
    return out


def fold_fragments(
    new_map: ObjectMap, created: Sequence[str], targets: set[str], cfg: Config
) -> list[str]:
    """Fold small new objects lying mostly on a re-identified object into it (ours); returns
    the folded ids.

    :func:`absorb_duplicate` runs before re-identification, against stored objects only: a
    moved banana's tip detected apart as "plantain" (11 voxels, all on the banana's new
    voxels) was reported ``appeared`` beside the banana's ``moved``. A new small object with
    ``in_place_fold_share`` of its voxels within ``duplicate_radius_vox`` of a re-identified
    object's is that object, whatever its label (as for a small stored object in place).
    The object must be small, whole (not a part) and larger than the piece.
    """
    c = cfg.change
    folded = []
    for cid in created:
        if cid not in new_map or cid in targets:
            continue
        new = new_map[cid]
        if new.is_part or not len(new.voxels) or _extent(new) > c.reid_unseen_max_extent_m:
            continue
        best, best_share = None, c.in_place_fold_share
        for tid in targets:
            other = new_map.objects.get(tid)
            # only onto a small whole object larger than the piece: an opened drawer that
            # was re-identified holds its new contents (a pepper), it is not made of them
            if (
                other is None
                or other.id == cid
                or other.is_part
                or len(other.voxels) <= len(new.voxels)
                or _extent(other) > c.reid_unseen_max_extent_m
            ):
                continue
            share = _share_on(new, other, c.duplicate_radius_vox)
            if share >= best_share:
                best, best_share = other, share
        if best is not None:
            absorb(best, new_map.remove(cid))
            folded.append(cid)
    return folded


def fold_furniture_pieces(
    new_map: ObjectMap, created: Sequence[str], stored: set[str], cfg: Config
) -> list[str]:
    """Fold new objects lying on a stored part or piece of furniture under a name like its own
    into it (ours); returns the folded ids.

    A detector sometimes names a piece of a drawer "cabinet" or "drawer front", a dresser's side
    "chest of drawers", a handle "door handle": fusion keeps that piece apart from the object,
    and it was reported ``appeared`` (11 of 33 false changes). A new object with
    ``furniture_piece_share`` of its voxels within ``duplicate_radius_vox`` of such an object's
    (larger) voxels and a label whose text cosine with the object's is at least
    ``furniture_piece_text_min`` is that object. What lies in a drawer (a pen, a phone, a cup)
    is as close to its voxels but named unlike it, and stays apart.
    """
    c = cfg.change
    furniture = set(cfg.perception.large_classes)
    into: dict[str, str] = {}
    for cid in created:
        if cid not in new_map or cid in stored:
            continue
        new = new_map[cid]
        if not len(new.voxels):
            continue
        best, best_share = None, c.furniture_piece_share
        for other in new_map:
            if (
                other.id not in stored
                or not (other.is_part or other.label in furniture)
                or len(other.voxels) <= len(new.voxels)
            ):
                continue
            text = feature_cosine(new.text_feature, other.text_feature)
            if text is None or text < c.furniture_piece_text_min:
                continue
            share = _share_on(new, other, c.duplicate_radius_vox)
            if share >= best_share:
                best, best_share = other, share
        if best is not None:
            into[cid] = best.id
    # decided on the objects as they were: folding a piece merges its features into the object
    for cid, oid in into.items():
        absorb(new_map[oid], new_map.remove(cid))
    return list(into)


def join_partly_moved(
    new_map: ObjectMap,
    old: ObjectMap,
    candidates: Sequence[str],
    removal: RemovalOutcome,
    cfg: Config,
    keep_apart: AbstractSet[str] = frozenset(),
) -> dict[str, str]:
    """New objects folded into a surviving object of their kind that lost part of its voxels
    (ours); returns folded id -> the id it joined. Objects in ``keep_apart`` take no piece
    (small whole objects seen leaving, :func:`dovsg.change.reid_pairs.partly_gone`: a clock
    moved 5 cm lost 41 % of its voxels, and its new copy joined to it left the centroid
    1 cm from the old one, so no move was reported).

    A drawer pulled open leaves its old front seen through, but less than the half that
    deletes the object (its body and sides stay); the front detected 0.3 m out fails
    association and would be reported ``appeared`` beside a drawer ``moved`` by its loss.
    It is that drawer: a candidate within ``change.partial_move_reach_m`` of the box of a
    stored object that lost at least ``change.moved_removed_fraction`` of its voxels
    (``change.part_moved_removed_fraction`` for a part: a living-room drawer pulled out lost
    15 % of its 7.5k voxels, the rest hidden behind its pulled front), with the same kind
    (label and visual features), joins it. The joined piece is the move's evidence.
    """
    c = cfg.change
    partly = [
        new_map[o.id]
        for o in old
        if o.id in new_map
        and o.id not in keep_apart
        and o.id not in removal.deleted
        and removal.voxels_removed.get(o.id, 0)
        >= (c.part_moved_removed_fraction if o.is_part else c.moved_removed_fraction)
        * max(len(o.voxels), 1)
    ]
    folded: dict[str, str] = {}
    for cid in candidates:
        new = new_map[cid]
        if not len(new.voxels):
            continue
        centre = new.centroid()
        best, best_score = None, -np.inf
        for o in partly:
            lo, hi = o.voxels.bounds()
            if np.any(centre < lo - c.partial_move_reach_m) or np.any(
                centre > hi + c.partial_move_reach_m
            ):
                continue
            score = same_kind(o, new, c)
            if score is not None and o.label == new.label and score > best_score:
                best, best_score = o, score
        if best is not None:
            absorb(best, new_map.remove(cid))
            folded[cid] = best.id
    return folded


def restore_merged(new_map: ObjectMap, old_ids: set[str], survivors: ObjectMap) -> list[str]:
    """Put back stored objects the mapper's clean-up merged away (ours); returns their ids.

    An update deletes a stored object only on evidence (its voxels seen through, or its
    re-identification elsewhere). The mapper's final merge also joins two *stored* objects
    (a duplicate cereal box, a spoon into its table) that the new views did not change: that
    is a mapping decision, not a scene change, and it would be reported as a removal. The
    object returns as it left the removal step; its voxels leave the object that took them.
    """
    back = []
    for oid in sorted(old_ids):
        if oid in new_map or oid not in survivors:
            continue
        obj = survivors[oid]
        for other in list(new_map):
            taken = other.voxels.has_neighbour(obj.voxels, 0) if len(other.voxels) else None
            if taken is None or not taken.any():
                continue
            if taken.all():  # nothing else in it: a new object made of the stored one's voxels
                if other.id not in old_ids:
                    new_map.remove(other.id)
                continue
            other.voxels = other.voxels.select(~taken)
        new_map.add(replace(obj, label_votes=dict(obj.label_votes), meta=dict(obj.meta)))
        back.append(oid)
    return back


def _extent(obj: MapObject) -> float:
    lo, hi = obj.voxels.bounds()
    return float(np.max(hi - lo)) if len(obj.voxels) else 0.0


def core_extent(obj: MapObject, link_vox: int = 2, max_voxels: int = 4000) -> float:
    """Largest side of the box of the object's largest piece: its voxels linked within
    ``link_vox`` voxels (ours). A small object seen from afar takes a few mask-bleed voxels
    of the shelf behind it along with it (a glasses case of 42 voxels spanned 0.8 m, its body
    0.15 m), and the small-object rules must judge its body. Objects above ``max_voxels`` are
    not small: their whole box is returned."""
    n = len(obj.voxels)
    if n == 0 or n > max_voxels:
        return _extent(obj)
    ijk = obj.voxels.indices()
    pairs = cKDTree(ijk).query_pairs(link_vox + 0.5, p=np.inf, output_type="ndarray")
    labels = connected_labels(n, pairs[:, 0], pairs[:, 1])
    piece = ijk[labels == np.bincount(labels).argmax()]
    return float(np.max(piece.max(axis=0) - piece.min(axis=0)) * obj.voxels.size)


def split_local(
    objects: ObjectMap, views: Sequence[RGBDFrame], cfg: Config
) -> tuple[ObjectMap, ObjectMap]:
    """(copies of the objects whose box meets the box of the views' points, the others).

    The views' points are their valid depth up to ``scan.depth_max_m``, padded by
    ``change.local_margin_m``: a detection lifted from them can only associate with or
    merge into an object overlapping that box. Both maps continue ``objects``' id counter.
    """
    from dovsg.geometry.camera import backproject

    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for v in views:
        depth = np.where((v.depth > 0) & (v.depth <= cfg.scan.depth_max_m), v.depth, 0)
        pts, _ = backproject(depth, v.intrinsics, pose=v.pose)
        if len(pts):
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
    lo, hi = lo - cfg.change.local_margin_m, hi + cfg.change.local_margin_m
    local = ObjectMap(next_index=objects.next_index)
    far = ObjectMap(next_index=objects.next_index)
    for o in objects:
        if len(o.voxels):
            olo, ohi = o.voxels.bounds()
            if np.all(olo <= hi) and np.all(ohi >= lo):
                local.add(replace(o, label_votes=dict(o.label_votes), meta=dict(o.meta)))
                continue
        far.add(o)
    return local, far


def same_label_kind(a: MapObject, b: MapObject, cfg: ChangeConfig) -> bool:
    """The same label, or labels whose text features agree (``reid_text_min``: a tangerine
    the scan labelled orange)."""
    if a.label == b.label:
        return True
    t = feature_cosine(a.text_feature, b.text_feature)
    return t is not None and t >= cfg.reid_text_min


def _share_on(new: MapObject, other: MapObject, radius: int) -> float:
    """Share of ``new``'s voxels within ``radius`` voxels of ``other``'s (0 when their boxes,
    padded by that radius, do not meet: the cheap test first)."""
    lo, hi = new.voxels.bounds()
    olo, ohi = other.voxels.bounds()
    pad = (radius + 0.5) * new.voxels.size  # centres lie on one lattice: no float tie
    if np.any(olo > hi + pad) or np.any(ohi < lo - pad):
        return 0.0
    return float(new.voxels.has_neighbour(other.voxels, radius).mean())


def _box_share(new: MapObject, other: MapObject, margin: float) -> float:
    """Share of ``new``'s voxel centres inside ``other``'s box grown by ``margin``."""
    if not len(new.voxels) or not len(other.voxels):
        return 0.0
    pts = new.voxels.centres()
    lo, hi = other.voxels.bounds()
    return float(np.all((pts >= lo - margin) & (pts <= hi + margin), axis=1).mean())


def absorb_duplicate(objects: ObjectMap, oid: str, existing: set[str], cfg: Config) -> bool:
    """Fold a new object into an existing one of the same label it overlaps (ours).

    The robot's views come from other heights and angles than the scan's, so a re-observed
    object sometimes fails association and starts a duplicate; one that lies on (within
    ``change.duplicate_radius_vox`` of) an existing same-label object's voxels is that object.
    Labels of one kind count as the same (:func:`same_label_kind`); any label does when the
    new object lies mostly (``change.in_place_fold_share``, within
    ``change.in_place_fold_radius_vox`` as well) on a small stored object that is still there:
    two objects cannot fill one place, it is the same one under another label (a tangerine the
    scan labelled orange; the two names' text cosine is 0.4).
    """
    new = objects[oid]
    c = cfg.change
    best, best_share = None, c.duplicate_overlap
    for other in objects:
        if other.id not in existing or not len(other.voxels):
            continue
        kind = same_label_kind(other, new, c)
        small = other.is_part == new.is_part and _extent(other) <= c.reid_unseen_max_extent_m
        if not kind and not small:
            continue
        share = _share_on(new, other, c.duplicate_radius_vox)
        if not kind and (
            share < c.in_place_fold_share
            or _share_on(new, other, c.in_place_fold_radius_vox) < c.in_place_fold_share
        ):
            continue
        if share >= best_share:
            best, best_share = other, share
    if best is None:
        return False
    absorb(best, objects.remove(oid))
    return True


def merge_new_duplicates(objects: ObjectMap, created: Sequence[str], cfg: Config) -> list[str]:
    """Fold each new object into a larger new one of the same label it overlaps (ours).

    :func:`absorb_duplicate` only tests stored objects; two pieces of one new object (the
    crate seen whole in one view and as a mask-jittered edge in another, each one detection)
    would both be reported ``appeared``. Smallest first, by the same reach and share test.
    Returns the created ids still in the map.
    """
    radius, need = cfg.change.duplicate_radius_vox, cfg.change.duplicate_overlap
    order = sorted(created, key=lambda c: len(objects[c].voxels))
    for k, cid in enumerate(order):
        new = objects[cid]
        if not len(new.voxels):
            continue
        best, best_share = None, need
        for other_id in order[k + 1 :]:
            if other_id not in objects:
                continue
            other = objects[other_id]
            if other.label != new.label or not len(other.voxels):
                continue
            share = _share_on(new, other, radius)
            if share >= best_share:
                best, best_share = other, share
        if best is not None:
            absorb(best, objects.remove(cid))
    return [c for c in created if c in objects]


def absorb_resighted(objects: ObjectMap, oid: str, existing: set[str], cfg: Config) -> bool:
    """Fold a new object into an existing one of the same kind whose box holds most of it (ours).

    A big object seen from a side the scan never saw (the back of a fridge, under another
    label name) fails association; with its voxels mostly inside the old object's box it is
    that object seen again, not a second one that would then be re-identified as ``moved``.
    """
    new = objects[oid]
    if not len(new.voxels):
        return False
    margin = cfg.change.resight_box_margin_m
    best, best_share = None, cfg.change.resight_box_share
    for other in objects:
        if other.id not in existing or not len(other.voxels):
            continue
        if same_kind(other, new, replace(cfg.change, reid_visual_min=-1.0)) is None:
            continue
        share = _box_share(new, other, margin)
        if share >= best_share:
            best, best_share = other, share
    if best is None:
        return False
    absorb(best, objects.remove(oid))
    return True


def drop_old_place(new_map: ObjectMap, old: ObjectMap, change: Change) -> Change:
    """A moved object keeps only the voxels this update observed (ours: the rest of it is at
    the old place, hidden from the new views, so removal could not see through it)."""
    if change.kind != MOVED or change.object not in old or change.object not in new_map:
        return change
    a, b = old[change.object].voxels, new_map[change.object].voxels
    found, idx = sorted_lookup(a.keys, b.keys)
    fresh = ~found | (b.counts > a.counts[idx])
    if not fresh.any() or fresh.all():
        return change
    obj = new_map[change.object]
    obj.voxels = b.select(fresh)
    evidence = {**change.evidence, "old_voxels_dropped": int((~fresh).sum())}
    return replace(change, new_centroid=obj.centroid().tolist(), evidence=evidence)
