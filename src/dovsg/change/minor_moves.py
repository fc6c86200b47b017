"""Moves of a few centimetres (ours): a new object touching a stored one of its kind that the
views saw leave is that object moved (:func:`moved_copies`), and re-identifications that all
shift by one translation are a pose error, not moves (:func:`undo_coherent_nudges`). Pure
functions on object maps; :mod:`dovsg.change.update` runs them."""

from __future__ import annotations

from collections.abc import Sequence
from collections.abc import Set as AbstractSet
from dataclasses import replace

import numpy as np

from dovsg.change.removal import RemovalOutcome
from dovsg.change.update_rules import (
    _box_share,
    _extent,
    _share_on,
    observed_in_place_shares,
    same_label_kind,
)
from dovsg.config import Config
from dovsg.mapping.objects import ObjectMap
from dovsg.types import RGBDFrame


def moved_copies(
    new_map: ObjectMap,
    created: Sequence[str],
    old: ObjectMap,
    removal: RemovalOutcome,
    views: Sequence[RGBDFrame],
    cfg: Config,
) -> dict[str, str]:
    """New objects that are a stored object moved a few centimetres (ours); returns new id ->
    stored id, the stale stored copy removed from ``new_map``.

    Two objects of one kind cannot fill one place: a new object touching a stored one of its
    kind (``duplicate_overlap`` of either within ``duplicate_radius_vox`` of the other) or
    lying in its box (``resight_box_share`` inside it, ``resight_box_margin_m`` around it) is
    that object, either seen again where it was (what :func:`absorb_duplicate` and
    :func:`absorb_resighted` fold) or moved there. The views decide which, on the stored
    copy's voxels away from the new one: where it still is, they measure its surface in place
    (``in_place_tolerance_m``, in its colour within ``in_place_colour_max``); where it left,
    they see through it. A stored object no detection of this update joined, seen through on
    at least ``moved_copy_min_removed`` voxels and more seen through than measured in place
    there (share below ``moved_max_in_place``), moved to the new copy: a lotion moved 5 cm
    had 1 voxel in place and 28 seen through beside its new copy, which lay three quarters
    off the old voxels, its look changed by the new background (visual cosine 0.70, under any
    re-identification gate); a plate moved 19 cm, 160 seen through and none in place, had its
    new copy folded into its box. Small whole objects only, and copies holding at least
    ``moved_copy_min_share`` of the stored object's voxels (not a mask fragment). Runs after
    :func:`absorb_duplicate`, so a copy lying on the stored voxels stays that object.
    """
    c = cfg.change
    colour = c.in_place_colour_max or None
    taken: dict[str, str] = {}
    for cid in created:
        new = new_map.objects.get(cid)
        if (
            new is None
            or new.is_part
            or not len(new.voxels)
            or _extent(new) > c.reid_unseen_max_extent_m
        ):
            continue
        best, best_ratio = None, c.moved_max_in_place
        for prev in old:
            now = new_map.objects.get(prev.id)
            removed = removal.voxels_removed.get(prev.id, 0)
            if (
                now is None
                or prev.id in taken.values()
                or now.n_detections != prev.n_detections
                or prev.is_part
                or removed < max(c.moved_copy_min_removed, 1)
                or not len(now.voxels)
                or len(new.voxels) < c.moved_copy_min_share * len(prev.voxels)
                or _extent(prev) > c.reid_unseen_max_extent_m
                or not same_label_kind(now, new, c)
            ):
                continue
            touch = max(
                _share_on(new, now, c.duplicate_radius_vox),
                _share_on(now, new, c.duplicate_radius_vox),
            )
            if (
                touch < c.duplicate_overlap
                and _box_share(new, now, c.resight_box_margin_m) < c.resight_box_share
            ):
                continue
            beside = ~now.voxels.has_neighbour(new.voxels, c.duplicate_radius_vox)
            in_place = 0.0
            if beside.any():
                rest = replace(now, voxels=now.voxels.select(beside))
                share = observed_in_place_shares([rest], views, c.in_place_tolerance_m, colour)
                in_place = share[rest.id] * int(beside.sum())
            ratio = in_place / (in_place + removed)
            if ratio < best_ratio:
                best, best_ratio = prev.id, ratio
        if best is not None:
            new_map.remove(best)  # the stale copy at the old place
            taken[cid] = best
    return taken


def undo_coherent_nudges(
    new_map: ObjectMap,
    renames: dict[str, str],
    candidates: AbstractSet[str],
    old: ObjectMap,
    cfg: Config,
) -> list[str]:
    """Keep stored objects re-identified a few centimetres away as they were when they all
    moved by one translation (ours); returns their ids.

    The new-copy rules (:func:`moved_copies`, the seen-leaving objects of
    :func:`dovsg.change.reid_pairs.partly_gone`) judge each object alone, and a stop posed a
    few centimetres off shows every object it sees shifted that way, each partly seen
    through beside a copy of it. Objects do not move together by one translation: when at
    least two of those re-identifications (new id -> stored id in ``candidates``) shift the
    object by vectors that all lie within ``moved_min_m`` of their mean (closer than the
    smallest move reported: not told apart from one motion), they are one pose error
    (bedroom: a vase, a glasses case and a clock, within 1.6 cm of a (2, 6, 0) cm shift). Each
    object stays as stored and its copy, a view of it through the wrong pose, is dropped.
    """
    pairs = [
        (n, o)
        for n, o in renames.items()
        if o in candidates and n in new_map and o in old and len(new_map[n].voxels)
    ]
    if len(pairs) < 2:
        return []
    shifts = np.stack([new_map[n].centroid() - old[o].centroid() for n, o in pairs])
    spread = np.linalg.norm(shifts - shifts.mean(axis=0), axis=1)
    if float(spread.max()) > cfg.change.moved_min_m:
        return []
    for n, o in pairs:
        new_map.remove(n)
        if o in new_map:
            new_map.remove(o)
        new_map.add(replace(old[o], label_votes=dict(old[o].label_votes), meta=dict(old[o].meta)))
        del renames[n]
    return [o for _, o in pairs]
