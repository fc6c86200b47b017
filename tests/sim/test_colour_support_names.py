"""Colour + support names ("the white cup on the desk"): where a label repeats on a support
but its colour does not there. The office of seed 0 has its only reachable task-1 object so."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from dovsg.config import Config
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels
from dovsg.mapping.objects import MapObject
from dovsg.planning.grounding import Grounded, ground
from dovsg.sim.naming import support_names
from tests.word_encoder import WordEncoder


@dataclass(frozen=True)
class _Inst:
    gt_id: str
    label: str
    category: str


INSTS = [
    _Inst("desk", "desk", "furniture"),
    _Inst("shelf", "shelf", "furniture"),
    _Inst("w1", "cup", "object"),  # white, on the desk
    _Inst("b1", "cup", "object"),  # blue, on the desk
    _Inst("w2", "cup", "object"),  # white, alone on the shelf
    _Inst("g1", "keys", "object"),  # two grey keys on the desk
    _Inst("g2", "keys", "object"),
]
PARENTS = {
    "w1": ("desk", "on"),
    "b1": ("desk", "on"),
    "w2": ("shelf", "on"),
    "g1": ("desk", "on"),
    "g2": ("desk", "on"),
}
COLOURS = {"w1": "white", "b1": "blue", "w2": "white", "g1": "grey", "g2": "grey"}
NAMED = {"desk": "desk", "shelf": "shelf", "b1": "blue cup"}  # the blue cup is the only one


def test_colour_names_a_duplicate_on_its_support() -> None:
    got = support_names(INSTS, PARENTS, NAMED, colours=COLOURS)  # type: ignore[arg-type]
    # w1: two cups on the desk, one white; w2: alone on its shelf; the keys share everything
    assert got == {"w1": "white cup on the desk", "w2": "cup on the shelf"}
    # without colours the desk's white cup stays unnamed (as before)
    assert support_names(INSTS, PARENTS, NAMED) == {"w2": "cup on the shelf"}  # type: ignore[arg-type]


def test_colour_support_name_needs_the_grounding() -> None:
    asked: list[tuple[str, str]] = []

    def grounds(phrase: str, gt_id: str) -> bool:
        asked.append((phrase, gt_id))
        return gt_id != "w1"

    got = support_names(INSTS, PARENTS, NAMED, grounds, COLOURS)  # type: ignore[arg-type]
    assert got == {"w2": "cup on the shelf"}
    assert sorted(asked) == [("cup on the shelf", "w2"), ("white cup on the desk", "w1")]


def test_the_executor_grounds_the_white_cup_on_the_desk() -> None:
    """The map holds one cup on the desk (the blue one merged into the desk, as in the
    office's map) and one on the shelf: the phrase with its colour finds the desk's."""
    v = 0.02
    desk = box_voxels((0.0, 0.0, 0.0), (1.2, 0.7, 0.75), v, surface=True)
    shelf = box_voxels((2.0, 0.0, 0.0), (2.9, 0.35, 1.2), v, surface=True)
    objs = {
        "desk": MapObject("desk", "desk", desk),
        "shelf": MapObject("shelf", "shelf", shelf),
        "c_desk": MapObject("c_desk", "cup", box_voxels((0.4, 0.2, 0.75), (0.48, 0.28, 0.85), v)),
        "c_shelf": MapObject("c_shelf", "cup", box_voxels((2.3, 0.1, 1.2), (2.38, 0.18, 1.3), v)),
    }
    graph = build_graph(objs)
    got = ground("the white cup on the desk", objs.values(), graph, WordEncoder())
    assert isinstance(got, Grounded)
    assert got.id == "c_desk" and got.anchor_id == "desk"


def test_office_seed0_names_its_white_desk_cup() -> None:
    """The office of seed 0: three cups (a blue and a white one on the desk, a white one on
    the shelf); only colour + support names the front white cup, the draw's only task-1
    object with a goal cell (notes/issue-13-rooms.md)."""
    pytest.importorskip("pybullet")
    from dovsg.sim.gt_graph import ground_truth_graph, parent_map
    from dovsg.sim.naming import instruction_names, object_colours
    from dovsg.sim.rooms import generate_room
    from dovsg.sim.world import SimWorld

    cfg = Config()
    with SimWorld(generate_room("office", 0, cfg.sim)) as world:
        parents = parent_map(ground_truth_graph(world, cfg.classes, cfg.graph.inside_ratio))
        named = instruction_names(world)
        colours = object_colours(world)
        plain = support_names(world.instances, parents, named)
        got = support_names(world.instances, parents, named, colours=colours)
        cups = [i for i in world.instances if i.label == "cup"]
    assert sorted(colours[c.gt_id] for c in cups) == ["blue", "white", "white"]
    added = {k: v for k, v in got.items() if k not in plain}
    assert list(added.values()) == ["white cup on the desk"]
    (cup,) = added
    assert parents[cup][0] in named and named[parents[cup][0]] == "desk"
    assert {k: v for k, v in got.items() if k in plain} == plain  # the plain names stay
