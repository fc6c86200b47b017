"""Duplicates named by their support: the draw's names and the executor's grounding of them."""

from __future__ import annotations

from dataclasses import dataclass

from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.grounding import Grounded, ground
from dovsg.sim.naming import support_names
from tests.word_encoder import WordEncoder

V = 0.02


def _room() -> dict[str, MapObject]:
    """A desk, a table, a shelf and a counter with one cup each; the desk's cup has the last
    id, so that a top-3 cut among the four equal "cup" scores by id would drop it."""
    tops = {
        "desk": ((0.0, 0.0), 0.75),
        "table": ((2.0, 0.0), 0.70),
        "shelf": ((0.0, 2.0), 1.20),
        "counter": ((2.0, 2.0), 0.90),
    }
    cups = {"desk": "cup_d", "table": "cup_a", "shelf": "cup_b", "counter": "cup_c"}
    objs = {}
    for name, ((x, y), z) in tops.items():
        vox = box_voxels((x, y, 0.0), (x + 0.8, y + 0.5, z), V, surface=True)
        objs[name] = MapObject(name, name, vox)
        cup = box_voxels((x + 0.3, y + 0.2, z), (x + 0.38, y + 0.28, z + 0.1), V)
        objs[cups[name]] = MapObject(cups[name], "cup", cup)
    return objs


def test_the_executor_grounds_a_cup_by_its_support() -> None:
    objs = _room()
    graph = build_graph(objs)
    assert graph.parent("cup_d") == "desk" and graph.parent("cup_b") == "shelf"
    for phrase, want in (
        ("the cup on the desk", "cup_d"),
        ("the cup on the shelf", "cup_b"),
        ("cup on the counter", "cup_c"),
    ):
        got = ground(phrase, objs.values(), graph, WordEncoder())
        assert isinstance(got, Grounded), phrase
        assert got.id == want and got.anchor_id == phrase.split()[-1], phrase


@dataclass(frozen=True)
class _Inst:
    gt_id: str
    label: str
    category: str


def test_support_names_only_where_unambiguous_and_grounded() -> None:
    insts = [
        _Inst("desk", "desk", "furniture"),
        _Inst("table", "table", "furniture"),
        _Inst("c1", "cup", "object"),  # alone on the desk
        _Inst("c2", "cup", "object"),  # two cups on the table
        _Inst("c3", "cup", "object"),
        _Inst("k1", "keys", "object"),  # inside the desk: no support name
        _Inst("k2", "keys", "object"),
        _Inst("m1", "mug", "object"),  # named by its class already
    ]
    parents = {
        "c1": ("desk", "on"),
        "c2": ("table", "on"),
        "c3": ("table", "on"),
        "k1": ("desk", "inside"),
        "k2": ("table", "on"),
        "m1": ("desk", "on"),
    }
    named = {"desk": "desk", "table": "table", "m1": "mug"}
    got = support_names(insts, parents, named)  # type: ignore[arg-type]
    assert got == {"c1": "cup on the desk", "k2": "keys on the table"}
    asked: list[tuple[str, str]] = []

    def grounds(phrase: str, gt_id: str) -> bool:
        asked.append((phrase, gt_id))
        return gt_id != "k2"  # the map's grounding picks another object for the keys

    assert support_names(insts, parents, named, grounds) == {"c1": "cup on the desk"}  # type: ignore[arg-type]
    assert sorted(asked) == [("cup on the desk", "c1"), ("keys on the table", "k2")]
