"""The local memory update (method steps 10-13) for one observation folder.

relocalise every observation (refuse on any failure: nothing is written) -> remove obsolete
voxels -> perception on the new views only -> fuse into the existing objects (new objects need
``change.min_detections_new`` detections) -> re-identify moved objects -> the changed-object
set -> local scene-graph update -> a new memory version holding the new views as keyframes and
the change report.

:func:`update_objects` is the pure part (posed views + a perception callable in, new map and
change list out); :func:`update_memory` adds the store and relocalisation around it.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.change.detect import (
    MOVED,
    REMOVED,
    Change,
    detect_changes,
    promote_contents,
    reidentify,
    rename,
    same_kind,
)
from dovsg.change.detect import _cos as feature_cosine
from dovsg.change.reloc_index import concat_databases, describe_keyframes
from dovsg.change.removal import (
    RemovalOutcome,
    RemovalThresholds,
    remove_obsolete,
    seen_empty_before,
)
from dovsg.change.report import change_report
from dovsg.config import ChangeConfig, Config
from dovsg.errors import DatasetError, DovsgError
from dovsg.geometry.voxels import sorted_lookup
from dovsg.graph import changed_object_ids, update_graph
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.fusion import absorb
from dovsg.mapping.mapper import Mapper
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.perception.base import Detection
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)

FramePerception = Callable[[RGBDFrame], list[Detection]]
RELOC_EXTRA = "reloc"


class UpdateRefused(DovsgError):
    """The update cannot be applied (relocalisation failed); the memory was not touched."""

    def __init__(self, message: str, report: dict[str, Any]) -> None:
        super().__init__(message)
        self.report = report


def copy_objects(objects: ObjectMap) -> ObjectMap:
    """A map whose objects can be fused into without touching ``objects`` (voxels are immutable)."""
    out = ObjectMap(next_index=objects.next_index)
    for o in objects:
        out.add(replace(o, label_votes=dict(o.label_votes), meta=dict(o.meta)))
    return out


@dataclass
class ObjectUpdate:
    objects: ObjectMap
    changes: list[Change]
    removal: RemovalOutcome
    changed_ids: set[str]
    created: list[str] = field(default_factory=list)
    reidentified: dict[str, str] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)


def update_objects(
    objects: ObjectMap,
    views: Sequence[RGBDFrame],
    perceive: FramePerception | Sequence[FramePerception],
    cfg: Config,
    held: Sequence[MapObject] = (),
    keyframes: Sequence[RGBDFrame] = (),
) -> ObjectUpdate:
    """Steps 11-12 and the change list on posed ``views`` (``objects`` is not modified).

    ``perceive`` is one callable or one per view. ``held`` are objects kept aside (picked up or
    placed by the robot): they may be re-identified like removed ones. ``keyframes`` (the stored
    views, posed) tell an object that appeared (they saw through its place) from one that was
    only found now; without them every new object counts as appeared.
    """
    per_view = list(perceive) if isinstance(perceive, Sequence) else [perceive] * len(views)
    if len(per_view) != len(views):
        raise ValueError(f"{len(per_view)} perception callables for {len(views)} views")
    t0 = time.perf_counter()
    removal = remove_obsolete(objects, views, cfg)
    t1 = time.perf_counter()
    # a robot stop sees changed objects farther away than the hand-held scan did
    lift_cfg = replace(
        cfg,
        scan=replace(cfg.scan, depth_max_m=max(cfg.scan.depth_max_m, cfg.change.lift_depth_max_m)),
    )
    # only objects within reach of the views can take a detection or merge with a new object:
    # the mapper works on those, so fusion costs what the stop saw, not the map size (ours)
    local, far = split_local(removal.objects, views, lift_cfg)
    local_before = set(local.ids())
    mapper = Mapper(lift_cfg, object_map=local, expected_frames=len(views))
    before = set(mapper.map.ids()) | set(far.ids())
    t_perc = 0.0
    for view, det_fn in zip(views, per_view, strict=True):
        tp = time.perf_counter()
        dets = det_fn(view)
        t_perc += time.perf_counter() - tp
        mapper.integrate(view, dets)
    new_map, _ = mapper.finalize(cfg.change.min_detections_new)
    restore_merged(new_map, local_before, removal.objects)
    for obj in far:
        new_map.add(obj)
    t2 = time.perf_counter()
    created = [oid for oid in new_map.ids() if oid not in before]
    created = [c for c in created if not absorb_duplicate(new_map, c, before, cfg)]
    created = merge_new_duplicates(new_map, created, cfg)
    lost = [o for o in objects if o.id not in new_map]
    lost += [h for h in held if h.id not in new_map and h.id not in objects]
    renames = reidentify(lost, [new_map[c] for c in created], cfg.change)
    created = [c for c in created if c in renames or not absorb_resighted(new_map, c, before, cfg)]
    # how much of each new object's place the stored views saw empty: an object there now
    # appeared; one whose place no stored view saw was only found (no evidence of a change)
    th = RemovalThresholds.of(cfg)
    pending = [c for c in created if c not in renames]
    share_empty = seen_empty_shares(new_map, pending, keyframes, th) if keyframes else {}
    appeared = [
        c for c in pending if share_empty.get(c, 1.0) >= cfg.change.appeared_seen_empty_fraction
    ]
    # an object that lost part of its voxels with a new one of its kind beside it moved in
    # part (an opened drawer's front): the new piece joins it (ours)
    for cid in join_partly_moved(new_map, objects, appeared, removal, cfg):
        created.remove(cid)
        appeared.remove(cid)
    # a large move leaves the old place out of the new views, so the old copy is neither seen
    # through nor re-observed: an unobserved object of the same kind may have moved to a place
    # the stored views saw empty (ours; stricter features, unless no other object in the map
    # has its label). An object whose surface the views measure in place has not moved.
    unseen = [
        o
        for o in objects
        if o.id in new_map
        and new_map[o.id].n_detections == o.n_detections
        and not o.is_part
        and _extent(o) <= cfg.change.reid_unseen_max_extent_m
    ]
    if unseen:
        in_place = observed_in_place_shares(unseen, views, cfg.change.in_place_tolerance_m)
        unseen = [o for o in unseen if in_place[o.id] < cfg.change.reid_unseen_max_in_place]
    label_count = Counter(o.label for o in objects)
    for group, cosine in (
        (unseen, cfg.change.reid_unseen_visual_min),
        ([o for o in unseen if label_count[o.label] == 1], cfg.change.reid_unique_visual_min),
    ):
        rest = [new_map[c] for c in appeared if c not in renames and c in new_map]
        free = [o for o in group if o.id in new_map]
        strict = replace(cfg.change, reid_visual_min=cosine)
        for new_id, old_id in reidentify(free, rest, strict).items():
            new_map.remove(old_id)  # the stale copy at the old place
            renames[new_id] = old_id
    rename(new_map, renames)
    old_with_held = copy_objects(objects)
    for h in held:
        if h.id not in old_with_held:
            old_with_held.add(h)
    found_only = set()
    for cid in (c for c in created if c not in renames):
        if cid in share_empty:
            new_map[cid].meta["seen_empty_before"] = round(share_empty[cid], 3)
            if share_empty[cid] < cfg.change.appeared_seen_empty_fraction:
                found_only.add(cid)
    changes = detect_changes(
        old_with_held,
        new_map,
        removal.voxels_removed,
        set(renames.values()),
        cfg.change,
        found_only,
    )
    changes = [drop_old_place(new_map, objects, c) for c in changes]
    t3 = time.perf_counter()
    return ObjectUpdate(
        new_map,
        changes,
        removal,
        changed_object_ids(objects, new_map),
        [renames.get(c, c) for c in created],
        {v: k for k, v in renames.items()},
        {
            "removal": t1 - t0,
            "perception": t_perc,
            "fusion": t2 - t1 - t_perc,
            "changes": t3 - t2,
        },
    )


def seen_empty_shares(
    objects: ObjectMap, ids: Sequence[str], keyframes: Sequence[RGBDFrame], th: RemovalThresholds
) -> dict[str, float]:
    """Share of each object's voxels that some stored view saw through (one backwards pass
    over the keyframes for all of them)."""
    ids = [c for c in ids if c in objects and len(objects[c].voxels)]
    if not ids:
        return {}
    vox = [objects[c].voxels for c in ids]
    seen = seen_empty_before(
        np.concatenate([v.centres() for v in vox]),
        np.concatenate([v.colours for v in vox]),
        keyframes,
        th,
    )
    starts = np.cumsum([0] + [len(v) for v in vox])
    return {c: float(seen[starts[k] : starts[k + 1]].mean()) for k, c in enumerate(ids)}


def observed_in_place_shares(
    objects: Sequence[MapObject], views: Sequence[RGBDFrame], tolerance_m: float
) -> dict[str, float]:
    """Share of each object's voxels whose surface some view measures where it is (inside
    the image, valid depth within ``tolerance_m`` of the voxel's): such an object is still
    there, whether or not a detection associated with it."""
    from dovsg.geometry.camera import project

    if not objects:
        return {}
    centres = np.concatenate([o.voxels.centres() for o in objects])
    hit = np.zeros(len(centres), dtype=bool)
    for v in views:
        if v.pose is None:
            continue
        uv, z, inside = project(centres, v.intrinsics, v.pose)
        idx = np.flatnonzero(inside)
        u = np.clip(np.rint(uv[idx, 0]).astype(np.int64), 0, v.intrinsics.width - 1)
        w = np.clip(np.rint(uv[idx, 1]).astype(np.int64), 0, v.intrinsics.height - 1)
        d = np.asarray(v.depth, dtype=np.float64)[w, u]
        ok = (d > 0) & (np.abs(d - z[idx]) <= tolerance_m) & ~v.excluded_mask[w, u]
        hit[idx[ok]] = True
    starts = np.cumsum([0] + [len(o.voxels) for o in objects])
    return {
        o.id: float(hit[starts[k] : starts[k + 1]].mean()) if len(o.voxels) else 0.0
        for k, o in enumerate(objects)
    }


def join_partly_moved(
    new_map: ObjectMap,
    old: ObjectMap,
    candidates: Sequence[str],
    removal: RemovalOutcome,
    cfg: Config,
) -> list[str]:
    """New objects folded into a surviving object of their kind that lost part of its voxels
    (ours); returns the folded ids.

    A drawer pulled open leaves its old front seen through, but less than the half that
    deletes the object (its body and sides stay); the front detected 0.3 m out fails
    association and would be reported ``appeared`` beside a drawer ``moved`` by its loss.
    It is that drawer: a candidate within ``change.partial_move_reach_m`` of the box of a
    stored object that lost at least ``change.moved_removed_fraction`` of its voxels, with
    the same kind (label and visual features), joins it.
    """
    c = cfg.change
    partly = [
        new_map[o.id]
        for o in old
        if o.id in new_map
        and o.id not in removal.deleted
        and removal.voxels_removed.get(o.id, 0) >= c.moved_removed_fraction * max(len(o.voxels), 1)
    ]
    folded = []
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
            folded.append(cid)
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


def absorb_duplicate(objects: ObjectMap, oid: str, existing: set[str], cfg: Config) -> bool:
    """Fold a new object into an existing one of the same label it overlaps (ours).

    The robot's views come from other heights and angles than the scan's, so a re-observed
    object sometimes fails association and starts a duplicate; one that lies on (within
    ``change.duplicate_radius_vox`` of) an existing same-label object's voxels is that object.
    Labels of one kind count as the same (:func:`same_label_kind`); any label does when the
    new object lies mostly (``change.in_place_fold_share``) on a small stored object that is
    still there: two objects cannot fill one place, it is the same one under another label (a
    tangerine the scan labelled orange; the two names' text cosine is 0.4).
    """
    new = objects[oid]
    lo, hi = new.voxels.bounds()
    c = cfg.change
    pad = c.duplicate_radius_vox * new.voxels.size
    best, best_share = None, c.duplicate_overlap
    for other in objects:
        if other.id not in existing or not len(other.voxels):
            continue
        kind = same_label_kind(other, new, c)
        small = other.is_part == new.is_part and _extent(other) <= c.reid_unseen_max_extent_m
        if not kind and not small:
            continue
        olo, ohi = other.voxels.bounds()
        if np.any(olo > hi + pad) or np.any(ohi < lo - pad):
            continue
        share = float(new.voxels.has_neighbour(other.voxels, c.duplicate_radius_vox).mean())
        if not kind and share < c.in_place_fold_share:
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
        lo, hi = new.voxels.bounds()
        pad = radius * new.voxels.size
        best, best_share = None, need
        for other_id in order[k + 1 :]:
            if other_id not in objects:
                continue
            other = objects[other_id]
            if other.label != new.label or not len(other.voxels):
                continue
            olo, ohi = other.voxels.bounds()
            if np.any(olo > hi + pad) or np.any(ohi < lo - pad):
                continue
            share = float(new.voxels.has_neighbour(other.voxels, radius).mean())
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
    pts = new.voxels.centres()
    margin = cfg.change.resight_box_margin_m
    best, best_share = None, cfg.change.resight_box_share
    for other in objects:
        if other.id not in existing or not len(other.voxels):
            continue
        if same_kind(other, new, replace(cfg.change, reid_visual_min=-1.0)) is None:
            continue
        lo, hi = other.voxels.bounds()
        share = float(np.all((pts >= lo - margin) & (pts <= hi + margin), axis=1).mean())
        if share >= best_share:
            best, best_share = other, share
    if best is None:
        return False
    absorb(best, objects.remove(oid))
    return True


def carry_parts(
    changes: list[Change], objects: ObjectMap, old: ObjectMap, graph: SceneGraph
) -> list[Change]:
    """A part reported removed whose owner moved moved with it (ours: a drawer's handle).

    The handle's old voxels are seen through when the drawer opens, but the handle is too
    small to be re-detected reliably; it keeps its id and follows its owner's translation
    (the owner's centroid shift, an estimate: only the owner's observed side is kept).
    """
    moved = {c.object: c for c in changes if c.kind == MOVED}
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
            or owner.old_centroid is None
            or owner.new_centroid is None
        ):
            out.append(c)
            continue
        move = np.eye(4)
        move[:3, 3] = np.subtract(owner.new_centroid, owner.old_centroid)
        carried = replace(part, voxels=part.voxels.transformed(move), meta=dict(part.meta))
        objects.add(carried)
        out.append(
            replace(
                c,
                kind=MOVED,
                new_centroid=carried.centroid().tolist(),
                evidence={**c.evidence, "carried_by": owner.object},
            )
        )
    return out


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


# ---- observation folders ----------------------------------------------------------------
def observation_folders(obs_dir: str | Path) -> list[Path]:
    """``obs_dir`` itself when it is a scan folder, else its scan sub-folders (sorted)."""
    root = Path(obs_dir)
    if (root / "scan.json").is_file():
        return [root]
    if not root.is_dir():
        raise DatasetError(root, "no such observation folder")
    subs = sorted(p for p in root.iterdir() if (p / "scan.json").is_file())
    if not subs:
        raise DatasetError(root, "neither an observation folder (scan.json) nor a folder of them")
    return subs


@dataclass
class Observation:
    """One stop's views (poses stripped: they come from relocalisation) and its perception."""

    folder: Path
    views: list[RGBDFrame]
    perceive: FramePerception | None


def read_observations(
    obs_dir: str | Path, cfg: Config, perception: str | None = "oracle"
) -> list[Observation]:
    from dovsg.io import open_dataset
    from dovsg.mapping.run import build_perception

    out = []
    for folder in observation_folders(obs_dir):
        reader = open_dataset(folder)
        views = [reader.frame(i).with_pose(None) for i in range(len(reader))]
        if not views:
            raise DatasetError(folder, "the observation holds no views")
        perceive = None if perception is None else build_perception(perception, reader, cfg)
        out.append(Observation(folder, views, perceive))
    return out


def relocalise_observations(
    observations: Sequence[Observation], relocaliser: Any
) -> tuple[list[RGBDFrame], list[dict[str, Any]], str | None]:
    """Posed views of every observation, the relocalisation summaries, and the first failure."""
    posed: list[RGBDFrame] = []
    summaries = []
    failure = None
    for obs in observations:
        res = relocaliser.relocalise(obs.views)
        summary = {"observation": obs.folder.name, **res.to_dict()}
        summaries.append(summary)
        if not res.ok:
            failure = failure or (
                f"{obs.folder}: relocalisation failed ({res.failure.reason.value}: "
                f"{res.failure.message})"
            )
            continue
        posed += [v.with_pose(p) for v, p in zip(obs.views, res.camera_poses, strict=True)]
    return posed, summaries, failure


def reloc_summary(summaries: list[dict[str, Any]]) -> dict[str, Any]:
    """The change report's ``relocalisation`` entry: ok, worst fitness/rmse, per observation."""
    ok = all(s.get("ok") for s in summaries)
    fit = [s["fitness"] for s in summaries if "fitness" in s]
    rmse = [s["rmse"] for s in summaries if "rmse" in s]
    return {
        "ok": ok,
        "fitness": min(fit) if fit else None,
        "rmse": max(rmse) if rmse else None,
        "observations": summaries,
    }


# ---- the memory -------------------------------------------------------------------------
def reloc_parts(extras: dict[str, Any]) -> list[str]:
    """Names of the per-update index parts (``reloc.<version>``), in version order."""
    pre = RELOC_EXTRA + "."
    names = [k for k in extras if k.startswith(pre) and k[len(pre) :].isdigit()]
    return sorted(names, key=lambda k: int(k[len(pre) :]))


def relocaliser_for(snapshot: Any, cfg: Config) -> Any:
    """The stored keyframe database, with every update's part appended (built from the
    keyframes when the memory has none)."""
    from dovsg.slam.reloc import FeatureRelocaliser, KeyframeDatabase

    extra = snapshot.extras.get(RELOC_EXTRA)
    if extra is None and not snapshot.keyframes:
        return NoKeyframes()
    if extra is not None:
        # the memory loads extras read-only: the database can view them without a copy
        db = KeyframeDatabase.from_arrays(*extra, copy=False)
        parts = [
            KeyframeDatabase.from_arrays(*snapshot.extras[k], copy=False)
            for k in reloc_parts(snapshot.extras)
        ]
        db = concat_databases(db, parts)
    else:
        frames = [k.to_frame(i) for i, k in enumerate(snapshot.keyframes)]
        db = KeyframeDatabase.build(frames, cfg.reloc)
    return FeatureRelocaliser(db, stop_reloc_config(cfg))


def stop_reloc_config(cfg: Config) -> Any:
    """``cfg.reloc`` with the update's ICP fitness threshold (``change.reloc_min_icp_fitness``)."""
    return replace(cfg.reloc, min_icp_fitness=cfg.change.reloc_min_icp_fitness)


def _base_of(db: Any, n: int) -> Any:
    """``db`` itself (built from all ``n`` stored keyframes), checked."""
    if len(db) != n:
        raise DovsgError(f"relocalisation index holds {len(db)} keyframes, the memory {n}")
    return db


class NoKeyframes:
    """The relocaliser of a memory without keyframes: every observation is refused."""

    def relocalise(self, views: Sequence[RGBDFrame], prior: Any = None) -> Any:
        from dovsg.slam.reloc import FailureReason, RelocResult

        return RelocResult.failed(FailureReason.EMPTY_MEMORY, "the memory holds no keyframes")


@dataclass
class MemoryUpdate:
    version_from: int
    version_to: int
    report: dict[str, Any]
    update: ObjectUpdate
    graph: SceneGraph
    seconds: dict[str, float]
    relocaliser: Any = None
    """The relocaliser over the extended index (the next update's), or None."""


@dataclass
class PlannedUpdate:
    """Everything an update computes before anything is written."""

    update: ObjectUpdate
    graph: SceneGraph
    report: dict[str, Any]
    posed: list[RGBDFrame]
    still_held: dict[str, MapObject]
    seconds: dict[str, float]


def plan_update(
    objects: ObjectMap,
    graph: SceneGraph,
    version_from: int,
    observations: Sequence[Observation],
    relocaliser: Any,
    cfg: Config,
    stored_views: Sequence[RGBDFrame] = (),
    held: dict[str, MapObject] | None = None,
) -> PlannedUpdate:
    """Relocalise, update the objects and the graph, build the report (nothing is written).

    Raises :class:`UpdateRefused` when any observation fails to relocalise.
    """
    held = held or {}
    t0 = time.perf_counter()
    posed, summaries, failure = relocalise_observations(observations, relocaliser)
    t_reloc = time.perf_counter()
    if failure is not None:
        report = change_report(version_from, None, [], reloc_summary(summaries), SceneGraph())
        raise UpdateRefused(f"update refused, memory unchanged: {failure}", report)
    perceivers: list[FramePerception] = []
    for obs in observations:
        if obs.perceive is None:
            raise DovsgError(f"{obs.folder}: no perception back end for the update")
        perceivers += [obs.perceive] * len(obs.views)
    upd = update_objects(
        objects, posed, perceivers, cfg, held=list(held.values()), keyframes=stored_views
    )
    upd.changes = carry_parts(upd.changes, upd.objects, objects, graph)
    upd.changed_ids = changed_object_ids(objects, upd.objects)
    version = version_from + 1
    t_map = time.perf_counter()
    new_graph = update_graph(graph, upd.objects, upd.changed_ids, cfg, version=version)
    t_graph = time.perf_counter()
    upd.changes = promote_contents(upd.changes, new_graph)
    report = change_report(
        version_from, version, upd.changes, reloc_summary(summaries), new_graph, graph
    )
    still_held = {k: v for k, v in held.items() if k not in upd.objects}
    seconds = {
        "relocalisation": t_reloc - t0,
        **upd.seconds,
        "graph": t_graph - t_map,
    }
    return PlannedUpdate(upd, new_graph, report, posed, still_held, seconds)


def update_memory(
    memory: str | Path,
    obs_dir: str | Path,
    cfg: Config,
    perception: str = "oracle",
    relocaliser: Any = None,
) -> MemoryUpdate:
    """``dovsg update``: a new memory version from one observation folder (or a folder of them).

    Raises :class:`UpdateRefused` (memory untouched) when any observation fails to relocalise.
    """
    from dovsg.change.held import HELD_EXTRA, encode_held, held_objects
    from dovsg.memory import MemoryStore
    from dovsg.memory.codec import Keyframe

    t0 = time.perf_counter()
    store = MemoryStore(memory)
    snap = store.load()
    if snap.version is None:
        raise DovsgError(f"{memory}: the memory holds no version")
    observations = read_observations(obs_dir, cfg, perception)
    t_read = time.perf_counter()
    reloc = relocaliser if relocaliser is not None else relocaliser_for(snap, cfg)
    t_db = time.perf_counter()
    held = held_objects(snap)
    plan = plan_update(
        snap.objects,
        snap.graph,
        snap.version,
        observations,
        reloc,
        cfg,
        [k.to_frame(i) for i, k in enumerate(snap.keyframes)],
        held,
    )
    t_plan = time.perf_counter()
    version = snap.version + 1
    extras = dict(snap.extras)
    if len(plan.still_held) < len(held):  # placed objects seen again return to the map
        extras.pop(HELD_EXTRA, None)
        if plan.still_held:
            extras[HELD_EXTRA] = encode_held(plan.still_held)
    new_keyframes = [
        replace(Keyframe.from_frame(v), id=f"v{version}-{v.observation_id or 'obs'}-{v.frame_id}")
        for v in plan.posed
    ]
    keyframes = list(snap.keyframes) + new_keyframes
    db = getattr(reloc, "database", None)
    next_reloc = None
    if db is not None:  # the next relocalisation must be able to match the new views
        from dovsg.slam.reloc import FeatureRelocaliser

        part = describe_keyframes(db, plan.posed, cfg.reloc, [k.id for k in new_keyframes])
        if part is not None:
            if RELOC_EXTRA not in extras:  # the index was built from the keyframes just now
                extras[RELOC_EXTRA] = _base_of(db, len(snap.keyframes)).to_arrays()
            extras[f"{RELOC_EXTRA}.{version}"] = part.to_arrays()
            db = concat_databases(db, [part])
        next_reloc = FeatureRelocaliser(db, stop_reloc_config(cfg))
    t_index = time.perf_counter()
    snap_new = replace(
        snap,
        objects=plan.update.objects,
        graph=plan.graph,
        keyframes=keyframes,
        extras=extras,
        version=None,
    )
    got = store.commit(snap_new, f"update from {Path(obs_dir)}", plan.report)
    t_commit = time.perf_counter()
    if got != version:  # another writer came first: the report names the real versions
        plan.report["version_to"] = got
    seconds = {
        "read": t_read - t0,
        "reloc_database": t_db - t_read,
        **plan.seconds,
        "reloc_index": t_index - t_plan,
        "commit": t_commit - t_index,
        "total": t_commit - t0,
    }
    return MemoryUpdate(
        snap.version, got, plan.report, plan.update, plan.graph, seconds, next_reloc
    )


def floats(a: Any) -> list[float]:
    return [float(x) for x in np.asarray(a).reshape(-1)]


__all__ = [
    "MemoryUpdate",
    "ObjectUpdate",
    "Observation",
    "PlannedUpdate",
    "UpdateRefused",
    "copy_objects",
    "observation_folders",
    "plan_update",
    "read_observations",
    "relocalise_observations",
    "update_memory",
    "update_objects",
]
