"""Update rules for drawers: a slid drawer keeps its id, parts follow the opening axis."""

from __future__ import annotations

import numpy as np

from dovsg.change.detect import MOVED, Change
from dovsg.change.part_motion import carry_parts, opening_shift
from dovsg.change.reid_pairs import reidentify_slid_parts
from dovsg.config import Config
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import ObjectMap
from tests.change.test_update_rules import _box, _obj, drawer_with_handle


def _drawer_surfaces() -> VoxelSet:
    """A drawer's front, back and side panels (open top), 0.5 m wide, 0.4 m deep."""
    panels = [
        ((0.0, 0.0), (0.5, 0.02)),
        ((0.0, 0.38), (0.5, 0.4)),
        ((0.0, 0.0), (0.02, 0.4)),
        ((0.48, 0.0), (0.5, 0.4)),
    ]
    out = _box((*panels[0][0], 0.2), (*panels[0][1], 0.3))
    for lo, hi in panels[1:]:
        out = out.union(_box((*lo, 0.2), (*hi, 0.3)))
    return out


def test_handle_follows_the_opening_not_the_observed_centroid() -> None:
    drawer = _obj("o1", "drawer", _drawer_surfaces(), part=True)
    handle = _obj("o2", "handle", _box((0.15, -0.04, 0.24), (0.25, -0.02, 0.26)), part=True)
    old, graph = drawer_with_handle(drawer, handle)
    # opened 0.3 m towards -y; the views see only its front there (the side stays inside)
    seen = _box((0.0, -0.3, 0.2), (0.5, -0.28, 0.3))
    new = ObjectMap()
    new.add(_obj("o1", "drawer", seen, part=True))
    shift = np.subtract(new["o1"].centroid(), drawer.centroid())
    assert abs(shift[1] + 0.3) > 0.05  # the centroid shift is not the pull
    np.testing.assert_allclose(
        opening_shift(drawer, new["o1"], shift, 0.8), [0, -0.3, 0], atol=0.02
    )
    # the handle was hidden behind the pulled front: no change of its own, still carried
    new.add(handle)
    move = Change("o1", "drawer", MOVED, drawer.centroid().tolist(), new["o1"].centroid().tolist())
    out = carry_parts([move], new, old, graph)
    assert [(c.object, c.kind) for c in out] == [("o1", MOVED), ("o2", MOVED)]
    np.testing.assert_allclose(
        new["o2"].centroid(), handle.centroid() + np.array([0, -0.3, 0]), atol=0.02
    )


def test_a_slid_drawer_keeps_its_id() -> None:
    cfg = Config().change
    lost = _obj("o1", "drawer", _drawer_surfaces(), part=True)
    near = _obj("o9", "drawer", _box((0.0, -0.3, 0.2), (0.5, -0.28, 0.3)), part=True)
    far = _obj("o8", "drawer", _box((1.5, -0.3, 0.2), (2.0, -0.28, 0.3)), part=True)
    whole = _obj("o7", "drawer", near.voxels)  # not a part: a look-alike object
    assert reidentify_slid_parts([lost], [far, near], cfg) == {"o9": "o1"}
    assert reidentify_slid_parts([lost], [far, whole], cfg) == {}
