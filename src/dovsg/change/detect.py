"""What changed between two object maps: re-identification of moved objects and the change list.

Pure core (numpy only). An object removed in one place whose label and visual features match an
object created by this update elsewhere is the same object: the new one takes its id and the
change is ``moved``. A surviving object is ``moved`` when its centroid shifted by more than
``change.moved_min_m`` *and* the update either took a real share of its voxels away or added a
real share far from its old voxels (a bare centroid shift also happens when a table is merely
seen from a new side). Created objects left unmatched ``appeared``; lost ones were ``removed``.
"""

from __future__ import annotations

from collections.abc import Iterable
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import ChangeConfig
from dovsg.mapping.objects import MapObject, ObjectMap

MOVED, APPEARED, REMOVED = "moved", "appeared", "removed"
FOUND = "found"
"""Not a scene change: an object first mapped now in a place no stored view had seen."""


def feature_cosine(a: NDArray[np.float32] | None, b: NDArray[np.float32] | None) -> float | None:
    """Cosine of two feature vectors; None when either is missing, empty or zero, or the two
    come from different encoders (shapes differ): no evidence, not a disagreement."""
    if a is None or b is None or a.shape != b.shape:
        return None
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0 or nb == 0:
        return None
    return float(np.dot(a, b) / (na * nb))


def colour_histogram(obj: MapObject, bins: int) -> NDArray[np.float64]:
    """Normalised RGB histogram of an object's voxel colours (``bins`` per channel)."""
    if not len(obj.voxels):
        return np.zeros(bins**3)
    q = np.clip((np.asarray(obj.voxels.colours) * bins).astype(np.int64), 0, bins - 1)
    h = np.bincount((q[:, 0] * bins + q[:, 1]) * bins + q[:, 2], minlength=bins**3)
    return h / h.sum()


def colour_similarity(a: MapObject, b: MapObject, bins: int = 4) -> float:
    """Histogram intersection of the two objects' voxel colours, in [0, 1].

    The crop features of a small object moved far mix in its new background (a cup moved 2.5 m
    scored 0.73); its own surface colours do not depend on what is behind it."""
    return float(np.minimum(colour_histogram(a, bins), colour_histogram(b, bins)).sum())


def same_kind(old: MapObject, new: MapObject, cfg: ChangeConfig) -> float | None:
    """Re-identification score (visual cosine) or None when the two cannot be one object.

    Ours: with the same label, a cosine below ``reid_visual_min`` but at least
    ``reid_colour_visual_floor`` still matches when the voxel colours agree
    (``reid_colour_min``, histogram intersection); the score is then that floor-level cosine,
    so feature-matched pairs still rank first."""
    if old.is_part != new.is_part:
        return None
    if old.label != new.label:
        t = feature_cosine(old.text_feature, new.text_feature)
        if t is None or t < cfg.reid_text_min:
            return None
    v = feature_cosine(old.visual_feature, new.visual_feature)
    if v is None:
        return 0.0 if old.label == new.label else None
    if v >= cfg.reid_visual_min:
        return v
    if (
        old.label == new.label
        and v >= cfg.reid_colour_visual_floor
        and colour_similarity(old, new) >= cfg.reid_colour_min
    ):
        return v
    return None


def reidentify(
    lost: Iterable[MapObject], created: Iterable[MapObject], cfg: ChangeConfig
) -> dict[str, str]:
    """created id -> lost id, greedily by score (each side used once)."""
    lost_l, created_l = list(lost), list(created)
    pairs = []
    for i, o in enumerate(lost_l):
        for j, n in enumerate(created_l):
            s = same_kind(o, n, cfg)
            if s is not None:
                pairs.append((s, i, j))
    pairs.sort(key=lambda p: (-p[0], p[1], p[2]))
    used_i: set[int] = set()
    used_j: set[int] = set()
    out: dict[str, str] = {}
    for _, i, j in pairs:
        if i in used_i or j in used_j:
            continue
        used_i.add(i)
        used_j.add(j)
        out[created_l[j].id] = lost_l[i].id
    return out


def rename(objects: ObjectMap, renames: dict[str, str]) -> None:
    """Give objects their re-identified ids (in place; ids never collide: the old are gone)."""
    for new_id, old_id in renames.items():
        obj = objects.remove(new_id)
        objects.add(replace(obj, id=old_id))


@dataclass
class Change:
    object: str
    label: str
    kind: str
    old_centroid: list[float] | None
    new_centroid: list[float] | None
    evidence: dict[str, Any] = field(default_factory=dict)


def _far_added(old: MapObject, new: MapObject) -> int:
    """Voxels of ``new`` more than one voxel from every voxel of ``old``."""
    return int((~new.voxels.has_neighbour(old.voxels)).sum())


def detect_changes(
    old: ObjectMap,
    new: ObjectMap,
    voxels_removed: dict[str, int],
    reidentified: set[str],
    cfg: ChangeConfig,
    found_only: AbstractSet[str] = frozenset(),
    joined: AbstractSet[str] = frozenset(),
) -> list[Change]:
    """The change list between the maps before and after an update (ids already re-identified).

    New objects in ``found_only`` get kind :data:`FOUND` (see :func:`promote_contents`).
    Objects in ``joined`` took a new piece of their kind beside them (an opened drawer's
    front): that is evidence of a move as strong as a re-identification."""
    out: list[Change] = []
    for oid in sorted(set(old.ids()) | set(new.ids()), key=lambda s: (len(s), s)):
        a = old.objects.get(oid)
        b = new.objects.get(oid)
        if a is None and b is not None:
            ev = {"voxels": len(b.voxels)}
            for key in ("seen_empty_before", "other_surface_before"):
                if key in b.meta:
                    ev[key] = b.meta[key]
            kind = FOUND if oid in found_only else APPEARED
            out.append(Change(oid, b.label, kind, None, b.centroid().tolist(), ev))
        elif b is None and a is not None:
            out.append(
                Change(
                    oid,
                    a.label,
                    REMOVED,
                    a.centroid().tolist(),
                    None,
                    {"voxels_removed": int(voxels_removed.get(oid, len(a.voxels)))},
                )
            )
        elif (
            a is not None
            and b is not None
            and len(a.voxels)
            and len(b.voxels)
            and (a.voxels is not b.voxels)
            and not np.array_equal(a.voxels.keys, b.voxels.keys)
        ):
            shift = float(np.linalg.norm(b.centroid() - a.centroid()))
            removed = int(voxels_removed.get(oid, 0))
            added = _far_added(a, b)
            strong = (
                oid in reidentified
                or oid in joined
                or removed >= cfg.moved_removed_fraction * len(a.voxels)
                or added >= cfg.moved_added_fraction * len(b.voxels)
            )
            # added voxels alone (nothing seen through, no re-identification) also come from
            # seeing a kept object's other side: a salt shaker "moved" 4 cm that way (ours)
            weak = (
                oid not in reidentified
                and oid not in joined
                and removed < cfg.moved_removed_fraction * len(a.voxels)
            )
            least = cfg.moved_min_m
            if weak:  # the other side of a large object shifts its centroid more (ours)
                extent = float(np.max(np.subtract(*a.voxels.bounds()[::-1])))
                least = max(cfg.moved_min_added_only_m, cfg.moved_added_only_extent * extent)
            if shift > least and strong:
                out.append(
                    Change(
                        oid,
                        b.label,
                        MOVED,
                        a.centroid().tolist(),
                        b.centroid().tolist(),
                        {
                            "voxels_removed": removed,
                            "voxels_added": added,
                            "shift_m": round(shift, 4),
                            "reidentified": oid in reidentified,
                            **({"joined_piece": True} if oid in joined else {}),
                        },
                    )
                )
    return out


def promote_contents(changes: list[Change], graph: Any) -> list[Change]:
    """Found objects inside or on something that moved now appeared (an opened drawer's
    contents: no stored view could see through the closed drawer)."""
    moved = {c.object for c in changes if c.kind == MOVED}
    out = []
    for c in changes:
        if c.kind == FOUND and any(a in moved for a in graph.ancestors(c.object)):
            c = replace(c, kind=APPEARED, evidence={**c.evidence, "container_moved": True})
        out.append(c)
    return out


__all__ = [
    "APPEARED",
    "FOUND",
    "MOVED",
    "REMOVED",
    "Change",
    "detect_changes",
    "promote_contents",
    "reidentify",
    "rename",
    "same_kind",
]
