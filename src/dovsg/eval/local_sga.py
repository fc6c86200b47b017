"""Local scene-graph accuracy (SGA) after a scene change and the memory update (issue 7, item 6).

Our reading of the paper's SGA, which judged the graph of what the new observation showed. Per
trial the *focus* is every ground-truth changed object plus every object whose ground-truth parent
or relation differs between the graphs before and after the change. The trial scores 1 when

- every focus object still in the scene is represented by at least one map object, and the parent
  edge of each such map object maps to the true parent with the true relation;
- every predicted edge whose parent is a focus object's map object is a true edge (a map
  fragment that matches no instance and hangs on a focus object is a wrong edge touching it);
- no map object still represents a focus object that left the scene;

else 0. Map objects are matched to instances by :func:`dovsg.eval.change_detection.match_objects`
(many map fragments may match one instance; an edge to any fragment of the true parent counts).

When the caller passes ``observed`` (the instances with voxels in the truth after the change:
unchanged ones keep their scan voxels, changed ones have what the stop's views saw), a focus
object still in the scene that the new observation did not see at all is not judged on being
mapped (no map object can match an instance without voxels, and the update cannot know where
an object it never saw went); it is listed in ``unobserved``. Edges hanging on the map objects
of the judged focus objects are checked as before.

:func:`score_trial` assembles that truth from a trial's voxels (:func:`sga_truth`) and scores a
trial. A changed instance still in the scene that the stop's views did not see at all keeps its
scan voxels *for matching only*: the map still holds it where it was last seen (a drawer's
handle whose new place faces away from the camera) with its kept edge, and without those voxels
that map object matches nothing, so its edge counted as a wrong edge on its owner, an edge whose
child the ground truth could not name. It stays out of ``observed``, so a map that no longer
holds it is not judged on it. When the instance slid (its true box kept its size between the
graphs: a drawer and its handle pulled out), those scan voxels are moved by its true
translation first (:func:`slid_translations`): the handle is where its drawer took it, so a
map that carried it there matches it, and one that left it at the closed drawer's place holds
a ghost that matches nothing, as it should. (Before, the voxels stayed where they were, which
rewarded the ghost and failed the carried handle.) A turned instance (a door) keeps them in
place.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dovsg.geometry.voxels import VoxelSet
from dovsg.graph.scene_graph import SceneGraph
from dovsg.types import FLOOR_ID


def focus_objects(before: SceneGraph, after: SceneGraph, changed: Iterable[str]) -> set[str]:
    """Changed instances plus every instance whose true parent edge differs before/after."""
    out = {str(c) for c in changed}
    for child, e in after.edges.items():
        old = before.edges.get(child)
        if old is not None and (old.parent, old.relation) != (e.parent, e.relation):
            out.add(child)
    return out


@dataclass
class SgaTrial:
    score: int
    focus: list[str]
    errors: list[dict[str, Any]] = field(default_factory=list)
    unobserved: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "score": self.score,
            "focus": self.focus,
            "errors": self.errors,
            "unobserved": self.unobserved,
        }


def local_sga(
    pred: SceneGraph,
    match: Mapping[str, str],
    before: SceneGraph,
    after: SceneGraph,
    changed: Iterable[str],
    observed: Iterable[str] | None = None,
) -> SgaTrial:
    """Score one updated graph ``pred`` (``match``: map object id -> instance id)."""
    focus = focus_objects(before, after, changed)
    seen = None if observed is None else set(observed)
    to_gt = {**match, FLOOR_ID: FLOOR_ID}
    members: dict[str, list[str]] = {f: [] for f in focus}
    for oid, inst in match.items():
        if inst in members and oid in pred.nodes:
            members[inst].append(oid)
    errors: list[dict[str, Any]] = []
    unobserved: list[str] = []

    def check(child: str, why: str) -> None:
        e = pred.edges.get(child)
        if e is None:
            errors.append({"object": child, "error": "no parent edge", "why": why})
            return
        truth = after.edges.get(to_gt.get(child, ""))
        got = (to_gt.get(e.parent), e.relation.value)
        want = None if truth is None else (truth.parent, truth.relation.value)
        if got != want:
            errors.append(
                {
                    "object": child,
                    "instance": to_gt.get(child),
                    "predicted": [e.parent, to_gt.get(e.parent), e.relation.value],
                    "truth": list(want) if want else None,
                    "why": why,
                }
            )

    for f in sorted(focus):
        if f not in after.nodes:  # it left the scene: nothing may still stand for it
            errors += [{"object": m, "instance": f, "error": "still mapped"} for m in members[f]]
            continue
        if not members[f]:
            if seen is not None and f not in seen:
                unobserved.append(f)
            else:
                errors.append({"instance": f, "error": "not mapped"})
            continue
        for m in members[f]:
            check(m, "focus object")
    ids = {m for ms in members.values() for m in ms}
    for child, e in pred.edges.items():
        if e.parent in ids and to_gt.get(child) not in focus:
            check(child, "child of a focus object")
    return SgaTrial(0 if errors else 1, sorted(focus), errors, unobserved)


def slid_translations(
    before: SceneGraph, after: SceneGraph, names: Iterable[str], tolerance_m: float = 0.01
) -> dict[str, tuple[float, float, float]]:
    """The true translation of each named instance whose box kept its size (within
    ``tolerance_m`` per axis) between the graphs: it slid. A turned one's box changes shape
    and has none; so has one without boxes in both graphs."""
    out: dict[str, tuple[float, float, float]] = {}
    for name in names:
        a, b = before.nodes.get(name), after.nodes.get(name)
        if a is None or b is None or None in (a.bbox_min, a.bbox_max, b.bbox_min, b.bbox_max):
            continue
        lo_a, hi_a = np.asarray(a.bbox_min, float), np.asarray(a.bbox_max, float)
        lo_b, hi_b = np.asarray(b.bbox_min, float), np.asarray(b.bbox_max, float)
        if np.all(np.abs((hi_b - lo_b) - (hi_a - lo_a)) <= tolerance_m):
            t = (lo_b + hi_b - lo_a - hi_a) / 2
            out[name] = (float(t[0]), float(t[1]), float(t[2]))
    return out


def sga_truth(
    scan_truth: Mapping[str, VoxelSet],
    new_truth: Mapping[str, VoxelSet],
    changed: Iterable[str],
    present: Iterable[str] = (),
    slid: Mapping[str, tuple[float, float, float]] | None = None,
) -> tuple[dict[str, VoxelSet], set[str]]:
    """(voxels to match map objects against, instances the new observation saw).

    Unchanged instances keep their scan voxels, changed ones have what the stop's views saw
    (``new_truth``). A changed instance in ``present`` (still in the scene) with no new voxels
    keeps its scan voxels for matching, moved by its translation in ``slid`` when it has one,
    but is not observed (see the module docstring)."""
    moved = {str(c) for c in changed}
    truth = {n: v for n, v in scan_truth.items() if n not in moved}
    for name, vs in new_truth.items():
        truth[name] = vs if name not in truth else truth[name].union(vs)
    observed = {n for n, v in truth.items() if len(v)}
    slid = slid or {}
    for name in (moved & set(present)) - observed:
        if name in scan_truth and len(scan_truth[name]):
            truth[name] = scan_truth[name]
            if name in slid:
                move = np.eye(4)
                move[:3, 3] = slid[name]
                truth[name] = scan_truth[name].transformed(move)
    return truth, observed


def score_trial(
    graph: SceneGraph,
    objects: Iterable[Any],
    scan_truth: Mapping[str, VoxelSet],
    new_truth: Mapping[str, VoxelSet],
    before: SceneGraph,
    after: SceneGraph,
    changed: Iterable[str],
    prefer_exact: bool = False,
    neighbour_weight: float = 1.0,
) -> SgaTrial:
    """Local SGA of one updated graph from the trial's voxel truth (``objects``: the updated
    map objects, with ``id`` and ``voxels``). ``prefer_exact`` and ``neighbour_weight`` go to
    :func:`~dovsg.eval.change_detection.match_objects`: a bench that matches map objects to
    instances one way for its change scores should match them the same way here."""
    from dovsg.eval.change_detection import match_objects

    changed = [str(c) for c in changed]
    slid = slid_translations(before, after, changed)
    truth, observed = sga_truth(scan_truth, new_truth, changed, after.object_ids(), slid)
    match = match_objects(
        objects,  # type: ignore[arg-type]
        truth,
        prefer_exact=prefer_exact,
        neighbour_weight=neighbour_weight,
    )
    return local_sga(graph, match, before, after, changed, observed=observed)


def sga_summary(trials: Iterable[SgaTrial]) -> dict[str, Any]:
    t = list(trials)
    return {"sga": sum(x.score for x in t) / len(t) if t else None, "trials": len(t)}


__all__ = [
    "SgaTrial",
    "focus_objects",
    "local_sga",
    "score_trial",
    "sga_summary",
    "sga_truth",
    "slid_translations",
]
