"""Scene change detection accuracy (SCDA) against the simulator's change ground truth.

Map objects are matched to simulator instances by voxel overlap, never by ids: the ground-truth
voxels of each instance are the back-projected pixels of its instance masks (scan frames for
the state before, observation views with their true poses for the state after). A reported
change counts for a ground-truth change when its object matches the same instance and the kind
agrees (``moved``, ``appeared``, ``removed``; side effects such as a drawer's contents are
ground-truth changes of their own). Reported changes that match no ground-truth change are
false changes.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dovsg.geometry.camera import backproject, sample_views
from dovsg.geometry.voxels import VoxelSet, point_keys
from dovsg.mapping.objects import ObjectMap
from dovsg.types import RGBDFrame


def instance_voxels(
    frames: Iterable[RGBDFrame],
    masks: Iterable[np.ndarray],
    names: dict[int, str],
    size: float,
    depth_max: float = 4.0,
) -> dict[str, VoxelSet]:
    """Ground-truth voxels per instance name from posed frames and their instance-id masks."""
    keys, owners = [], []
    for frame, mask in zip(frames, masks, strict=True):
        if frame.pose is None:
            continue
        m = np.asarray(mask)
        valid = (m > 0) & (frame.depth > 0) & (frame.depth <= depth_max)
        pts, flat = backproject(frame.depth, frame.intrinsics, mask=valid, pose=frame.pose)
        keys.append(point_keys(pts, size))
        owners.append(m.reshape(-1)[flat].astype(np.int64))
    if not keys:
        return {}
    k, o = np.concatenate(keys), np.concatenate(owners)
    out: dict[str, VoxelSet] = {}
    for inst in np.unique(o):
        name = names.get(int(inst))
        if name is None:
            continue
        vs = VoxelSet.from_keys(k[o == inst], size=size)
        out[name] = vs if name not in out else out[name].union(vs)
    return out


def reader_instance_voxels(
    reader: Any,
    indices: Iterable[int],
    size: float,
    frames: Sequence[RGBDFrame] | None = None,
) -> dict[str, VoxelSet]:
    """:func:`instance_voxels` of a simulator scan or observation folder (its frames and
    ground-truth instance masks at ``indices``); ``frames``: those frames, already read."""
    idx = list(indices)
    names = {int(k): str(v["id"]) for k, v in reader.gt_instances.items()}
    views = frames if frames is not None else (reader.frame(i) for i in idx)
    return instance_voxels(views, (reader.gt_instance_mask(i) for i in idx), names, size)


def match_objects(
    objects: ObjectMap,
    truth: dict[str, VoxelSet],
    min_overlap: float = 0.3,
    prefer_exact: bool = False,
    neighbour_weight: float = 1.0,
) -> dict[str, str]:
    """Map object id -> instance name with the largest share of the object's voxels within one
    voxel of the instance's voxels (at least ``min_overlap``).

    ``prefer_exact`` ranks the eligible instances by the share of the object's voxels *in* the
    instance's plus ``neighbour_weight`` x the share within one voxel: a handle on a drawer's
    front lies within one voxel of the drawer (0.93) as much as of itself (0.91), but in
    itself (0.76) twice as much (0.42). With the weight 1 a pen lying in an opened drawer
    went to the drawer (within a voxel 1.0 vs 0.89, in it 0.47 vs 0.55): a weight below 1
    lets the direct overlap decide and the one-voxel share only break near-ties."""
    boxes = {n: v.bounds() for n, v in truth.items() if len(v)}
    out: dict[str, str] = {}
    for obj in objects:
        if not len(obj.voxels):
            continue
        lo, hi = obj.voxels.bounds()
        best, best_rank = None, -1.0
        for name, (tlo, thi) in boxes.items():
            if np.any(tlo > hi + 0.02) or np.any(thi < lo - 0.02):
                continue
            share = float(obj.voxels.has_neighbour(truth[name]).mean())
            if share < min_overlap:
                continue
            rank = share
            if prefer_exact:
                exact = float(np.isin(obj.voxels.keys, truth[name].keys).mean())
                rank = exact + neighbour_weight * share
            if rank >= best_rank:
                best, best_rank = name, rank
        if best is not None:
            out[obj.id] = best
    return out


@dataclass
class UpdateScore:
    truth: list[tuple[str, str]]
    detected: list[tuple[str, str]] = field(default_factory=list)
    false: list[dict[str, Any]] = field(default_factory=list)

    @property
    def missed(self) -> list[tuple[str, str]]:
        return [t for t in self.truth if t not in self.detected]

    def to_dict(self) -> dict[str, Any]:
        return {
            "truth": [list(t) for t in self.truth],
            "detected": [list(t) for t in self.detected],
            "missed": [list(t) for t in self.missed],
            "false": self.false,
        }


def score_update(
    reported: Sequence[dict[str, Any]],
    truth: Sequence[dict[str, Any]],
    old_match: dict[str, str],
    new_match: dict[str, str],
    one_to_one: bool = False,
) -> UpdateScore:
    """Compare a change report's ``changes`` with a ``change.json`` list.

    A report's candidates are the instance its voxels match after the update (not for
    ``removed``) and before it. Reports and ground-truth changes are paired one to one by a
    maximum matching over those candidates: a carried handle whose new voxels lie on its
    drawer's still counts for the handle when the drawer has its own report. A report with a
    candidate that another report already holds repeats a detected change (neither detected
    again nor false); one without any candidate is false. ``one_to_one=False`` (the default,
    which the long-term and demo scoring use) is the first-candidate rule: each report takes its
    first candidate, even one already detected.
    """
    gt = [(str(t["object"]), str(t["kind"])) for t in truth]
    score = UpdateScore(gt)
    gt_set = set(gt)
    cands_of: list[list[tuple[str, str]]] = []
    for c in reported:
        oid, kind = c["object"], c["kind"]
        names = (
            [old_match.get(oid)] if kind == "removed" else [new_match.get(oid), old_match.get(oid)]
        )
        cands = [(n, kind) for n in names if n is not None and (n, kind) in gt_set]
        cands_of.append(list(dict.fromkeys(cands)))
    holder: dict[tuple[str, str], int] = {}
    if one_to_one:

        def augment(i: int, seen: set[tuple[str, str]]) -> bool:
            for t in cands_of[i]:
                if t in seen:
                    continue
                seen.add(t)
                if t not in holder or augment(holder[t], seen):
                    holder[t] = i
                    return True
            return False

        for i in range(len(reported)):
            augment(i, set())
    else:
        for i, cands in enumerate(cands_of):
            if cands and cands[0] not in holder:
                holder[cands[0]] = i
    by_report = {i: t for t, i in holder.items()}
    for i, c in enumerate(reported):
        if i in by_report:
            score.detected.append(by_report[i])
        elif not cands_of[i]:
            names = [new_match.get(c["object"]), old_match.get(c["object"])]
            if c["kind"] == "removed":
                names = names[1:]
            score.false.append(
                {
                    "object": c["object"],
                    "label": c.get("label"),
                    "kind": c["kind"],
                    "instance": next((n for n in names if n), None),
                }
            )
    return score


def truth_for_memory(truth: Sequence[dict[str, Any]], mapped: set[str]) -> list[dict[str, Any]]:
    """The ground-truth changes as the memory can know them (``mapped``: the instances some
    object of the initial map matched).

    A move of an instance the initial map does not hold (never mapped from the scan) is an
    appearance for the memory: it has no old copy to move, and "appeared" at the new place is
    the right report. A removal of such an instance is nothing it could report. Relabelled
    entries keep the scene's kind as ``kind_in_scene``. (The long-term benchmark draws its
    moved objects among the mapped ones, so there the two truths agree.)
    """
    out: list[dict[str, Any]] = []
    for t in truth:
        if str(t["object"]) in mapped or t["kind"] == "appeared":
            out.append(dict(t))
        elif t["kind"] == "moved":
            out.append({**t, "kind": "appeared", "kind_in_scene": "moved"})
    return out


def unobserved_changes(
    truth: Sequence[dict[str, Any]],
    seen_now: dict[str, VoxelSet],
    before: dict[str, VoxelSet],
    views: Sequence[RGBDFrame],
    min_seen_through: float = 0.1,
    gap_m: float = 0.02,
) -> list[tuple[str, str]]:
    """The ground-truth changes that no view of the update shows (ours).

    A change is shown when its instance is in some view's instance mask (``seen_now``: the
    views' instance voxels), or, for a removal or a move, when the views (true poses) see
    through at least ``min_seen_through`` of its old voxels (``before``: the scan's), i.e.
    measure depth more than ``gap_m`` behind them. A cup left inside a drawer pulled 0.3 m is
    an appearance in the simulator's truth (the drawer's contents) that no view of the stop
    can show, whatever the method.
    """
    out: list[tuple[str, str]] = []
    for t in truth:
        name, kind = str(t["object"]), str(t["kind"])
        if len(seen_now.get(name, ())):
            continue
        old = before.get(name)
        if kind != "appeared" and old is not None and len(old):
            centres = old.centres()
            through = np.zeros(len(centres), dtype=bool)
            for _, i, _, _, z, d in sample_views(centres, views):
                through[i[(d > 0) & (d > z + gap_m)]] = True
            if through.mean() >= min_seen_through:
                continue
        out.append((name, kind))
    return out


def observed_score(score: UpdateScore, unobserved: Sequence[tuple[str, str]]) -> UpdateScore:
    """``score`` over the changes the views show (false changes unchanged)."""
    hidden = set(unobserved)
    return UpdateScore(
        [t for t in score.truth if t not in hidden],
        [t for t in score.detected if t not in hidden],
        list(score.false),
    )


def scda(scores: Sequence[UpdateScore]) -> dict[str, Any]:
    """Share of ground-truth changes detected, and false changes per update."""
    n_truth = sum(len(s.truth) for s in scores)
    n_hit = sum(len(s.detected) for s in scores)
    n_false = sum(len(s.false) for s in scores)
    return {
        "scda": n_hit / n_truth if n_truth else None,
        "truth_changes": n_truth,
        "detected": n_hit,
        "false_changes_per_update": n_false / len(scores) if scores else None,
        "updates": len(scores),
    }


__all__ = [
    "UpdateScore",
    "instance_voxels",
    "match_objects",
    "observed_score",
    "reader_instance_voxels",
    "scda",
    "score_update",
    "truth_for_memory",
    "unobserved_changes",
]
