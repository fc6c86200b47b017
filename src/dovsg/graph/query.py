"""Object queries: "the mug", "the mug on the table" (method step 15, grounding).

A phrase is scored against every object with a :class:`~dovsg.perception.base.TextEncoder`:
the cosine between the phrase and the object's label names (its arg-max label and any label
with at least half of its votes), mapped to [0, 1] as (cos + 1) / 2. When the encoder is an
image-text encoder (CLIP) whose dimension matches the objects' visual features, the visual
cosine is averaged in (the paper's CLIP text-vs-object query).

"A on/in B" follows the release: the top ``top_a`` candidates for A and the top ``top_b`` for
B, and the A closest to any B wins (A candidates tied with the last of the top ``top_a`` count
too: a cut among equal scores, say four objects all labelled "cup", would go by id, and "the
cup on the desk" could lose the one cup on the desk). Beyond the release, a pair the scene
graph links (B is A's parent, or an ancestor) is preferred over a merely close pair, so "the
cup on the tray" picks the cup standing on the tray over a cup next to it; and B candidates
scoring far below the best B are dropped, so that a poorly matching "table" cannot stand in
for "the bowl".
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import GraphConfig, GroundingConfig
from dovsg.graph.scene_graph import SceneGraph
from dovsg.mapping.objects import MapObject
from dovsg.perception.base import ImageTextEncoder, TextEncoder

_RELATIONS = [
    (" on top of ", "on"),
    (" inside of ", "inside"),
    (" inside ", "inside"),
    (" in ", "inside"),
    (" on ", "on"),
    (" of ", "belong"),
    (" from ", None),
    (" at ", None),
    (" near ", None),
    (" next to ", None),
    (" beside ", None),
]
_ARTICLES = re.compile(r"^(the|a|an|some|that|this|my)\s+")


@dataclass(frozen=True)
class ParsedQuery:
    target: str
    relation: str | None = None
    anchor: str | None = None


def _clean(phrase: str) -> str:
    p = re.sub(r"[^\w\s-]", " ", phrase.lower()).strip()
    p = re.sub(r"\s+", " ", p)
    while _ARTICLES.match(p):
        p = _ARTICLES.sub("", p, count=1)
    return p.strip()


def parse_query(text: str) -> ParsedQuery:
    """Split "the mug on the table" into target "mug", relation "on", anchor "table"."""
    t = " " + re.sub(r"\s+", " ", text.lower().strip()) + " "
    best: tuple[int, str, str | None] | None = None
    for phrase, rel in _RELATIONS:
        i = t.find(phrase)
        if i > 0 and (best is None or i < best[0]):
            best = (i, phrase, rel)
    if best is None:
        return ParsedQuery(_clean(text))
    i, phrase, rel = best
    target, anchor = _clean(t[:i]), _clean(t[i + len(phrase) :])
    if not target or not anchor:
        return ParsedQuery(_clean(text))
    return ParsedQuery(target, rel or "near", anchor)


@dataclass
class Candidate:
    id: str
    label: str
    score: float
    anchor: dict[str, Any] | None = None
    link: str | None = None
    relation: str | None = None
    distance_m: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "label": self.label,
            "score": round(self.score, 6),
            "anchor": self.anchor,
            "graph_link": self.link,
            "relation": self.relation,
            "distance_m": None if self.distance_m is None else round(self.distance_m, 4),
        }


@dataclass
class QueryResult:
    text: str
    parsed: ParsedQuery
    candidates: list[Candidate] = field(default_factory=list)

    @property
    def best(self) -> Candidate | None:
        return self.candidates[0] if self.candidates else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "query": self.text,
            "target": self.parsed.target,
            "relation": self.parsed.relation,
            "anchor": self.parsed.anchor,
            "results": [c.to_dict() for c in self.candidates],
        }


def _labels_of(obj: MapObject) -> list[str]:
    names = [obj.label]
    if obj.label_votes:
        top = max(obj.label_votes.values())
        names += [n for n, v in obj.label_votes.items() if v >= 0.5 * top and n != obj.label]
    return names


def score_objects(
    phrase: str, objects: Iterable[MapObject], encoder: TextEncoder
) -> list[tuple[MapObject, float]]:
    """Every object with its [0, 1] match to ``phrase``, best first (ties by id)."""
    objs = list(objects)
    if not objs:
        return []
    label_lists = [_labels_of(o) for o in objs]
    vocab = sorted({n for names in label_lists for n in names})
    q = encoder.encode_text([_clean(phrase) or phrase])[0]
    emb = dict(zip(vocab, encoder.encode_text(vocab) @ q, strict=True))
    scores = np.array([max(emb[n] for n in names) for names in label_lists], dtype=np.float64)
    if isinstance(encoder, ImageTextEncoder):
        vis = [o.visual_feature for o in objs]
        if all(v is not None and np.asarray(v).shape == (encoder.dim,) for v in vis):
            feats: NDArray[np.float32] = np.stack([np.asarray(v, np.float32) for v in vis])
            scores = 0.5 * scores + 0.5 * (feats @ q)
    scores = (np.clip(scores, -1.0, 1.0) + 1.0) / 2.0
    order = sorted(range(len(objs)), key=lambda i: (-scores[i], objs[i].id))
    return [(objs[i], float(scores[i])) for i in order]


def _top_with_ties(
    ranked: list[tuple[MapObject, float]], k: int, tol: float = 1e-9
) -> list[tuple[MapObject, float]]:
    """The first ``k`` of ``ranked`` (best first) and any scoring the same as the k-th."""
    if len(ranked) <= k or k < 1:
        return ranked[: max(k, 0)]
    floor = ranked[k - 1][1] - tol
    return [r for r in ranked if r[1] >= floor]


def _link(graph: SceneGraph, a: str, b: str) -> str | None:
    if graph.parent(a) == b:
        return "parent"
    if b in graph.ancestors(a):
        return "ancestor"
    return None


def query_objects(
    text: str,
    objects: Iterable[MapObject],
    graph: SceneGraph,
    encoder: TextEncoder,
    cfg: GroundingConfig | None = None,
    limit: int = 10,
    graph_cfg: GraphConfig | None = None,
) -> QueryResult:
    """Ranked objects for ``text``; for "A on B" the ranked A candidates with their B.

    Of the top B candidates only those scoring at least ``graph_cfg.query_link_min_ratio`` of
    the best B count (the release also pairs A with the 5th-best B, say a table for "bowl").
    Graph links count for on / inside / of queries only.
    """
    cfg = cfg or GroundingConfig()
    link_ratio = (graph_cfg or GraphConfig()).query_link_min_ratio
    objs = [o for o in objects if len(o.voxels)]
    parsed = parse_query(text)
    ranked_a = score_objects(parsed.target, objs, encoder)
    if parsed.anchor is None:
        cands = [Candidate(o.id, o.label, s) for o, s in ranked_a[:limit]]
        return QueryResult(text, parsed, cands)
    top_a = _top_with_ties(ranked_a, cfg.top_a)
    top_b = score_objects(parsed.anchor, objs, encoder)[: cfg.top_b]
    use_links = parsed.relation in ("on", "inside", "belong")
    b_floor = link_ratio * top_b[0][1] if top_b else 0.0
    centroids = {o.id: o.centroid() for o in objs}
    out: list[tuple[tuple[Any, ...], Candidate]] = []
    for a, sa in top_a:
        best: tuple[tuple[Any, ...], Candidate] | None = None
        for b, sb in top_b:
            if b.id == a.id or sb < b_floor:
                continue
            link = _link(graph, a.id, b.id) if use_links else None
            dist = float(np.linalg.norm(centroids[a.id] - centroids[b.id]))
            edge = graph.edges.get(a.id)
            rel = edge.relation.value if (edge is not None and link == "parent") else None
            level = {"parent": 2, "ancestor": 1}.get(link or "", 0)
            # linked pairs first (by joint score), then the release's nearest pair
            key = (-level, -(sa * sb) if level else dist, b.id)
            cand = Candidate(
                a.id,
                a.label,
                sa,
                {"id": b.id, "label": b.label, "score": round(sb, 6)},
                link,
                rel,
                dist,
            )
            if best is None or key < best[0]:
                best = (key, cand)
        if best is not None:
            out.append(best)
    out.sort(key=lambda kc: (*kc[0][:2], -kc[1].score, kc[1].id))
    return QueryResult(text, parsed, [c for _, c in out[:limit]])
