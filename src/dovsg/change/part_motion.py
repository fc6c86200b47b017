"""How parts move with their moved owner (ours): a pulled drawer's handle follows the pull,
measured on the drawer's front (:func:`front_pull`), on how far its outermost voxels moved out
(:func:`front_extent_pull`), or along the drawer's own slide axis (:func:`opening_shift`);
:func:`carry_parts` applies it to the update's changes (pure functions on object maps)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from dovsg.change.detect import MOVED, REMOVED, Change
from dovsg.config import ChangeConfig
from dovsg.geometry.voxels import point_keys
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject, ObjectMap


def front_pull(
    old: MapObject,
    new: MapObject,
    owner_centre: NDArray[np.float64] | None,
    reach_m: float,
    cfg: ChangeConfig,
) -> NDArray[np.float64] | None:
    """The translation of a drawer pulled out, measured on its front (ours), or None.

    A closed drawer is mapped as its front: a plate whose normal is the horizontal minor axis
    of its old voxels. Pulled out, it slides along that normal away from its cabinet
    (``owner_centre``). Slid step by step, the old plate lies on the new voxels at one step
    when the views saw the front again, a sharp peak of the overlap; the drawer's inside seen
    from above overlaps it over a broad range of steps, and the centroid shift mixes the pull
    with what the views saw (a handle carried by it went 17 cm sideways along the front, or
    into the cabinet). None when the old voxels are not a plate, the side is unclear, or no
    step makes a peak (``front_pull_*``).
    """
    size = old.voxels.size
    normal = _front_normal(old, new, owner_centre)
    if normal is None:
        return None
    centres = old.voxels.centres()
    target = np.sort(new.voxels.keys)
    steps = np.arange(0.0, reach_m + size / 2, size)
    hits = np.array(
        [int(np.isin(point_keys(centres + t * normal, size), target).sum()) for t in steps]
    )
    k = 1 + int(np.argmax(hits[1:]))
    w = max(1, round(cfg.front_pull_window_m / size))
    around = max(int(hits[max(k - w, 0)]), int(hits[k + w]) if k + w < len(hits) else 0)
    if hits[k] < cfg.front_pull_min_hits or hits[k] < cfg.front_pull_peak_ratio * around:
        return None
    return np.asarray(steps[k] * normal, dtype=np.float64)


def _front_normal(
    old: MapObject, new: MapObject, owner_centre: NDArray[np.float64] | None
) -> NDArray[np.float64] | None:
    """The outward horizontal normal of a closed drawer's front (the minor horizontal axis of
    its old voxels, pointing away from its cabinet), or None when the old voxels are not a
    plate or lie too near the cabinet's centre to tell the side."""
    if owner_centre is None or not len(old.voxels) or not len(new.voxels):
        return None
    centres = old.voxels.centres()
    mean = centres.mean(axis=0)
    xy = centres[:, :2] - mean[:2]
    vals, vecs = np.linalg.eigh(xy.T @ xy)
    if vals[0] > 0.25 * vals[1]:
        return None  # not a plate: no normal to slide along
    normal = np.array([vecs[0, 0], vecs[1, 0], 0.0])
    side = float((mean - owner_centre) @ normal)
    if abs(side) < 2 * old.voxels.size:
        return None
    return normal if side > 0 else -normal


def front_extent_pull(
    old: MapObject,
    new: MapObject,
    owner_centre: NDArray[np.float64] | None,
    reach_m: float,
) -> NDArray[np.float64] | None:
    """The pull of a drawer whose front the views did not see again (ours), or None: how far
    its outermost voxels along the front's outward normal moved.

    Seen from above or from the side, an opened drawer shows its inside and side walls, which
    reach out to the front: their outermost voxels lie up to a few centimetres behind the
    front itself, so this underestimates the pull a little (5-7 cm of 27-31 cm in the
    simulator's dressers), where the centroid shift went sideways along the front (a handle
    carried 10 cm along a tv stand's drawer pulled 27 cm out). None when the front's normal is
    unclear or the outermost voxels did not move out by a voxel (up to ``reach_m``).
    """
    normal = _front_normal(old, new, owner_centre)
    if normal is None:
        return None
    out = float((new.voxels.centres() @ normal).max() - (old.voxels.centres() @ normal).max())
    if out < old.voxels.size or out > reach_m:
        return None
    return np.asarray(out * normal, dtype=np.float64)


def opening_shift(
    old: MapObject, new: MapObject, shift: NDArray[np.float64], reach_m: float
) -> NDArray[np.float64]:
    """The horizontal translation of a moved part that lays most of its old voxels onto its
    new ones (ours: a drawer slides along one axis).

    The centroid shift mixes the pull with what the views saw of the part (only its observed
    side is kept), so a handle carried by it landed inside the opened drawer. Candidate axes:
    the part's horizontal principal axis nearest the centroid shift's direction (a drawer's
    box is aligned with its slide) and that direction itself, turned to agree with the shift;
    steps of one voxel up to ``reach_m``. The centroid shift itself when no step overlaps.
    """
    flat = np.array([shift[0], shift[1], 0.0])
    norm = float(np.linalg.norm(flat))
    if norm < 1e-6 or not len(old.voxels) or not len(new.voxels):
        return shift
    centres = old.voxels.centres()
    xy = centres[:, :2] - centres[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    # the principal axes within 45 degrees of the centroid's direction first (a drawer pulled
    # along -x whose seen side drifts +y must not slide sideways into its cabinet); the
    # centroid's direction must overlap strictly better
    axes = [
        np.array([v[0], v[1], 0.0])
        for v in vecs.T[::-1]
        if abs(float(v[0] * flat[0] + v[1] * flat[1])) >= np.sqrt(0.5) * norm
    ] + [flat / norm]
    size = old.voxels.size
    target = np.sort(new.voxels.keys)
    best, best_hits = shift, 0
    for axis in axes:
        axis = axis if float(axis @ flat) >= 0 else -axis
        for t in np.arange(size, reach_m + size / 2, size):
            keys = point_keys(centres + t * axis, size)
            hits = int(np.isin(keys, target).sum())
            if hits > best_hits:
                best, best_hits = t * axis, hits
    return np.asarray(best, dtype=np.float64)


def carry_parts(
    changes: list[Change],
    objects: ObjectMap,
    old: ObjectMap,
    graph: SceneGraph,
    reach_m: float = 0.8,
    cfg: ChangeConfig | None = None,
) -> list[Change]:
    """Parts of a moved owner move with it (ours: a drawer's handle).

    The handle's old voxels are seen through when the drawer opens (reported removed), or
    hidden behind the drawer's front pulled towards the camera (no change at all); it is too
    small to be re-detected reliably. It keeps its id and follows the owner's opening
    translation: its pull measured on its front (:func:`front_pull`), else
    :func:`opening_shift`. A part that stayed in the map unchanged, or only lost
    some voxels (a handle 25 % seen through, too few to delete it), is carried only when its
    owner is itself a part (a drawer or a door carries its handle; a large object "moved" by a
    pose error does not drag its doors along).
    """
    cfg = cfg or ChangeConfig()
    moved = {c.object: c for c in changes if c.kind == MOVED}
    reported = {c.object for c in changes}
    shifts: dict[str, NDArray[np.float64]] = {}

    def owner_centre(part: str) -> NDArray[np.float64] | None:
        edge = graph.edges.get(part)
        owner = old.objects.get(edge.parent) if edge is not None else None
        if owner is None or not len(owner.voxels):
            return None
        return np.asarray(owner.voxels.centres().mean(axis=0), dtype=np.float64)

    def owner_shift(owner: Change) -> NDArray[np.float64] | None:
        if owner.old_centroid is None or owner.new_centroid is None:
            return None
        if owner.object not in shifts:
            shift = np.subtract(owner.new_centroid, owner.old_centroid).astype(np.float64)
            a, b = old.objects.get(owner.object), objects.objects.get(owner.object)
            if a is not None and b is not None and a.is_part:
                centre = owner_centre(a.id)
                pull = front_pull(a, b, centre, reach_m, cfg)
                if pull is None:  # the front not seen again: its outermost voxels' move
                    pull = front_extent_pull(a, b, centre, reach_m)
                shift = pull if pull is not None else opening_shift(a, b, shift, reach_m)
            shifts[owner.object] = shift
        return shifts[owner.object]

    def carried(part: MapObject, owner: Change, change: Change | None) -> Change | None:
        shift = owner_shift(owner)
        if shift is None:
            return None
        move = np.eye(4)
        move[:3, 3] = shift
        moved_part = replace(part, voxels=part.voxels.transformed(move), meta=dict(part.meta))
        objects.add(moved_part)
        evidence = {**(change.evidence if change else {}), "carried_by": owner.object}
        return Change(
            part.id,
            part.label,
            MOVED,
            part.centroid().tolist(),
            moved_part.centroid().tolist(),
            evidence,
        )

    out = []
    for c in changes:
        edge = graph.edges.get(c.object)
        owner = moved.get(edge.parent) if edge is not None else None
        part = old.objects.get(c.object)
        if (
            c.kind != REMOVED
            or part is None
            or not part.is_part
            or owner is None
            or edge is None
            or edge.relation.value != "belong"
            or c.object in objects
        ):
            out.append(c)
            continue
        got = carried(part, owner, c)
        out.append(got if got is not None else c)
    for pid, edge in graph.edges.items():
        owner = moved.get(edge.parent)
        part, now = old.objects.get(pid), objects.objects.get(pid)
        if (
            owner is None
            or edge.relation.value != "belong"
            or pid in reported
            or part is None
            or now is None
            or not part.is_part
            or not getattr(old.objects.get(owner.object), "is_part", False)
            # unchanged, or it only lost voxels (seen through where the drawer left)
            or not bool(part.voxels.contains_keys(now.voxels.keys).all())
        ):
            continue
        objects.remove(pid)
        got = carried(part, owner, None)
        if got is None:
            objects.add(now)
        else:
            out.append(got)
    return out


__all__ = ["carry_parts", "front_extent_pull", "front_pull", "opening_shift"]
