from __future__ import annotations

import zlib
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels, kitchen
from dovsg.graph.query import ParsedQuery, parse_query, query_objects, score_objects
from dovsg.mapping.objects import MapObject


class WordEncoder:
    """Deterministic fake: one random unit vector per word; 'cup' and 'mug' share one."""

    SYN: ClassVar[dict[str, str]] = {"cup": "mug"}

    @property
    def dim(self) -> int:
        return 32

    def encode_text(self, texts: list[str]) -> NDArray[np.float32]:
        out = np.zeros((len(texts), 32), np.float32)
        for i, t in enumerate(texts):
            for w in t.lower().split():
                rng = np.random.default_rng(zlib.crc32(self.SYN.get(w, w).encode()))
                out[i] += rng.normal(size=32).astype(np.float32)
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)


def test_parse_query() -> None:
    assert parse_query("the mug on the table") == ParsedQuery("mug", "on", "table")
    assert parse_query("Apple in the bowl.") == ParsedQuery("apple", "inside", "bowl")
    assert parse_query("a red cup on top of the tray") == ParsedQuery("red cup", "on", "tray")
    assert parse_query("the handle of the drawer") == ParsedQuery("handle", "belong", "drawer")
    assert parse_query("the fridge") == ParsedQuery("fridge")


def test_single_object_query_ranks_by_label() -> None:
    layout = kitchen()
    ranked = score_objects("the bowl", layout.objects.values(), WordEncoder())
    assert ranked[0][0].id == "bowl" and ranked[0][1] > 0.85
    assert ranked[1][1] < ranked[0][1] - 0.1
    assert all(0.0 <= s <= 1.0 for _, s in ranked)


def test_a_on_b_prefers_the_graph_linked_pair() -> None:
    layout = kitchen()
    objs = dict(layout.objects)
    # a second mug on the floor right next to the table's edge, closer to the tray's centre
    objs["mug2"] = MapObject("mug2", "mug", box_voxels((0.62, 0.42, 0.0), (0.7, 0.5, 0.1), 0.01))
    graph = build_graph(objs)
    enc = WordEncoder()
    r = query_objects("the mug on the table", objs.values(), graph, enc)
    assert r.best is not None and r.best.id == "mug"
    assert (
        r.best.link == "parent"
        and r.best.relation == "on"
        and (r.best.anchor or {}).get("id") == "table"
    )
    # the cup (a synonym) stands on the tray on the table: linked through an ancestor
    assert [(c.id, c.link) for c in r.candidates] == [
        ("mug", "parent"),
        ("cup", "ancestor"),
        ("mug2", None),
    ]
    # the cup on the tray: linked through the tray, and through the table as an ancestor
    r = query_objects("cup on the tray", objs.values(), graph, enc)
    assert r.best is not None and (r.best.anchor or {}).get("id") == "tray"
    doc = r.to_dict()
    assert (
        doc["target"] == "cup"
        and doc["anchor"] == "tray"
        and doc["results"][0]["graph_link"] == "parent"
    )
    # without a graph link the release's rule applies: the A closest to any B
    r = query_objects("mug near the bowl", objs.values(), graph, enc)
    assert r.best is not None and r.best.link is None
    d = {c.id: c.distance_m or 0.0 for c in r.candidates}
    assert r.best.id == min(d, key=lambda i: d[i])
    assert {c.anchor["id"] for c in r.candidates if c.anchor} == {"bowl"}
