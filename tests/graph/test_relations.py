from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.geometry.voxels import unpack
from dovsg.graph import build_graph
from dovsg.graph.layouts import box_voxels, kitchen
from dovsg.graph.relations import RULE_FLOOR, RULE_SUPPORT, RULE_UNSUPPORTED
from dovsg.graph.shapes import filled_footprint, volume_hull
from dovsg.mapping.objects import MapObject
from dovsg.types import FLOOR_ID, Relation
from tests.graph.drawer_layout import tv_stand_with_drawer


def test_kitchen_relations_match_construction() -> None:
    layout = kitchen()
    g = build_graph(layout.objects, version=3)
    g.validate()
    got = {oid: (e.parent, e.relation) for oid, e in g.edges.items()}
    assert got == layout.truth
    assert g.edges["lamp"].rule == RULE_UNSUPPORTED
    assert g.edges["table"].rule == RULE_FLOOR
    assert g.edges["mug"].rule == RULE_SUPPORT
    assert {e.version for e in g.edges.values()} == {3}


def test_max_support_gap_separates_shelf_from_table() -> None:
    # the glass on a board 1 m above a table, with the board removed: not on the table
    layout = kitchen()
    objs = dict(layout.objects)
    g = build_graph(objs)
    assert g.parent("glass") == "shelf"
    del objs["shelf"]
    g = build_graph(objs)
    assert g.edges["glass"].parent == FLOOR_ID
    assert g.edges["glass"].rule == RULE_UNSUPPORTED
    # a larger allowed gap makes the table the supporter again
    cfg = Config()
    cfg.graph.max_support_gap_m = 1.0
    assert build_graph(objs, cfg).parent("glass") == "table"


def test_thin_and_collinear_footprints() -> None:
    cells = np.array([[0, 0], [1, 0], [2, 0], [3, 0]])
    fp = filled_footprint(cells, closing_cells=2)
    assert fp.size == 4  # a line stays a line (closing never grows past the box)
    assert filled_footprint(np.array([[5, 5]]), 2).size == 1
    ring = np.array([[i, j] for i in range(5) for j in range(5) if i in (0, 4) or j in (0, 4)])
    assert filled_footprint(ring, 0).size == 25  # enclosed hole filled
    # a one-voxel rod standing on a one-voxel-wide beam
    beam = box_voxels((0, 0, 0.5), (1.0, 0.01, 0.51), 0.01)
    rod = box_voxels((0.5, 0.0, 0.51), (0.51, 0.01, 0.8), 0.01)
    g = build_graph([MapObject("beam", "beam", beam), MapObject("rod", "rod", rod)])
    assert (g.parent("rod"), g.edges["rod"].relation) == ("beam", Relation.ON)


def test_hull_of_flat_voxels_is_not_degenerate() -> None:
    flat = (
        np.stack(np.meshgrid(np.arange(5), np.arange(5), [0], indexing="ij"), -1).reshape(-1, 3)
        + 0.5
    ) * 0.01
    hull = volume_hull(flat, 0.01)
    assert hull.volume == pytest.approx(0.05 * 0.05 * 0.01)
    assert hull.contains(flat).all()  # boundary voxels are inside (no off-by-one)
    line = flat[:5]
    assert volume_hull(line, 0.01).volume == pytest.approx(0.05 * 0.01 * 0.01)


def test_handle_prefers_drawer_over_cabinet_and_cabinet_becomes_container() -> None:
    layout = kitchen()
    g = build_graph(layout.objects)
    assert g.parent("handle") == "drawer"
    assert g.parent("drawer") == "cabinet"
    # a plain object ("crate", not a container class) gains containment by owning a part
    crate = box_voxels((5.0, 0.0, 0.0), (5.5, 0.5, 0.4), 0.01, open_top_shell=True)
    ball = box_voxels((5.2, 0.2, 0.02), (5.3, 0.3, 0.12), 0.01)
    knob = box_voxels((5.2, -0.03, 0.2), (5.25, 0.0, 0.25), 0.01)
    objs = {"crate": MapObject("crate", "crate", crate), "ball": MapObject("ball", "ball", ball)}
    assert build_graph(objs).edges["ball"].relation is Relation.ON
    objs["knob"] = MapObject("knob", "knob", knob, is_part=True)
    g = build_graph(objs)
    assert g.edges["knob"].relation is Relation.BELONG and g.parent("knob") == "crate"
    assert (g.parent("ball"), g.edges["ball"].relation) == ("crate", Relation.INSIDE)


def test_door_with_more_voxels_than_its_cabinet_still_belongs_to_it() -> None:
    # a mapped cabinet: the door (the whole front, 3 voxels thick from depth noise) holds more
    # voxels than the body seen behind it (top and one side), and both reach the floor row
    top = box_voxels((0.0, 0.0, 0.78), (0.5, 0.4, 0.8), 0.01)
    side = box_voxels((0.0, 0.0, 0.0), (0.01, 0.4, 0.8), 0.01)
    door = box_voxels((0.01, -0.03, 0.0), (0.5, 0.0, 0.78), 0.01)
    body = top.union(side)
    assert len(door) > len(body)
    g = build_graph(
        [
            MapObject("cab", "cabinet", body),
            MapObject("door", "door", door, is_part=True),
        ]
    )
    assert (g.parent("door"), g.edges["door"].relation) == ("cab", Relation.BELONG)


def test_drawer_belongs_to_a_counter_mapped_as_its_top_slab() -> None:
    # the counter's front is all drawer fronts: the map keeps only its top slab (0.84-0.91),
    # which starts above the upper drawer (0.47-0.89) yet owns it; a cup in the drawer and a
    # kettle on the slab own nothing, and the slab itself still stands on the floor
    slab = box_voxels((0.0, 0.0, 0.84), (0.6, 1.0, 0.91), 0.01)
    drawer = box_voxels((0.6, 0.1, 0.47), (0.63, 0.6, 0.89), 0.01)
    cup = box_voxels((0.55, 0.2, 0.5), (0.6, 0.25, 0.58), 0.01)
    kettle = box_voxels((0.45, 0.3, 0.91), (0.6, 0.45, 1.1), 0.01)
    objs = [
        MapObject("slab", "counter", slab),
        MapObject("drawer", "drawer", drawer, is_part=True),
        MapObject("kettle", "kettle", kettle),
    ]
    g = build_graph(objs)
    g.validate()
    assert (g.parent("drawer"), g.edges["drawer"].relation) == ("slab", Relation.BELONG)
    assert (g.parent("kettle"), g.edges["kettle"].relation) == ("slab", Relation.ON)
    assert g.parent("slab") == FLOOR_ID
    # a small object beside the drawer never owns it, though it reaches down to its top
    g = build_graph(
        [MapObject("drawer", "drawer", drawer, is_part=True), MapObject("c", "cup", cup)]
    )
    assert g.edges["drawer"].relation is Relation.ON and g.parent("c") == FLOOR_ID


def test_inside_needs_95_percent() -> None:
    box = box_voxels((0, 0, 0), (0.4, 0.4, 0.3), 0.01, open_top_shell=True)
    # 20 cm tall bottle in a 30 cm box: inside; 40 cm tall: sticks out, so on the box bottom
    short = box_voxels((0.1, 0.1, 0.01), (0.2, 0.2, 0.21), 0.01)
    tall = box_voxels((0.1, 0.1, 0.01), (0.2, 0.2, 0.41), 0.01)
    g = build_graph([MapObject("box", "box", box), MapObject("b", "bottle", short)])
    assert g.edges["b"].relation is Relation.INSIDE
    g = build_graph([MapObject("box", "box", box), MapObject("b", "bottle", tall)])
    assert (g.parent("b"), g.edges["b"].relation) == ("box", Relation.ON)


def test_box_against_the_wall_on_a_shelf_board_seen_only_around_it() -> None:
    # the board under and behind the box was never seen: its visible part is a U around the box
    board = box_voxels((0.0, 0.0, 0.80), (0.6, 0.35, 0.82), 0.01)
    hidden = box_voxels((0.2, 0.1, 0.80), (0.45, 0.35, 0.82), 0.01)
    post = box_voxels((0.0, 0.3, 0.0), (0.02, 0.35, 0.80), 0.01)
    shelf = board.difference(hidden).union(post)
    box = box_voxels((0.2, 0.1, 0.82), (0.45, 0.35, 0.92), 0.01, surface=True)
    g = build_graph([MapObject("shelf", "shelf", shelf), MapObject("box", "box", box)])
    assert (g.parent("box"), g.edges["box"].rule) == ("shelf", RULE_SUPPORT)


def test_thin_object_on_a_container_top_is_on_not_inside() -> None:
    stand = box_voxels((0.0, 0.0, 0.0), (1.0, 0.4, 0.5), 0.01, surface=True)
    drawer_handle = box_voxels((0.4, -0.03, 0.2), (0.6, 0.0, 0.23), 0.01)  # makes it a container
    phone = box_voxels((0.5, 0.1, 0.49), (0.65, 0.18, 0.50), 0.01)  # shares the top's voxel row
    g = build_graph(
        [
            MapObject("stand", "tv stand", stand),
            MapObject("h", "handle", drawer_handle, is_part=True),
            MapObject("phone", "phone", phone),
        ]
    )
    assert g.parent("h") == "stand"
    assert (g.parent("phone"), g.edges["phone"].relation) == ("stand", Relation.ON)


def test_thin_object_sunk_into_a_noisy_container_top_is_on_it() -> None:
    # a noisy map: the stand's top smeared 2 cm up (0.50-0.52), the keys' bottom 2 cm down
    # (0.48): the keys' bottom is 4 cm below the stand's top, most of them in its hull
    stand = box_voxels((0.0, 0.0, 0.0), (1.0, 0.4, 0.5), 0.01, surface=True).union(
        box_voxels((0.0, 0.0, 0.5), (1.0, 0.4, 0.52), 0.01)
    )
    handle = box_voxels((0.4, -0.03, 0.2), (0.6, 0.0, 0.23), 0.01)  # makes it a container
    keys = box_voxels((0.5, 0.1, 0.48), (0.56, 0.2, 0.53), 0.01)
    # a spoon on a drawer's bottom, well below its walls, stays inside
    drawer = box_voxels((2.0, 0.0, 0.3), (2.5, 0.4, 0.5), 0.01, open_top_shell=True)
    spoon = box_voxels((2.1, 0.1, 0.31), (2.3, 0.13, 0.33), 0.01)
    objs = [
        MapObject("stand", "tv stand", stand),
        MapObject("h", "handle", handle, is_part=True),
        MapObject("keys", "keys", keys),
        MapObject("drawer", "drawer", drawer),
        MapObject("spoon", "spoon", spoon),
    ]
    g = build_graph(objs)
    assert (g.parent("keys"), g.edges["keys"].relation) == ("stand", Relation.ON)
    assert (g.parent("spoon"), g.edges["spoon"].relation) == ("drawer", Relation.INSIDE)
    # a shallow bowl (6 cm) with a lemon 2 cm above its bottom, 4 cm below its rim: inside
    bowl = box_voxels((3.0, 0.0, 0.75), (3.16, 0.16, 0.81), 0.01, open_top_shell=True)
    lemon = box_voxels((3.05, 0.05, 0.77), (3.12, 0.12, 0.82), 0.01)
    objs += [MapObject("bowl", "bowl", bowl), MapObject("lemon", "lemon", lemon)]
    g = build_graph(objs)
    assert (g.parent("lemon"), g.edges["lemon"].relation) == ("bowl", Relation.INSIDE)
    # were the stand open at the top (no cover needed), the keys would count as inside
    cfg = Config()
    cfg.graph.open_containers = [*cfg.graph.open_containers, "tv stand"]
    assert build_graph(objs, cfg).edges["keys"].relation is Relation.INSIDE


def test_fruit_heaped_a_little_above_the_rim_is_still_inside() -> None:
    bowl = box_voxels((0, 0, 0.8), (0.2, 0.2, 0.88), 0.01, open_top_shell=True)
    table = box_voxels((-0.5, -0.5, 0.78), (0.7, 0.7, 0.8), 0.01)
    low = box_voxels((0.05, 0.05, 0.81), (0.12, 0.12, 0.89), 0.01)  # 1 cm above the rim
    high = box_voxels((0.05, 0.05, 0.81), (0.12, 0.12, 0.93), 0.01)  # 5 cm above it
    for fruit, rel in ((low, Relation.INSIDE), (high, Relation.ON)):
        g = build_graph(
            [
                MapObject("t", "table", table),
                MapObject("b", "bowl", bowl),
                MapObject("f", "lemon", fruit),
            ]
        )
        assert (g.parent("f"), g.edges["f"].relation) == ("b", rel)


def test_a_few_stray_voxels_below_an_object_do_not_put_it_on_the_floor() -> None:
    # a shelf whose bottom board is 5 cm above the floor, seen as its side panels and board
    v = 0.01
    side = box_voxels((0.0, 0.0, 0.0), (0.02, 0.3, 0.6), v, surface=True)
    board = box_voxels((0.0, 0.0, 0.03), (0.4, 0.3, 0.05), v)
    shelf = side.union(board)
    fruit = box_voxels((0.1, 0.1, 0.05), (0.3, 0.15, 0.09), v, surface=True)
    # a mask bleeding onto the board's front face gives the fruit 4 voxels down to the floor
    stray = box_voxels((0.15, 0.1, 0.0), (0.16, 0.11, 0.04), v)
    bled = fruit.union(stray)
    objs = [MapObject("shelf", "shelf", shelf), MapObject("fruit", "banana", bled)]
    g = build_graph(objs)
    assert (g.parent("fruit"), g.edges["fruit"].rule) == ("shelf", RULE_SUPPORT)
    assert g.nodes["fruit"].base_z == pytest.approx(0.05)
    assert g.nodes["fruit"].bbox_min is not None and g.nodes["fruit"].bbox_min[2] == pytest.approx(
        0.0
    )
    # without the trim the strays reach the shelf's own row and the fruit lands on the floor
    cfg = Config()
    cfg.graph.base_trim_voxels = 0
    assert build_graph(objs, cfg).parent("fruit") == FLOOR_ID
    # the trim is a handful of voxels: a real part of the object (a 4 x 4 voxel foot) still counts
    foot = box_voxels((0.15, 0.1, 0.0), (0.19, 0.14, 0.04), v)
    g2 = build_graph(
        [MapObject("shelf", "shelf", shelf), MapObject("f", "banana", fruit.union(foot))]
    )
    assert g2.parent("f") == FLOOR_ID and g2.nodes["f"].base_z == pytest.approx(0.0)


def test_cup_on_the_bottom_board_of_a_drawer_pulled_open_is_inside_it() -> None:
    # a drawer pulled open is mapped as its front and the bottom board seen from above (no side
    # or back walls); the cup stands on the board and its lowest voxels share the board's row
    v = 0.01
    front = box_voxels((0.0, 0.0, 0.08), (0.4, 0.02, 0.29), v)
    board = box_voxels((0.0, 0.02, 0.08), (0.4, 0.38, 0.10), v)
    drawer = front.union(board)
    cup = box_voxels((0.15, 0.2, 0.08), (0.22, 0.27, 0.21), v, surface=True)
    g = build_graph([MapObject("d", "drawer", drawer), MapObject("cup", "cup", cup)])
    assert (g.parent("cup"), g.edges["cup"].relation) == ("d", Relation.INSIDE)
    # the hull of what was seen is a wedge from the front's top edge to the board's back edge:
    # the cup's upper part lies outside it (what put the cup on the floor)
    pts = (np.asarray(unpack(cup.keys), dtype=np.float64) + 0.5) * v
    wedge = volume_hull((np.asarray(unpack(drawer.keys), dtype=np.float64) + 0.5) * v, v)
    assert wedge.contains(pts).mean() < 0.95
    # beside the drawer (outside its footprint) the same cup stands on the floor
    aside = box_voxels((0.5, 0.2, 0.0), (0.57, 0.27, 0.13), v, surface=True)
    g = build_graph([MapObject("d", "drawer", drawer), MapObject("cup", "cup", aside)])
    assert g.parent("cup") == FLOOR_ID
    # a closed container keeps the full hull: the same geometry labelled a cabinet holds nothing
    g = build_graph([MapObject("d", "cabinet", drawer), MapObject("cup", "cup", cup)])
    assert g.edges["cup"].relation is not Relation.INSIDE


def test_handle_left_at_a_closed_drawer_place_never_belongs_to_what_lies_in_the_drawer() -> None:
    # the drawer was pulled out; the map keeps its handle (smeared by noise) where the front was
    # closed, and a game controller in the drawer now lies nearer to it than the drawer does
    v = 0.01
    front = box_voxels((0.0, 0.0, 0.08), (0.4, 0.02, 0.29), v)
    board = box_voxels((0.0, 0.02, 0.08), (0.4, 0.30, 0.10), v)
    handle = box_voxels((0.12, 0.32, 0.12), (0.30, 0.38, 0.24), v)
    pad = box_voxels((0.14, 0.20, 0.10), (0.28, 0.30, 0.13), v)
    objs = [
        MapObject("d", "drawer", front.union(board)),
        MapObject("h", "handle", handle, is_part=True),
        MapObject("pad", "game controller", pad),
    ]
    g = build_graph(objs)
    assert (g.parent("h"), g.edges["h"].relation) == ("d", Relation.BELONG)
    assert (g.parent("pad"), g.edges["pad"].relation) == ("d", Relation.INSIDE)
    # the controller is the nearer candidate with the larger share, yet smaller than the handle
    from dovsg.graph.relations import object_info

    cfg = Config()
    info = {o.id: object_info(o, cfg.classes, cfg.graph) for o in objs}
    assert info["pad"].box_cells < info["h"].box_cells < info["d"].box_cells
    # a larger object that near wins (a handle belongs to the largest share, ties to the closer)
    big = MapObject("pad", "toy box", box_voxels((0.05, 0.1, 0.10), (0.35, 0.30, 0.26), v))
    assert build_graph([objs[0], objs[1], big]).parent("h") == "pad"


def test_handle_before_a_drawer_whose_front_no_view_saw_belongs_to_it_by_its_box() -> None:
    # a drawer pulled out, seen from above: its bottom board and side walls, no front; its
    # handle, re-detected 3 cm before the drawer's box at the top, is 20 cm above the board
    # and 15 cm from either wall (no drawer voxel within belong_radius_m), inside the box of
    # the cabinet the drawer came out of only when that box is padded far beyond it
    from dovsg.graph.relations import RULE_BELONG_BOX

    v = 0.01
    board = box_voxels((0.0, 0.05, 0.08), (0.4, 0.40, 0.10), v)
    walls = box_voxels((0.0, 0.05, 0.08), (0.02, 0.40, 0.29), v).union(
        box_voxels((0.38, 0.05, 0.08), (0.4, 0.40, 0.29), v)
    )
    handle = box_voxels((0.15, 0.02, 0.27), (0.27, 0.04, 0.29), v)
    cabinet = box_voxels((-0.05, 0.30, 0.0), (0.45, 0.80, 0.60), v, surface=True)
    objs = [
        MapObject("d", "drawer", board.union(walls), is_part=True),
        MapObject("h", "handle", handle, is_part=True),
        MapObject("c", "cabinet", cabinet),
    ]
    g = build_graph(objs)
    assert (g.parent("h"), g.edges["h"].relation) == ("d", Relation.BELONG)
    assert g.edges["h"].rule == RULE_BELONG_BOX
    # with the drawer gone the handle is no part of the cabinet (its box holds no handle voxel
    # within the radius) and is placed as any object
    g = build_graph([objs[1], objs[2]])
    assert g.edges["h"].relation is not Relation.BELONG
    # a handle with a drawer voxel near keeps the voxel rule
    near = box_voxels((0.15, 0.06, 0.12), (0.27, 0.08, 0.14), v)
    g = build_graph([objs[0], MapObject("h", "handle", near, is_part=True), objs[2]])
    assert g.parent("h") == "d" and g.edges["h"].rule != RULE_BELONG_BOX


def test_what_lies_in_a_drawer_behind_the_furniture_s_face_is_inside_the_drawer() -> None:
    # the controller lies half behind the stand's face, beyond the drawer's seen box (y 1.35)
    g = build_graph(tv_stand_with_drawer(0.27, (1.29, 1.43)))
    assert (g.parent("d"), g.edges["d"].relation) == ("stand", Relation.BELONG)
    assert (g.parent("h"), g.edges["h"].relation) == ("d", Relation.BELONG)
    assert (g.parent("pad"), g.edges["pad"].relation) == ("d", Relation.INSIDE)
    # the drawer's own box (its front and board) holds only half of it
    from dovsg.graph.build import _as_dict
    from dovsg.graph.relations import RelationRules, object_info

    cfg = Config()
    objs = _as_dict(tv_stand_with_drawer(0.27, (1.29, 1.43)))
    infos = {k: object_info(o, cfg.classes, cfg.graph) for k, o in objs.items()}
    assert infos["pad"].hi[1] > infos["d"].hi[1] + 0.05
    rules = RelationRules(objs, infos, cfg.graph, cfg.classes)
    assert rules.reach_box("d") is None  # before the owners are known
    owners = {k: e for k in infos if (e := rules.owner(k)) is not None}
    rules.use_owners(owners)
    lo, hi = rules.reach_box("d")
    assert hi[1] == pytest.approx(infos["stand"].hi[1]) and lo[2] == infos["d"].lo[2]
    # a controller on the stand's top is on it, not in the drawer below
    objs2 = tv_stand_with_drawer(0.27, (1.29, 1.43))
    objs2[3] = MapObject(
        "pad", "game controller", box_voxels((1.84, 1.5, 0.6), (1.98, 1.64, 0.66), 0.01)
    )
    g = build_graph(objs2)
    assert (g.parent("pad"), g.edges["pad"].relation) == ("stand", Relation.ON)
