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
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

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


def sga_summary(trials: Iterable[SgaTrial]) -> dict[str, Any]:
    t = list(trials)
    return {"sga": sum(x.score for x in t) / len(t) if t else None, "trials": len(t)}


__all__ = ["SgaTrial", "focus_objects", "local_sga", "sga_summary"]
