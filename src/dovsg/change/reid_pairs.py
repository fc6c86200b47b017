"""Pairing rules of the update's re-identification (ours): which lost object and which new
one are the same object moved, when the first-order re-identification (label + features,
:func:`dovsg.change.detect.reidentify`) found no partner. Pure functions on object maps;
:mod:`dovsg.change.update` runs them."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import replace

import numpy as np

from dovsg.change.detect import feature_cosine
from dovsg.change.removal import (
    RemovalOutcome,
)
from dovsg.change.update_rules import _extent, core_extent, same_label_kind
from dovsg.config import ChangeConfig
from dovsg.mapping.objects import MapObject, ObjectMap


def reidentify_slid_parts(
    lost: Sequence[MapObject], created: Sequence[MapObject], cfg: ChangeConfig
) -> dict[str, str]:
    """New id -> old id for a lost part and a new part of the same label beside it (ours).

    An opened drawer loses more than half its voxels (deleted) while the front seen 0.2-0.4 m
    out carries features of a different crop (cosine 0.75 < ``reid_visual_min``): it slid,
    it did not vanish and appear. A new part whose centroid lies within
    ``partial_move_reach_m`` of the lost part's box takes its id (the nearest first).
    """
    out: dict[str, str] = {}
    taken: set[str] = set()
    for old in (o for o in lost if o.is_part and len(o.voxels)):
        lo, hi = old.voxels.bounds()
        best, best_d = None, np.inf
        for new in created:
            if new.id in taken or not new.is_part or new.label != old.label or not len(new.voxels):
                continue
            centre = new.centroid()
            gap = float(np.linalg.norm(np.maximum(0.0, np.maximum(lo - centre, centre - hi))))
            if gap <= cfg.partial_move_reach_m and gap < best_d:
                best, best_d = new, gap
        if best is not None:
            out[best.id] = old.id
            taken.add(best.id)
    return out


def pair_lone_kinds(
    lost: Sequence[MapObject], created: Sequence[MapObject], cfg: ChangeConfig
) -> dict[str, str]:
    """New id -> old id for a small lost object and a small new one that are each other's only
    candidate of their kind in this update (ours).

    A small object moved far is seen from another side against another background: its crop
    feature and voxel colours change (a toy duck 0.47 / 0.58, a mug 0.63 / 0.17 in bench
    changes), so :func:`dovsg.change.detect.same_kind` fails and the update reported a removal
    plus an appearance. When the lost object has exactly one new object of its kind (same label,
    or text cosine >= ``reid_pair_text_min``) and that one exactly one lost candidate, nothing
    else explains them: one object moved. A visual cosine below ``reid_pair_visual_floor`` still
    keeps them apart; parts and furniture (> ``reid_unseen_max_extent_m``, judged on their
    largest piece: :func:`~dovsg.change.update_rules.core_extent`) never pair this way. No
    size test: a glasses case moved 2.3 m and seen from afar kept 28 of its 204 voxels.
    """
    pair_cfg = replace(cfg, reid_text_min=cfg.reid_pair_text_min)

    def eligible(o: MapObject) -> bool:
        return (
            not o.is_part and len(o.voxels) > 0 and core_extent(o) <= cfg.reid_unseen_max_extent_m
        )

    olds = [o for o in lost if eligible(o)]
    news = [n for n in created if eligible(n)]
    edges = [
        (o.id, n.id)
        for o in olds
        for n in news
        if same_label_kind(o, n, pair_cfg)
        and (v := feature_cosine(o.visual_feature, n.visual_feature)) is not None
        and v >= cfg.reid_pair_visual_floor
    ]
    return lone_pairs(edges)


def lone_pairs(edges: Sequence[tuple[str, str]]) -> dict[str, str]:
    """new id -> old id for the (old, new) candidate pairs where each side has no other
    candidate: an ambiguous pair is left alone rather than guessed."""
    per_old = Counter(o for o, _ in edges)
    per_new = Counter(n for _, n in edges)
    return {n: o for o, n in edges if per_old[o] == 1 and per_new[n] == 1}


def partly_gone(
    old: ObjectMap,
    new_map: ObjectMap,
    removal: RemovalOutcome,
    cfg: ChangeConfig,
    other_surface_now: Mapping[str, float] | None = None,
) -> list[MapObject]:
    """Small whole objects the views saw through in part and did not re-detect (ours).

    An object moved away leaves its old voxels seen through only where the views reach
    behind it; the rest is hidden (a banana 44 % seen through, the rest behind its bowl's
    rim, a toy duck 46 %): it survives removal, its new copy is reported ``appeared`` and
    nothing ``moved``. Such an object (at least ``moved_removed_fraction`` of its voxels
    removed, no detection associated with it now, not a part, up to
    ``reid_unseen_max_extent_m``) may be re-identified like a lost one. So may one that
    ``other_surface_now`` (object id -> share of its voxels where the views now see another
    surface at their depth, :func:`dovsg.change.removal.other_surface_before` on the
    current views) gives at least ``appeared_other_surface_fraction``: keys moved a few
    centimetres are never seen through, the table shows where they lay.
    """
    other_surface_now = other_surface_now or {}
    out = []
    for o in old:
        now = new_map.objects.get(o.id)
        if (
            now is None
            or o.is_part
            or not len(o.voxels)
            or o.id in removal.deleted
            or now.n_detections != o.n_detections
            or _extent(o) > cfg.reid_unseen_max_extent_m
        ):
            continue
        if (
            removal.voxels_removed.get(o.id, 0) >= cfg.moved_removed_fraction * len(o.voxels)
            or other_surface_now.get(o.id, 0.0) >= cfg.appeared_other_surface_fraction
        ):
            out.append(o)
    return out


def found_elsewhere(
    unseen: Sequence[MapObject],
    found: Sequence[MapObject],
    new_map: ObjectMap,
    removal: RemovalOutcome,
    cfg: ChangeConfig,
) -> dict[str, str]:
    """New id -> old id for an object first mapped now where no stored view looked, with the
    label of exactly one map object, which the views do not observe, and its look (ours).

    A move to a place the scan never saw makes the new copy only *found* (no stored view saw
    that place empty) while the old copy is out of every new view: a plate moved 3.3 m
    (cosine 0.94) and a banana moved 3.4 m (0.91) were reported as nothing at all. With the
    same label (not merely a similar one: a never-mapped orange is not the tangerine), a
    unique one in the map (``unseen`` holds only such objects), a visual cosine of at least
    ``reid_unseen_visual_min`` and one candidate on either side, that object moved. Found
    objects inside the box of a part that lost voxels now (an opened drawer's contents, a
    pepper like the one on the shelf) are new, not moved there.
    """
    opened = [
        new_map[oid].voxels.bounds()
        for oid in removal.touched
        if oid in new_map and new_map[oid].is_part and len(new_map[oid].voxels)
    ]

    def in_opened(n: MapObject) -> bool:
        c = n.centroid()
        return any(bool(np.all((c >= lo - 0.05) & (c <= hi + 0.05))) for lo, hi in opened)

    edges = [
        (o.id, n.id)
        for o in unseen
        for n in found
        if len(n.voxels)
        and n.label == o.label
        and n.is_part == o.is_part
        and not in_opened(n)
        and (v := feature_cosine(o.visual_feature, n.visual_feature)) is not None
        and v >= cfg.reid_unseen_visual_min
    ]
    return lone_pairs(edges)
