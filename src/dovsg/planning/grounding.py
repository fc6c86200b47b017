"""Grounding a subtask's object phrase ("the apple", "the mug on the table") to map objects
(method step 15), on top of :func:`dovsg.graph.query.query_objects` (top-3 A x top-5 B with
scene-graph links as tie-breakers).

The result is either :class:`Grounded` (the object's id, its voxel centres and a target point
for navigation and manipulation) or :class:`NotFound` (why), which the executor handles (skip,
re-observe, replan) instead of acting on a poor match: a best score under
``grounding.min_score`` counts as not found.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.config import GraphConfig, GroundingConfig
from dovsg.graph.query import query_objects
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject
from dovsg.perception.base import TextEncoder


@dataclass(frozen=True)
class Grounded:
    phrase: str
    id: str
    label: str
    score: float
    points: NDArray[np.float64]  # (N, 3) voxel centres, world frame
    target_point: NDArray[np.float64]  # (3,) the centroid
    anchor_id: str | None = None


@dataclass(frozen=True)
class NotFound:
    phrase: str
    reason: str
    best_score: float | None = None


def ground(
    phrase: str,
    objects: Iterable[MapObject],
    graph: SceneGraph,
    encoder: TextEncoder,
    cfg: GroundingConfig | None = None,
    graph_cfg: GraphConfig | None = None,
    exclude: frozenset[str] = frozenset(),
) -> Grounded | NotFound:
    """The best map object for ``phrase``; ``exclude`` skips ids (e.g. one that failed)."""
    cfg = cfg or GroundingConfig()
    by_id = {o.id: o for o in objects if len(o.voxels) and o.id not in exclude}
    if not by_id:
        return NotFound(phrase, "the map has no objects to ground to")
    result = query_objects(phrase, by_id.values(), graph, encoder, cfg, graph_cfg=graph_cfg)
    best = result.best
    if best is None:
        what = f"'{result.parsed.anchor}'" if result.parsed.anchor else "any object"
        return NotFound(phrase, f"no candidate pair: {what} not in the map")
    if best.score < cfg.min_score:
        return NotFound(
            phrase,
            f"best match {best.label} ({best.id}) scores {best.score:.3f} < {cfg.min_score}",
            best.score,
        )
    obj = by_id[best.id]
    pts = np.asarray(obj.voxels.centres(), dtype=np.float64)
    anchor = best.anchor["id"] if best.anchor else None
    return Grounded(phrase, obj.id, obj.label, best.score, pts, pts.mean(axis=0), anchor)
