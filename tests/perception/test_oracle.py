from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pytest

from dovsg.config import PerceptionConfig
from dovsg.fixtures import LABELS
from dovsg.io import NativeScanWriter, open_dataset
from dovsg.perception.oracle import OraclePerception, fragment_of, jitter_mask, perturb
from dovsg.perception.synonyms import similar_to
from dovsg.perception.text import HashingTextEncoder


def _grid_instances(n_side: int = 20, cell: int = 12) -> tuple[np.ndarray, dict[int, str]]:
    """n_side^2 square instances of 8x8 px on a background of id 0."""
    img = np.zeros((n_side * cell, n_side * cell), np.int32)
    labels = {}
    names = ["mug", "table", "book", "gizmo"]  # gizmo has no synonyms
    for k in range(n_side * n_side):
        r, c = divmod(k, n_side)
        img[r * cell + 2 : r * cell + 10, c * cell + 2 : c * cell + 10] = k + 1
        labels[k + 1] = names[k % len(names)]
    return img, labels


def test_realism_rates_match_the_defaults() -> None:
    cfg = PerceptionConfig()
    img, labels = _grid_instances()
    n_frames = 10
    reported = fragments = swapped = swappable = 0
    for f in range(n_frames):
        dets = perturb(img, labels, cfg, np.random.default_rng([0, f]))
        inst = [d for d in dets if d.kind == "instance"]
        reported += len(inst)
        fragments += sum(d.kind == "fragment" for d in dets)
        for d in inst:
            if similar_to(labels[d.instance]):
                swappable += 1
                swapped += d.label != labels[d.instance]
            else:
                assert d.label == labels[d.instance]
    total = n_frames * len(labels)
    assert reported / total == pytest.approx(1 - cfg.oracle_miss_rate, abs=0.03)
    assert fragments / total == pytest.approx(cfg.oracle_fragment_rate, abs=0.02)
    assert swapped / swappable == pytest.approx(cfg.oracle_label_swap_rate, abs=0.025)


def test_masks_stay_within_the_jitter_bound() -> None:
    cfg = PerceptionConfig()
    img, labels = _grid_instances(8)
    kernel = np.ones((5, 5), np.uint8)
    for d in perturb(img, labels, cfg, np.random.default_rng(3)):
        exact = (img == d.instance).astype(np.uint8)
        outer = cv2.dilate(exact, kernel).astype(bool)
        inner = cv2.erode(exact, kernel).astype(bool)
        assert not (d.mask & ~outer).any()
        if d.kind == "instance":
            assert (d.mask | ~inner).all()
        else:
            assert d.mask.sum() < exact.sum() and not (d.mask & ~exact.astype(bool)).any()


def test_jitter_and_fragment_helpers() -> None:
    m = np.zeros((20, 20), bool)
    m[5:15, 5:15] = True
    assert jitter_mask(m, 0) is m
    assert jitter_mask(m, 2).sum() == 14 * 14
    assert jitter_mask(m, -2).sum() == 6 * 6
    piece = fragment_of(m, np.random.default_rng(0))
    assert 0 < piece.sum() < m.sum() and not (piece & ~m).any()


def _oracle(masks: list[np.ndarray], cfg: PerceptionConfig) -> OraclePerception:
    inst = {k: {"label": v} for k, v in LABELS.items()}
    return OraclePerception(inst, lambda i: masks[i], cfg, HashingTextEncoder())


def test_oracle_is_deterministic_and_seeded(synthetic) -> None:
    frames, masks = synthetic
    cfg = PerceptionConfig(max_mask_fraction=1.0)
    a = _oracle(masks, cfg).frame(frames[1])
    b = _oracle(masks, cfg).frame(frames[1])
    assert len(a) == len(b) > 0
    for x, y in zip(a, b, strict=True):
        assert x.label == y.label and x.score == y.score
        assert np.array_equal(x.mask, y.mask)
        assert np.array_equal(x.visual_feature, y.visual_feature)
    runs = [
        [
            (d.label, int(d.mask.sum()))
            for d in _oracle(masks, dataclasses.replace(cfg, seed=s)).frame(frames[1])
        ]
        for s in range(6)
    ]
    assert len({tuple(r) for r in runs}) > 1


def test_features_come_from_pixels_not_ids(synthetic) -> None:
    frames, masks = synthetic
    quiet = PerceptionConfig(
        max_mask_fraction=1.0,
        oracle_miss_rate=0.0,
        oracle_mask_jitter_px=0,
        oracle_label_swap_rate=0.0,
        oracle_fragment_rate=0.0,
    )
    renumber = {1: 11, 2: 12, 3: 13, 4: 14, 5: 15}
    moved = [np.vectorize(renumber.get)(m).astype(np.int32) for m in masks]
    inst = {renumber[k]: {"label": v} for k, v in LABELS.items()}
    a = _oracle(masks, quiet).frame(frames[0])
    b = OraclePerception(inst, lambda i: moved[i], quiet, HashingTextEncoder()).frame(frames[0])
    fa = {d.label: d.visual_feature for d in a}
    fb = {d.label: d.visual_feature for d in b}
    assert fa.keys() == fb.keys() and len(fa) >= 3
    for k in fa:
        assert np.allclose(fa[k], fb[k])
        assert np.isclose(np.linalg.norm(fa[k]), 1.0)


def test_robot_pixels_are_excluded(synthetic) -> None:
    frames, masks = synthetic
    cfg = PerceptionConfig(max_mask_fraction=1.0, oracle_miss_rate=0.0)
    robot = np.zeros_like(masks[0], bool)
    robot[:, : robot.shape[1] // 2] = True
    frame = dataclasses.replace(frames[0], robot_mask=robot)
    dets = _oracle(masks, cfg).frame(frame)
    assert dets and all(not (d.mask & robot).any() for d in dets)


def test_from_a_native_scan_with_ground_truth(synthetic, tmp_path) -> None:
    frames, masks = synthetic
    with NativeScanWriter(tmp_path / "scan") as w:
        for f, m in zip(frames[:2], masks[:2], strict=True):
            w.add(f, gt_mask=m)
        w.set_gt_instances({k: {"label": v} for k, v in LABELS.items()})
    reader = open_dataset(tmp_path / "scan")
    oracle = OraclePerception.from_reader(
        reader, PerceptionConfig(max_mask_fraction=1.0), HashingTextEncoder()
    )
    dets = oracle.frame(reader.frame(1))
    assert dets and {d.label for d in dets} <= set(LABELS.values()) | {
        s for v in LABELS.values() for s in similar_to(v)
    }
    assert all(d.text_feature is not None and d.text_feature.shape == (256,) for d in dets)
    wrong = dataclasses.replace(reader.frame(0), index=1)
    small = dataclasses.replace(
        wrong,
        rgb=wrong.rgb[:10, :10],
        depth=wrong.depth[:10, :10],
        intrinsics=dataclasses.replace(wrong.intrinsics, width=10, height=10),
    )
    with pytest.raises(ValueError, match="does not match"):
        oracle.frame(small)


def test_contained_fragments_are_subtracted_from_their_instance(synthetic) -> None:
    # the paper's post-processing runs on oracle masks too: a fragment's box lies inside its
    # instance's box, so the instance's mask gives the fragment's pixels back
    frames, masks = synthetic
    cfg = PerceptionConfig(
        max_mask_fraction=1.0,
        oracle_miss_rate=0.0,
        oracle_mask_jitter_px=0,
        oracle_fragment_rate=1.0,
    )
    dets = _oracle(masks, cfg).frame(frames[0])
    frags = [d for d in dets if d.meta["kind"] == "fragment"]
    whole = [d for d in dets if d.meta["kind"] == "instance"]
    assert frags and whole
    for f in frags:
        assert f.mask.any()
        assert all(not (w.mask & f.mask).any() for w in whole if w.label == f.label)


def test_jitter_bound_scales_with_the_image_width() -> None:
    from dovsg.perception.oracle import jitter_bound

    cfg = PerceptionConfig()
    assert jitter_bound(cfg, 640) == jitter_bound(cfg, 1280) == 2
    assert jitter_bound(cfg, 320) == 1 and jitter_bound(cfg, 80) == 1
    assert jitter_bound(PerceptionConfig(reference_width=0), 320) == 2
    assert jitter_bound(PerceptionConfig(oracle_mask_jitter_px=0), 320) == 0
