"""Detection post-processing on hand-made boxes and masks (no models)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dovsg.config import PerceptionConfig
from dovsg.perception.postprocess import (
    PerceptionInputError,
    PostprocessParams,
    box_iou,
    boxes_from_masks,
    contained_pairs,
    crops,
    exclude_pixels,
    filter_segments,
    fuse_visual,
    mask_filter,
    nms,
    padded_bounds,
    select_boxes,
    subtract_contained,
)

PARAMS = PostprocessParams()


def rect_mask(h: int, w: int, x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    m = np.zeros((h, w), bool)
    m[y0:y1, x0:x1] = True
    return m


def test_params_from_config_are_the_papers() -> None:
    p = PostprocessParams.from_config(PerceptionConfig())
    assert (p.nms_iou, p.min_mask_pixels, p.max_mask_fraction, p.min_score) == (0.5, 25, 0.3, 0.25)
    assert (p.contained_inner, p.contained_outer) == (0.8, 0.7)
    assert (p.masked_crop_weight, p.crop_padding_px) == (0.75, 20)


def test_box_iou_known_values() -> None:
    a = np.array([[0, 0, 10, 10]], np.float32)
    b = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [10, 10, 20, 20], [2, 2, 4, 4]], np.float32)
    iou = box_iou(a, b)
    assert iou.shape == (1, 4)
    np.testing.assert_allclose(iou[0], [1.0, 50 / 150, 0.0, 4 / 100])


def test_box_iou_degenerate_box_is_zero() -> None:
    assert box_iou(np.array([[3, 3, 3, 3.0]]), np.array([[3, 3, 3, 3.0]]))[0, 0] == 0.0


def test_nms_suppresses_overlaps_class_agnostically() -> None:
    boxes = np.array(
        [
            [0, 0, 10, 10],  # 0: best
            [1, 0, 11, 10],  # 1: IoU 0.82 with 0 -> suppressed
            [20, 20, 30, 30],  # 2: disjoint -> kept
            [0, 0, 10, 20],  # 3: IoU exactly 0.5 with 0 -> kept (strict >)
        ],
        np.float32,
    )
    scores = np.array([0.9, 0.95 - 0.1, 0.5, 0.7])
    keep = nms(boxes, scores, 0.5)
    assert keep.tolist() == [0, 3, 2]
    assert keep.dtype == np.int64


def test_nms_suppressed_box_does_not_suppress_others() -> None:
    # A suppresses B; B overlaps C a lot but A and C overlap little: C must survive.
    boxes = np.array([[0, 0, 10, 10], [4, 0, 14, 10], [8, 0, 18, 10]], np.float32)
    keep = nms(boxes, np.array([0.9, 0.8, 0.7]), 0.3)
    assert keep.tolist() == [0, 2]


def test_nms_empty_and_bad_input() -> None:
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).size == 0
    with pytest.raises(PerceptionInputError, match="3 boxes but 2 scores"):
        nms(np.zeros((3, 4)), np.zeros(2), 0.5)


def _nms_reference(boxes: np.ndarray, scores: np.ndarray, thr: float) -> list[int]:
    order = sorted(range(len(scores)), key=lambda i: (-scores[i], i))
    kept: list[int] = []
    for i in order:
        if all(box_iou(boxes[i : i + 1], boxes[j : j + 1])[0, 0] <= thr for j in kept):
            kept.append(i)
    return kept


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 25), st.integers(0, 10_000), st.sampled_from([0.3, 0.5, 0.7]))
def test_nms_matches_a_reference_and_leaves_no_overlap(n: int, seed: int, thr: float) -> None:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 50, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(1, 30, (n, 2))], axis=1)
    scores = rng.permutation(n).astype(float)  # distinct scores: one valid answer
    keep = nms(boxes, scores, thr)
    assert keep.tolist() == _nms_reference(boxes, scores, thr)
    iou = box_iou(boxes[keep], boxes[keep])
    np.fill_diagonal(iou, 0)
    assert (iou <= thr).all()


def test_select_boxes_caps_after_nms() -> None:
    boxes = np.array([[i * 20, 0, i * 20 + 10, 10] for i in range(5)], np.float32)
    scores = np.array([0.1, 0.5, 0.3, 0.9, 0.2])
    keep = select_boxes(boxes, scores, PostprocessParams(max_detections=2))
    assert keep.tolist() == [3, 1]


def test_mask_filter_thresholds_are_inclusive_at_the_paper_values() -> None:
    h, w = 20, 50  # 1000 px: 30 % = 300 px
    masks = np.zeros((6, h, w), bool)
    masks[0].flat[:24] = True  # under 25 px: dropped
    masks[1].flat[:25] = True  # exactly 25: kept
    masks[2].flat[:300] = True  # exactly 30 %: kept
    masks[3].flat[:301] = True  # over 30 %: dropped
    masks[4].flat[:100] = True  # score 0.24: dropped
    masks[5].flat[:100] = True  # score 0.25: kept
    scores = np.array([0.9, 0.9, 0.9, 0.9, 0.24, 0.25])
    assert mask_filter(masks, scores, PARAMS).tolist() == [False, True, True, False, False, True]


def test_contained_pairs_inner_outer_rule() -> None:
    boxes = np.array(
        [
            [0, 0, 100, 100],  # 0: table
            [10, 10, 20, 20],  # 1: cup, inside 0
            [90, 90, 110, 110],  # 2: only a quarter inside 0: not contained
            [0, 0, 95, 95],  # 3: near-duplicate of 0 (inter/area_0 = 0.9 >= 0.7)
        ],
        np.float32,
    )
    c = contained_pairs(boxes, 0.8, 0.7)
    assert c.dtype == bool and c.shape == (4, 4)
    assert c[0, 1] and c[3, 1]
    assert not c[0, 2] and not c[0, 3] and not c[3, 0]
    assert not c[1].any() and not c.diagonal().any()


def test_subtract_contained_removes_the_cup_from_the_table() -> None:
    h, w = 60, 80
    table = rect_mask(h, w, 0, 0, 80, 60)
    cup = rect_mask(h, w, 10, 10, 20, 20)
    other = rect_mask(h, w, 60, 40, 80, 60)
    boxes = np.array([[0, 0, 80, 60], [10, 10, 20, 20], [55, 35, 85, 65]], np.float32)
    out = subtract_contained(boxes, np.stack([table, cup, other]), 0.8, 0.7)
    assert out.dtype == bool
    assert not (out[0] & cup).any()  # the cup's pixels left the table
    # the third box sticks out of the table (inter/area = 25/900 * ...) -> not subtracted
    assert (out[0] & other).sum() == other.sum()
    assert out[0].sum() == table.sum() - cup.sum()
    np.testing.assert_array_equal(out[1], cup)  # the contained mask is untouched


def test_subtract_contained_single_and_no_pairs_are_unchanged() -> None:
    m = rect_mask(10, 10, 0, 0, 5, 5)[None]
    assert subtract_contained(np.array([[0, 0, 5, 5.0]]), m) is m
    two = np.stack([rect_mask(10, 10, 0, 0, 4, 4), rect_mask(10, 10, 6, 6, 10, 10)])
    out = subtract_contained(np.array([[0, 0, 4, 4], [6, 6, 10, 10.0]]), two)
    np.testing.assert_array_equal(out, two)


def test_exclude_pixels_and_shape_check() -> None:
    masks = np.ones((2, 8, 8), bool)
    robot = rect_mask(8, 8, 0, 0, 8, 4)
    out = exclude_pixels(masks, robot)
    assert out.sum() == 2 * 32 and not (out & robot).any()
    assert exclude_pixels(masks, None) is masks
    with pytest.raises(PerceptionInputError, match="does not match"):
        exclude_pixels(masks, np.zeros((4, 4), bool))


def test_filter_segments_end_to_end() -> None:
    h, w = 60, 80
    table = rect_mask(h, w, 0, 20, 60, 60)  # 2400 px = 50 %: over 30 % -> dropped
    shelf = rect_mask(h, w, 0, 0, 40, 30)  # 1200 px = 25 %
    cup = rect_mask(h, w, 5, 5, 15, 15)  # inside the shelf box
    held = rect_mask(h, w, 60, 0, 70, 10)  # fully under the held-object mask
    tiny = rect_mask(h, w, 70, 50, 74, 54)  # 16 px
    weak = rect_mask(h, w, 50, 0, 58, 8)  # score too low
    masks = np.stack([table, shelf, cup, held, tiny, weak])
    boxes = np.array(
        [
            [0, 20, 60, 60],
            [0, 0, 40, 30],
            [5, 5, 15, 15],
            [60, 0, 70, 10],
            [70, 50, 74, 54],
            [50, 0, 58, 8],
        ],
        np.float32,
    )
    scores = np.array([0.9, 0.8, 0.7, 0.9, 0.9, 0.1])
    mask_scores = np.linspace(0.5, 1.0, 6)
    excluded = held.copy()
    kept = filter_segments(boxes, scores, masks, mask_scores, (h, w, 3), PARAMS, excluded)
    assert kept.index.tolist() == [1, 2]
    assert kept.masks.shape == (2, h, w) and kept.masks.dtype == bool
    assert kept.masks[0].sum() == shelf.sum() - cup.sum()
    np.testing.assert_array_equal(kept.boxes[1], [5, 5, 15, 15])
    np.testing.assert_allclose(kept.mask_scores, mask_scores[[1, 2]])
    assert not (kept.masks & excluded).any()


def test_filter_segments_drops_masks_emptied_by_subtraction() -> None:
    h, w = 40, 40
    outer = rect_mask(h, w, 10, 10, 20, 20)  # its pixels are all inside the inner box's mask
    inner = rect_mask(h, w, 10, 10, 20, 20)
    boxes = np.array([[0, 0, 30, 30], [10, 10, 20, 20]], np.float32)
    kept = filter_segments(
        boxes, np.array([0.9, 0.9]), np.stack([outer, inner]), np.ones(2), (h, w), PARAMS
    )
    assert kept.index.tolist() == [1]


def test_filter_segments_rejects_bad_shapes() -> None:
    with pytest.raises(PerceptionInputError, match="do not match the image"):
        filter_segments(np.zeros((1, 4)), [1.0], np.zeros((1, 5, 5)), [1.0], (6, 6, 3), PARAMS)
    with pytest.raises(PerceptionInputError, match="counts differ"):
        filter_segments(np.zeros((2, 4)), [1.0], np.zeros((1, 5, 5)), [1.0], (5, 5, 3), PARAMS)


def test_boxes_from_masks() -> None:
    m = np.stack([rect_mask(10, 12, 2, 3, 7, 9), np.zeros((10, 12), bool)])
    b = boxes_from_masks(m)
    assert b.dtype == np.float32
    np.testing.assert_array_equal(b, [[2, 3, 7, 9], [0, 0, 0, 0]])


def test_padded_bounds_clip_and_stay_non_empty() -> None:
    assert padded_bounds(np.array([30, 30, 40, 40.0]), 20, 100, 100) == (10, 10, 60, 60)
    assert padded_bounds(np.array([5, 5, 95, 95.0]), 20, 100, 100) == (0, 0, 100, 100)
    x0, y0, x1, y1 = padded_bounds(np.array([99, 99, 99, 99.0]), 0, 100, 100)
    assert x1 > x0 and y1 > y0 and x1 <= 100 and y1 <= 100


def test_crops_blacken_only_outside_the_mask() -> None:
    rng = np.random.default_rng(0)
    image = rng.integers(1, 255, (60, 80, 3), dtype=np.uint8)  # no zero pixels
    mask = rect_mask(60, 80, 30, 20, 40, 30)
    masked, plain = crops(image, mask[None], np.array([[30, 20, 40, 30]], np.float32), 20)
    assert masked[0].shape == plain[0].shape == (50, 50, 3)
    np.testing.assert_array_equal(plain[0], image[0:50, 10:60])
    inside = mask[0:50, 10:60]
    np.testing.assert_array_equal(masked[0][inside], plain[0][inside])
    assert (masked[0][~inside] == 0).all()
    assert masked[0].dtype == np.uint8


def test_fuse_visual_weights_and_norm() -> None:
    rng = np.random.default_rng(1)
    m, p = rng.normal(size=(4, 8)), rng.normal(size=(4, 8))
    fused = fuse_visual(m, p, 0.75)
    assert fused.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(fused, axis=1), 1.0, atol=1e-6)
    mn = m / np.linalg.norm(m, axis=1, keepdims=True)
    pn = p / np.linalg.norm(p, axis=1, keepdims=True)
    expect = 0.75 * mn + 0.25 * pn
    expect /= np.linalg.norm(expect, axis=1, keepdims=True)
    np.testing.assert_allclose(fused, expect, atol=1e-6)
    np.testing.assert_allclose(fuse_visual(m, m), mn, atol=1e-6)
    with pytest.raises(PerceptionInputError):
        fuse_visual(m, p[:, :4])


def test_filter_segments_with_nothing_left() -> None:
    none = filter_segments(np.zeros((0, 4)), [], np.zeros((0, 8, 8)), [], (8, 8, 3), PARAMS)
    assert none.index.size == 0 and none.masks.shape == (0, 8, 8) and none.boxes.shape == (0, 4)
    weak = filter_segments(
        np.array([[0, 0, 8, 8.0]]), [0.1], np.ones((1, 8, 8)), [1.0], (8, 8, 3), PARAMS
    )
    assert weak.index.size == 0 and weak.masks.shape == (0, 8, 8)


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 10), st.integers(0, 10_000))
def test_subtract_contained_matches_pairwise_reference(n: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = 32, 40
    xy = rng.integers(0, 30, (n, 2))
    boxes = np.concatenate([xy, xy + rng.integers(2, 20, (n, 2))], axis=1).astype(np.float32)
    boxes[0] = [0, 0, w, h]  # a big container makes containment likely
    masks = rng.random((n, h, w)) < 0.5
    out = subtract_contained(boxes, masks, 0.8, 0.7)
    c = contained_pairs(boxes, 0.8, 0.7)
    expect = masks.copy()
    for i in range(n):
        for j in range(n):
            if c[i, j]:
                expect[i] &= ~masks[j]  # always the original mask j, not an updated one
    np.testing.assert_array_equal(out, expect)
    assert out is not masks or not c.any()


def test_furniture_labels_may_fill_the_image() -> None:
    masks = np.zeros((3, 20, 50), bool)
    masks[:, :, :30] = True  # 60 % of the image
    scores = np.full(3, 0.9)
    params = PostprocessParams.from_config(PerceptionConfig())
    assert "mattress" in params.large_classes  # a synonym of bed
    kept = mask_filter(masks, scores, params, ["bed", "mug", "mattress"])
    assert kept.tolist() == [True, False, True]
    # without labels (or with the limit at the paper's value) the 30 % rule holds for all
    assert not mask_filter(masks, scores, params).any()
    strict = PostprocessParams.from_config(PerceptionConfig(max_mask_fraction_large=0.3))
    assert not mask_filter(masks, scores, strict, ["bed", "mug", "bed"]).any()
    with pytest.raises(PerceptionInputError):
        mask_filter(masks, scores, params, ["bed"])


def test_min_mask_pixels_scale_with_the_image_area_below_the_reference() -> None:
    params = PostprocessParams.from_config(PerceptionConfig())
    assert params.min_pixels(640) == params.min_pixels(1280) == 25
    assert params.min_pixels(320) == 6  # 25 / 4
    assert PostprocessParams.from_config(PerceptionConfig(reference_width=0)).min_pixels(320) == 25
    masks = np.zeros((2, 240, 320), bool)
    masks[0].flat[:6] = True
    masks[1].flat[:5] = True
    assert mask_filter(masks, np.ones(2), params).tolist() == [True, False]


def test_masks_mostly_on_the_held_object_are_dropped() -> None:
    h, w = 60, 80
    held = rect_mask(h, w, 30, 20, 50, 40)  # the held object's silhouette (400 px)
    rim = rect_mask(h, w, 28, 18, 52, 42)  # the detector's mask of it, 2 px too wide
    mug = rect_mask(h, w, 5, 5, 25, 25)  # 400 px, a quarter of it behind the gripper
    held_and_mug_corner = held | rect_mask(h, w, 15, 15, 25, 25)
    masks = np.stack([rim, mug])
    boxes = np.array([[28, 18, 52, 42], [5, 5, 25, 25]], np.float32)
    scores = np.array([0.9, 0.9])
    params = PostprocessParams.from_config(PerceptionConfig())
    assert params.max_excluded_share == 0.5
    kept = filter_segments(boxes, scores, masks, scores, (h, w, 3), params, held_and_mug_corner)
    assert kept.index.tolist() == [1]  # the rim (176 px left of 576) is not mapped
    assert kept.masks[0].sum() == mug.sum() - 100
    # without the rule the rim survives the pixel removal
    off = PostprocessParams.from_config(PerceptionConfig(max_excluded_share=1.0))
    kept = filter_segments(boxes, scores, masks, scores, (h, w, 3), off, held_and_mug_corner)
    assert kept.index.tolist() == [0, 1]
