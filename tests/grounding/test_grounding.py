from __future__ import annotations

import pytest

from dovsg.config import GroundingConfig
from dovsg.graph import build_graph
from dovsg.graph.layouts import kitchen
from dovsg.planning.grounding import Grounded, NotFound, ground
from tests.word_encoder import WordEncoder


def test_ground_returns_the_object_points_and_target() -> None:
    layout = kitchen()
    graph = build_graph(layout.objects)
    g = ground("the apple", layout.objects.values(), graph, WordEncoder())
    assert isinstance(g, Grounded) and g.id == "apple" and g.score > 0.9
    centres = layout.objects["apple"].voxels.centres()
    assert g.points.shape == centres.shape
    assert g.target_point == pytest.approx(centres.mean(axis=0))
    r = ground("the cup on the tray", layout.objects.values(), graph, WordEncoder())
    assert isinstance(r, Grounded) and r.id == "cup" and r.anchor_id == "tray"


def test_not_found_below_the_score_floor_and_when_excluded() -> None:
    layout = kitchen()
    graph = build_graph(layout.objects)
    nf = ground("the giraffe", layout.objects.values(), graph, WordEncoder())
    assert isinstance(nf, NotFound) and nf.best_score is not None
    assert (
        nf.best_score < GroundingConfig().min_score
        and nf.phrase == "the giraffe"
        and "giraffe" not in nf.reason
    )
    ex = ground(
        "the apple", layout.objects.values(), graph, WordEncoder(), exclude=frozenset({"apple"})
    )
    assert not (isinstance(ex, Grounded) and ex.id == "apple")
    empty = ground("the apple", [], graph, WordEncoder())
    assert isinstance(empty, NotFound) and "no objects" in empty.reason
