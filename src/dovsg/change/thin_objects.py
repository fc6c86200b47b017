"""The update's rules for thin objects (ours): keys, a phone, a remote or a notebook lie within
the removal's depth gap of the surface under them, so no view ever sees *through* their place.
What the views do see there is the surface beneath, in its own colour: stored views saw it
where a thin thing appeared (:func:`appeared_surface_shares`), current views see it where one
left (:func:`left_surface_shares`). Pure functions on object maps; :mod:`dovsg.change.update`
runs them."""

from __future__ import annotations

from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import replace

import numpy as np

from dovsg.change.removal import RemovalThresholds, other_surface_votes
from dovsg.change.update_rules import _extent, same_label_kind, seen_empty_shares
from dovsg.config import Config
from dovsg.mapping.objects import ObjectMap
from dovsg.types import RGBDFrame


def appeared_surface_shares(
    objects: ObjectMap,
    new_map: ObjectMap,
    pending: Sequence[str],
    share_empty: dict[str, float],
    keyframes: Sequence[RGBDFrame],
    th: RemovalThresholds,
    cfg: Config,
) -> dict[str, float]:
    """New object id -> the share of its place where the stored views saw another surface
    (:func:`dovsg.change.removal.other_surface_before`), for the small new objects the stored
    views did not see through enough (``share_empty`` under ``appeared_seen_empty_fraction``).

    Parts, and pieces of furniture a move uncovered (a low table's top under a box that moved),
    are not judged this way; furniture names go by head noun (a "low table" the detector
    named now is a table)."""
    c = cfg.change
    big = c.reid_unseen_max_extent_m
    furniture = {
        head_noun(n)
        for n in [*cfg.perception.large_classes]
        + [o.label for o in objects if o.is_part or _extent(o) > big]
    }
    thin = [
        cid
        for cid in pending
        if share_empty.get(cid, 1.0) < c.appeared_seen_empty_fraction
        and not new_map[cid].is_part
        and head_noun(new_map[cid].label) not in furniture
        and _extent(new_map[cid]) <= big
    ]
    return seen_empty_shares(new_map, thin, keyframes, th, other_surface=True) if thin else {}


def left_surface_shares(
    objects: ObjectMap,
    local: AbstractSet[str],
    new_map: ObjectMap,
    created: Sequence[str],
    views: Sequence[RGBDFrame],
    th: RemovalThresholds,
    cfg: Config,
) -> dict[str, float]:
    """Stored object id -> the share of its place where the current views see another
    surface (:func:`other_surface_now_shares`), for the small whole objects near the views
    (``local``) that no detection of this update joined, judged away from new copies of their
    kind (:func:`_away_from_new_copies`). :func:`dovsg.change.reid_pairs.partly_gone` takes it."""
    still = [
        o.id
        for o in objects
        if o.id in local
        and o.id in new_map
        and not o.is_part
        and new_map[o.id].n_detections == o.n_detections
        and _extent(o) <= cfg.change.reid_unseen_max_extent_m
    ]
    return other_surface_now_shares(
        _away_from_new_copies(objects, still, new_map, created, cfg),
        still,
        views,
        th,
        cfg.change.left_surface_min_measured,
    )


def other_surface_now_shares(
    objects: ObjectMap,
    ids: Sequence[str],
    views: Sequence[RGBDFrame],
    th: RemovalThresholds,
    min_measured: float,
) -> dict[str, float]:
    """Per stored object: the share of its voxels the views measured at their depth where
    most of them saw another surface (see :func:`dovsg.change.removal.other_surface_votes`),
    among those measured; 0 when under ``min_measured`` of its voxels were measured (a view
    that shows a corner of the place says nothing of the rest)."""
    ids = [c for c in ids if c in objects and len(objects[c].voxels)]
    if not ids:
        return {}
    vox = [objects[c].voxels for c in ids]
    at, differs = other_surface_votes(
        np.concatenate([v.centres() for v in vox]),
        np.concatenate([v.colours for v in vox]),
        views,
        th,
    )
    starts = np.cumsum([0] + [len(v) for v in vox])
    out = {}
    for k, c in enumerate(ids):
        a, d = at[starts[k] : starts[k + 1]], differs[starts[k] : starts[k + 1]]
        measured = a > 0
        share = float((2 * d[measured] > a[measured]).mean()) if measured.any() else 0.0
        out[c] = share if measured.mean() >= min_measured else 0.0
    return out


def _away_from_new_copies(
    objects: ObjectMap, ids: Sequence[str], new_map: ObjectMap, created: Sequence[str], cfg: Config
) -> ObjectMap:
    """The stored objects ``ids`` with only their voxels away from every new object of their
    kind (beyond ``duplicate_radius_vox``): where a new copy lies on a stored one, the views
    see that copy, which a stored voxel colour blended with the table beneath calls "another
    surface" (a set of keys re-detected in place was taken for keys that left). An object
    with less than ``left_surface_min_measured`` of its voxels away is left out."""
    out = ObjectMap(next_index=objects.next_index)
    news = [new_map[c] for c in created if c in new_map and len(new_map[c].voxels)]
    for oid in ids:
        o = objects[oid]
        away = np.ones(len(o.voxels), dtype=bool)
        for n in news:
            if same_label_kind(o, n, cfg.change):
                away &= ~o.voxels.has_neighbour(n.voxels, cfg.change.duplicate_radius_vox)
        # most of it under a new copy: seen again, not judged here
        if away.mean() >= cfg.change.left_surface_min_measured:
            out.add(replace(o, voxels=o.voxels.select(away)))
    return out


def head_noun(label: str) -> str:
    """The last word of a label, lower case (the head of an English compound noun)."""
    words = label.strip().lower().split()
    return words[-1] if words else ""
