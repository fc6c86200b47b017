"""A piece of stored furniture detected under a confused name folds into it; contents do not."""

from __future__ import annotations

import numpy as np

from dovsg.change.update_rules import fold_furniture_pieces
from dovsg.config import Config
from dovsg.mapping.objects import ObjectMap
from tests.change.test_update_rules import _box, _obj


def _text(*weights: float) -> np.ndarray:
    v = np.asarray(weights, dtype=np.float32)
    return v / np.linalg.norm(v)


def test_a_drawer_piece_called_cabinet_folds_into_the_drawer_its_contents_stay() -> None:
    cfg = Config()
    board = _box((0.0, 0.0, 0.2), (0.5, 0.4, 0.21))
    drawer = _obj("o1", "drawer", board.union(_box((0.0, 0.0, 0.2), (0.02, 0.4, 0.3))), part=True)
    drawer.text_feature = _text(1.0, 0.0)
    objects = ObjectMap()
    objects.add(drawer)
    # its left side panel's inner face, detected in one view as "cabinet" (text cosine 0.6)
    piece = _obj("o7", "cabinet", _box((0.02, 0.0, 0.21), (0.03, 0.4, 0.3)))
    piece.text_feature = _text(0.6, 0.8)
    # a pen lying on its bottom board, as close to the drawer's voxels (cosine 0.4)
    pen = _obj("o8", "pen", _box((0.2, 0.1, 0.21), (0.35, 0.12, 0.22)))
    pen.text_feature = _text(0.4, np.sqrt(1 - 0.16))
    for o in (piece, pen):
        objects.add(o)
    drawer.n_detections, piece.n_detections, pen.n_detections = 12, 2, 3
    n_before = len(drawer.voxels)
    assert fold_furniture_pieces(objects, ["o7", "o8"], {"o1"}, cfg) == ["o7"]
    assert "o7" not in objects and "o8" in objects
    assert len(objects["o1"].voxels) == n_before + len(piece.voxels)
    # a like-named new object away from the drawer is a new object
    far = _obj("o9", "cabinet", _box((2.0, 0.0, 0.21), (2.1, 0.4, 0.3)))
    far.text_feature = piece.text_feature
    objects.add(far)
    assert fold_furniture_pieces(objects, ["o9"], {"o1"}, cfg) == []
    # nor does a piece fold into a small whole object that is no furniture
    cup = _obj("o2", "cup", _box((3.0, 0.0, 0.0), (3.5, 0.4, 0.3)))
    cup.text_feature = drawer.text_feature
    objects.add(cup)
    mug = _obj("o3", "mug", _box((3.0, 0.0, 0.3), (3.1, 0.1, 0.31)))
    mug.text_feature = drawer.text_feature
    objects.add(mug)
    assert fold_furniture_pieces(objects, ["o3"], {"o1", "o2"}, cfg) == []
