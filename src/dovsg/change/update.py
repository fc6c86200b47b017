"""The local memory update (method steps 10-13) for one observation folder.

relocalise every observation (refuse on any failure: nothing is written) -> remove obsolete
voxels -> perception on the new views only -> fuse into the existing objects (new objects need
``change.min_detections_new`` detections) -> re-identify moved objects -> the changed-object
set -> local scene-graph update -> a new memory version holding the new views as keyframes and
the change report.

:func:`update_objects` is the pure part (posed views + a perception callable in, new map and
change list out); :func:`update_memory` adds the store and relocalisation around it. The object
rules it applies live in :mod:`dovsg.change.update_rules`; reading and relocalising the
observation folders in :mod:`dovsg.change.observations`.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.change.detect import (
    MOVED,
    Change,
    detect_changes,
    promote_contents,
    reidentify,
    rename,
)
from dovsg.change.minor_moves import moved_copies, undo_coherent_nudges
from dovsg.change.observations import (
    RELOC_EXTRA,
    FramePerception,
    Observation,
    _base_of,
    observation_folders,
    read_observations,
    reloc_summary,
    relocalise_observations,
    relocaliser_for,
    stop_reloc_config,
)
from dovsg.change.part_motion import carry_parts
from dovsg.change.pose_check import coherent_motion, from_odometry, poorly_fitted, refine_stops
from dovsg.change.reid_pairs import (
    found_elsewhere,
    pair_lone_kinds,
    partly_gone,
    reidentify_slid_parts,
)
from dovsg.change.reloc_index import concat_databases, describe_keyframes
from dovsg.change.removal import (
    RemovalOutcome,
    RemovalThresholds,
    remove_obsolete,
)
from dovsg.change.report import change_report
from dovsg.change.thin_objects import appeared_surface_shares, left_surface_shares
from dovsg.change.update_rules import (
    _extent,
    absorb_duplicate,
    absorb_resighted,
    drop_old_place,
    fold_fragments,
    fold_furniture_pieces,
    join_partly_moved,
    keep_measured_in_place,
    merge_new_duplicates,
    observed_in_place_shares,
    restore_merged,
    seen_empty_shares,
    split_local,
)
from dovsg.config import Config
from dovsg.errors import DovsgError
from dovsg.graph import changed_object_ids, update_graph
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.mapper import Mapper
from dovsg.mapping.objects import MapObject, ObjectMap
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)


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
    mapper = Mapper(lift_cfg, object_map=local, expected_frames=len(views), present_first=True)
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
    # a stored object the views saw through in part and did not re-detect is not confirmed
    # where it was: what the views found on or beside it is not that object seen again (no
    # fold), it may be where it went (re-identified below; ours, see partly_gone)
    th = RemovalThresholds.of(cfg)
    # a thin stored object is never seen through when it leaves: the views show the surface
    # it lay on in its place (ours, see left_surface_shares)
    other_now = left_surface_shares(objects, local_before, new_map, created, views, th, cfg)
    leaving = {o.id for o in partly_gone(objects, new_map, removal, cfg.change, other_now)}
    confirmed = before - leaving
    created = [c for c in created if not absorb_duplicate(new_map, c, confirmed, cfg)]
    created = merge_new_duplicates(new_map, created, cfg)
    # a new object touching a stored one of its kind that the views saw leave is that object
    # moved a few centimetres (ours, see moved_copies)
    nudged = moved_copies(new_map, created, objects, removal, views, cfg)
    lost = [o for o in objects if o.id not in new_map and o.id not in nudged.values()]
    lost += [h for h in held if h.id not in new_map and h.id not in objects]
    renames = reidentify(lost, [new_map[c] for c in created if c not in nudged], cfg.change)
    renames.update(nudged)
    slid = reidentify_slid_parts(
        [o for o in lost if o.id not in renames.values()],
        [new_map[c] for c in created if c not in renames],
        cfg.change,
    )
    renames.update(slid)
    created = [
        c for c in created if c in renames or not absorb_resighted(new_map, c, confirmed, cfg)
    ]
    # how much of each new object's place the stored views saw empty: an object there now
    # appeared; one whose place no stored view saw was only found (no evidence of a change)
    pending = [c for c in created if c not in renames]
    share_empty = seen_empty_shares(new_map, pending, keyframes, th) if keyframes else {}
    # a thin thing laid on a surface is never seen through: the stored views saw the surface
    # below in its own colour (ours, see appeared_surface_shares)
    share_other = appeared_surface_shares(
        objects, new_map, pending, share_empty, keyframes, th, cfg
    )
    appeared = [
        c
        for c in pending
        if share_empty.get(c, 1.0) >= cfg.change.appeared_seen_empty_fraction
        or share_other.get(c, 0.0) >= cfg.change.appeared_other_surface_fraction
    ]
    # an object that lost part of its voxels with a new one of its kind beside it moved in
    # part (an opened drawer's front): the new piece joins it (ours)
    joined = join_partly_moved(new_map, objects, appeared, removal, cfg, leaving)
    for cid in joined:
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
    # a small object the views saw through in part but did not re-detect (a banana 44 % seen
    # through, the rest hidden behind its bowl's rim) left in part: it is as lost as a deleted
    # one when a new object of its kind appeared (ours, see partly_gone)
    partly = partly_gone(objects, new_map, removal, cfg.change, other_now)
    for group, cosine, among in (
        # seen through in part: the views saw it leave, so a new object of its kind is where
        # it went whether or not the stored views saw that place empty (a moved copy overlaps
        # the old place)
        (partly, cfg.change.reid_visual_min, pending),
        (unseen, cfg.change.reid_unseen_visual_min, appeared),
        (
            [o for o in unseen if label_count[o.label] == 1],
            cfg.change.reid_unique_visual_min,
            appeared,
        ),
    ):
        rest = [new_map[c] for c in among if c not in renames and c in new_map]
        free = [o for o in group if o.id in new_map]
        strict = replace(cfg.change, reid_visual_min=cosine)
        for new_id, old_id in reidentify(free, rest, strict).items():
            new_map.remove(old_id)  # the stale copy at the old place
            renames[new_id] = old_id
    # an object first mapped now in a place no stored view saw, the same label as a unique
    # unobserved map object and its look (cosine >= reid_unseen_visual_min): that object
    # moved out of the stored views' sight (ours, see found_elsewhere)
    renames.update(
        found_elsewhere(
            [o for o in unseen if label_count[o.label] == 1 and o.id in new_map],
            [
                new_map[c]
                for c in pending
                if c not in renames and c not in appeared and c in new_map
            ],
            new_map,
            removal,
            cfg.change,
        )
    )
    for old_id in set(renames.values()) - {o.id for o in lost}:
        if old_id in new_map:
            new_map.remove(old_id)
    # what is left of the lost objects and the new ones: a lone pair of one kind is one
    # object moved, seen from another side (ours; see pair_lone_kinds)
    paired = set(renames.values())
    lone = pair_lone_kinds(
        [o for o in lost if o.id not in paired and o.id not in new_map]
        + [o for o in partly if o.id not in paired and o.id in new_map],
        [new_map[c] for c in pending if c not in renames and c in new_map],
        cfg.change,
    )
    for old_id in lone.values():
        if old_id in new_map:  # a partly seen-through one: its stale rest goes
            new_map.remove(old_id)
    renames.update(lone)
    # several stored objects found a few centimetres off by one translation: the stop's pose
    # is off, not each object nudged (ours, see undo_coherent_nudges)
    if undo_coherent_nudges(new_map, renames, leaving | set(nudged.values()), objects, cfg):
        created = [c for c in created if c in new_map or c in renames]
    rename(new_map, renames)
    # pieces of a re-identified object under another label (a banana's tip called plantain)
    folded = set(fold_fragments(new_map, created, set(renames.values()), cfg))
    # pieces of stored furniture under a confused name (a drawer's inside called cabinet)
    folded |= set(fold_furniture_pieces(new_map, created, set(objects.ids()), cfg))
    created = [c for c in created if c not in folded]
    # a held object enters the comparison only when the views found it again (placed): one
    # still in the gripper is not gone from the room, and each update while it was carried
    # reported it "removed" once more
    old_with_held = copy_objects(objects)
    for h in held:
        if h.id not in old_with_held and h.id in new_map:
            old_with_held.add(h)
    found_only = set()
    for cid in (c for c in created if c not in renames):
        if cid in share_empty:
            new_map[cid].meta["seen_empty_before"] = round(share_empty[cid], 3)
            if cid in share_other:
                new_map[cid].meta["other_surface_before"] = round(share_other[cid], 3)
            if cid not in appeared:
                found_only.add(cid)
    changes = detect_changes(
        old_with_held,
        new_map,
        removal.voxels_removed,
        set(renames.values()),
        cfg.change,
        found_only,
        joined=set(joined.values()),
    )
    changes = keep_measured_in_place(changes, new_map, objects, views, cfg)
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
    db = getattr(relocaliser, "database", None)
    refine = cfg.change.pose_refine and db is not None
    # a stop relocalisation cannot place, or places where it fits the map poorly, may still
    # be posed from its odometry guess when that fits the map well (ours, see from_odometry)
    fallback = (lambda views: from_odometry(views, db, cfg.change)) if refine else None
    posed, summaries, failure = relocalise_observations(observations, relocaliser, fallback)
    t_reloc = time.perf_counter()
    if failure is not None:
        report = change_report(version_from, None, [], reloc_summary(summaries), SceneGraph())
        raise UpdateRefused(f"update refused, memory unchanged: {failure}", report)
    if refine:
        counts = [len(o.views) for o in observations]
        posed, refined = refine_stops(posed, counts, db, cfg.change)
        for k in poorly_fitted(refined, cfg.change):
            got = from_odometry(observations[k].views, db, cfg.change)
            if got is not None:
                start = sum(counts[:k])
                posed[start : start + counts[k]] = got[0]
                refined[k] = got[1]
        for summary, ref in zip(summaries, refined, strict=True):
            summary["pose_refinement"] = ref
        poor = poorly_fitted(refined, cfg.change)
        if poor:
            reloc = reloc_summary(summaries)
            reloc["ok"] = False
            reloc["pose_check"] = {"poorly_fitted_stops": poor}
            report = change_report(version_from, None, [], reloc, SceneGraph())
            fits = [refined[k].get("fitness_after") for k in poor]
            raise UpdateRefused(
                f"update refused, memory unchanged: stop(s) {poor} fit the map at {fits} < "
                f"{cfg.change.pose_check_min_fitness}: relocalised at a wrong place",
                report,
            )
    t_refine = time.perf_counter()
    perceivers: list[FramePerception] = []
    for obs in observations:
        if obs.perceive is None:
            raise DovsgError(f"{obs.folder}: no perception back end for the update")
        perceivers += [obs.perceive] * len(obs.views)
    upd = update_objects(
        objects, posed, perceivers, cfg, held=list(held.values()), keyframes=stored_views
    )
    upd.changes = carry_parts(upd.changes, upd.objects, objects, graph, cfg=cfg.change)
    rigid = coherent_motion(_independent_moves(upd.changes, graph), cfg.change)
    if rigid is not None:
        reloc = reloc_summary(summaries)
        reloc["ok"] = False
        reloc["pose_check"] = rigid
        report = change_report(version_from, None, [], reloc, SceneGraph())
        raise UpdateRefused(
            f"update refused, memory unchanged: {len(rigid['objects'])} objects moved by one "
            f"rigid transform ({rigid['rotation_deg']} deg, residual <= "
            f"{rigid['max_residual_m']} m): the stop's pose is wrong",
            report,
        )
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
        "pose_refinement": t_refine - t_reloc,
        **upd.seconds,
        "graph": t_graph - t_map,
    }
    return PlannedUpdate(upd, new_graph, report, posed, still_held, seconds)


def _independent_moves(
    changes: Sequence[Change], graph: SceneGraph
) -> list[tuple[str, list[float], list[float]]]:
    """(object, old centroid, new centroid) of the moved objects that did not move with a
    moved parent (contents on a carried tray, a drawer's handle)."""
    moved = {c.object for c in changes if c.kind == MOVED}
    out = []
    for c in changes:
        edge = graph.edges.get(c.object)
        if (
            c.kind != MOVED
            or c.old_centroid is None
            or c.new_centroid is None
            or "carried_by" in c.evidence
            or (edge is not None and edge.parent in moved)
        ):
            continue
        out.append((c.object, list(c.old_centroid), list(c.new_centroid)))
    return out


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
