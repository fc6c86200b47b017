from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.eval.mapping_bench import _pooled, distractors
from dovsg.eval.mapping_quality import (
    GroundTruthInstance,
    ground_truth_instances,
    intersections,
    score_map,
)
from dovsg.fixtures import LABELS
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.objects import MapObject, ObjectMap


def _slab(x0: int, x1: int) -> VoxelSet:
    g = np.stack(np.meshgrid(np.arange(x0, x1), np.arange(5), np.arange(5), indexing="ij"), -1)
    return VoxelSet.from_points((g.reshape(-1, 3) + 0.5) * 0.01, size=0.01)


def _map(*objs: MapObject) -> ObjectMap:
    m = ObjectMap()
    for o in objs:
        m.add(o)
    return m


def test_intersections_match_a_direct_count() -> None:
    rng = np.random.default_rng(0)
    sets = [VoxelSet.from_points(rng.uniform(0, 0.1, (300, 3)), size=0.01) for _ in range(4)]
    got = intersections(sets[:2], sets[2:])
    for i in range(2):
        for j in range(2):
            assert got[i, j] == len(sets[i].intersection(sets[2 + j]))


def test_scores_perfect_split_and_mislabelled() -> None:
    truth = [
        GroundTruthInstance(7, "mug", _slab(0, 10), 5),
        GroundTruthInstance(8, "table", _slab(20, 40), 5),
    ]
    perfect = score_map(
        _map(MapObject("o0", "cup", _slab(0, 10)), MapObject("o1", "table", _slab(20, 40))), truth
    )
    assert (perfect.precision, perfect.recall, perfect.oversegmentation) == (1.0, 1.0, 0.0)
    assert perfect.label_accuracy == 1.0  # "cup" is in the mug's synonym set
    split = score_map(
        _map(
            MapObject("o0", "sofa", _slab(0, 10)),
            MapObject("o1", "table", _slab(20, 28)),
            MapObject("o2", "table", _slab(28, 40)),
        ),
        truth,
    )
    assert [m[:2] for m in split.matches] == [("o0", 7), ("o2", 8)]
    assert split.precision == pytest.approx(2 / 3) and split.recall == 1.0
    assert split.oversegmentation == 0.5  # the table is covered 40 % + 60 % by two objects
    assert split.label_accuracy == 0.5  # a "sofa" is no mug
    empty = score_map(ObjectMap(), truth)
    assert empty.precision == 0.0 and empty.recall == 0.0
    pooled = _pooled({"a": perfect, "b": split})
    assert pooled["recall"] == 1.0 and pooled["precision"] == pytest.approx(4 / 5)
    assert pooled["oversegmentation"] == pytest.approx(1 / 4)


def test_ground_truth_needs_three_frames_and_skips_structure(synthetic) -> None:
    frames, masks = synthetic
    cfg = Config()
    cfg.voxel.size_m = 0.05
    cfg.scan.depth_max_m = 5.0
    inst = {k: {"label": v} for k, v in LABELS.items()}
    truth = ground_truth_instances(zip(frames, masks, strict=True), inst, cfg)
    labels = {t.label for t in truth}
    assert labels == {"table", "box"}  # the cabinet is in 2 frames; floor and walls never
    assert all(t.frames_visible >= 3 and len(t.voxels) >= 10 for t in truth)


def test_distractors_lie_in_the_room() -> None:
    objs = distractors(20, np.zeros(3), np.ones(3), (8, 4), 0.01, seed=1)
    assert len({o.id for o in objs}) == 20
    for o in objs:
        lo, hi = o.bbox()
        assert np.all(lo >= -1e-9) and np.all(hi <= 1 + 1e-9)
        assert o.visual_feature.shape == (8,) and o.text_feature.shape == (4,)


def test_speed_part_reports_every_key_of_the_issue() -> None:
    from dovsg.eval.mapping_bench import speed

    r = speed(Config(), sizes=(10,), n_frames=1)
    for key in ("ms_per_frame", "ms_per_frame_bruteforce", "cpu_ms_per_frame"):
        assert set(r[key]) == {"10"} and r[key]["10"] > 0
    assert r["speedup_vs_bruteforce"]["10"] == pytest.approx(
        r["ms_per_frame_bruteforce"]["10"] / r["ms_per_frame"]["10"]
    )
