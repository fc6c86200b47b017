"""Update rules: a lone lost object and a lone new one of its kind pair; poorly fitted stops."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.change.reid_pairs import pair_lone_kinds
from dovsg.config import Config
from dovsg.mapping.objects import MapObject
from tests.change.test_update_rules import _box


def _unit(cos: float) -> np.ndarray:
    """A unit vector at cosine ``cos`` to (1, 0)."""
    return np.asarray([cos, np.sqrt(1 - cos**2)], dtype=np.float32)


def _small(oid: str, label: str, at: float, cos: float, part: bool = False) -> MapObject:
    vox = _box((at, 0.0, 0.0), (at + 0.08, 0.08, 0.1))
    return MapObject(oid, label, vox, _unit(cos), _unit(1.0), is_part=part)


def test_a_lone_pair_of_one_kind_is_one_object_moved() -> None:
    cfg = Config().change
    duck = _small("o1", "toy duck", 0.0, 1.0)
    moved = _small("o9", "toy duck", 2.0, 0.47)  # below every same_kind threshold
    assert pair_lone_kinds([duck], [moved], cfg) == {"o9": "o1"}
    # a second new duck: either could be it, nothing pairs
    other = _small("o8", "toy duck", 3.0, 0.6)
    assert pair_lone_kinds([duck], [moved, other], cfg) == {}
    # a different kind never pairs, nor a cosine under the floor
    cup = _small("o7", "cup", 2.0, 0.9)
    cup.text_feature = _unit(0.0)
    assert pair_lone_kinds([duck], [cup], cfg) == {}
    assert pair_lone_kinds([duck], [_small("o6", "toy duck", 2.0, 0.2)], cfg) == {}
    # a copy seen from afar keeps few voxels: it still pairs (no size test here)
    far = _small("o5", "toy duck", 2.0, 0.9)
    far.voxels = far.voxels.select(np.arange(len(far.voxels)) < 0.1 * len(duck.voxels))
    assert pair_lone_kinds([duck], [far], cfg) == {"o5": "o1"}


def test_lone_pairs_need_small_whole_objects() -> None:
    cfg = Config().change
    table = MapObject("o1", "table", _box((0, 0, 0), (1.0, 0.5, 0.9)), _unit(1.0), _unit(1.0))
    table2 = MapObject("o9", "table", _box((2, 0, 0), (3.0, 0.5, 0.9)), _unit(0.5), _unit(1.0))
    assert pair_lone_kinds([table], [table2], cfg) == {}
    part = _small("o2", "handle", 0.0, 1.0, part=True)
    part2 = _small("o8", "handle", 1.0, 0.9, part=True)
    assert pair_lone_kinds([part], [part2], cfg) == {}


def test_a_small_object_with_a_few_far_bleed_voxels_still_pairs() -> None:
    from dovsg.change.update_rules import core_extent

    cfg = Config().change
    case = _small("o1", "glasses case", 0.0, 1.0)
    moved = _small("o9", "glasses case", 2.0, 0.6)
    # mask bleed onto the shelf behind it: a few voxels 0.4 and 0.3 m away
    halo = _box((2.5, 0.0, 0.0), (2.52, 0.02, 0.02)).union(_box((1.7, 0.0, 0.0), (1.72, 0.02, 0.0)))
    moved.voxels = moved.voxels.union(halo)
    assert (
        core_extent(moved) < 0.15 < cfg.reid_unseen_max_extent_m < moved.voxels.bounds()[1][0] - 1.7
    )
    assert pair_lone_kinds([case], [moved], cfg) == {"o9": "o1"}
    # an object over max_voxels is not small: its whole box counts
    table = MapObject("o2", "table", _box((0, 0, 0), (1.0, 0.5, 0.9)), _unit(1.0), _unit(1.0))
    assert core_extent(table) == pytest.approx(max(np.subtract(*table.voxels.bounds()[::-1])))


def test_synonymous_labels_pair_by_text() -> None:
    cfg = Config().change
    old = _small("o1", "glasses case", 0.0, 1.0)
    near = _small("o9", "pencil case", 0.1, 0.68)
    near.text_feature = _unit(0.89)
    assert pair_lone_kinds([old], [near], cfg) == {"o9": "o1"}
    near.text_feature = _unit(0.6)
    assert pair_lone_kinds([old], [near], cfg) == {}


def test_stops_that_fit_the_map_poorly_are_flagged() -> None:
    from dovsg.change.pose_check import poorly_fitted

    cfg = Config().change
    summaries = [
        {"adopted": False, "fitness_before": 0.9, "fitness_after": 0.91},
        {"adopted": True, "fitness_before": 0.255, "fitness_after": 0.267},  # 93 deg off
        {"adopted": True, "fitness_before": 0.55, "fitness_after": 0.7},  # refined into place
        {"adopted": False, "fitness_before": 0.5, "fitness_after": 0.7},  # not adopted: 0.5
        {"adopted": False},  # no refinement
    ]
    assert poorly_fitted(summaries, cfg) == [1, 3]
