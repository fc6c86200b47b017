"""Detection post-processing of the paper, in numpy (torchvision's NMS does not work here).

Order, per image: class-agnostic NMS on the detector's boxes -> (segmentation) -> masks
lying mostly on robot or held-object pixels (over ``max_excluded_share``) dropped: they show
the robot or its load, and the rim a mask has beyond the held object's silhouette lands on
whatever lies behind it (ours: the demo mapped a held milk carton's rim as streaks on the
floor) -> robot and held-object pixels removed from the other masks -> masks under
``min_mask_pixels`` (scaled by area below ``reference_width``), over ``max_mask_fraction``
of the image (``max_mask_fraction_large`` for furniture labels), or with detector score
under ``min_score`` dropped -> masks of boxes contained in a bigger box subtracted from the
bigger one's mask -> masks left under ``min_mask_pixels`` dropped -> crops for the visual
feature.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import PerceptionConfig
from dovsg.errors import DovsgError
from dovsg.perception.base import Boxes, Image, normalise_rows


class PerceptionInputError(DovsgError):
    """An image, mask or box array of the wrong shape or type handed to perception."""


@dataclass(frozen=True)
class PostprocessParams:
    nms_iou: float = 0.5
    min_mask_pixels: int = 25
    max_mask_fraction: float = 0.3
    min_score: float = 0.25
    contained_inner: float = 0.8
    contained_outer: float = 0.7
    masked_crop_weight: float = 0.75
    crop_padding_px: int = 20
    max_detections: int = 100
    large_classes: frozenset[str] = frozenset()
    max_mask_fraction_large: float = 1.0
    reference_width: int = 0
    max_excluded_share: float = 1.0

    def min_pixels(self, width: int) -> int:
        """``min_mask_pixels`` for an image ``width`` wide: scaled by area below the reference
        width (ours: 25 px at 640x480 is a mug at 4 m; at 320x240 the same mug has 6 px)."""
        if self.reference_width <= 0 or width >= self.reference_width:
            return self.min_mask_pixels
        return max(1, round(self.min_mask_pixels * (width / self.reference_width) ** 2))

    @classmethod
    def from_config(cls, cfg: PerceptionConfig) -> PostprocessParams:
        from dovsg.perception.synonyms import similar_to

        large = {c for name in cfg.large_classes for c in (name, *similar_to(name))}
        return cls(
            nms_iou=cfg.nms_iou,
            min_mask_pixels=cfg.min_mask_pixels,
            max_mask_fraction=cfg.max_mask_fraction,
            min_score=cfg.min_score,
            contained_inner=cfg.contained_inner,
            contained_outer=cfg.contained_outer,
            masked_crop_weight=cfg.masked_crop_weight,
            crop_padding_px=cfg.crop_padding_px,
            max_detections=cfg.max_detections,
            large_classes=frozenset(large),
            max_mask_fraction_large=cfg.max_mask_fraction_large,
            reference_width=cfg.reference_width,
            max_excluded_share=cfg.max_excluded_share,
        )


# ---- boxes ---------------------------------------------------------------------------------
def box_area(boxes: NDArray[Any]) -> NDArray[np.float64]:
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    return (b[:, 2] - b[:, 0]).clip(min=0) * (b[:, 3] - b[:, 1]).clip(min=0)


def box_intersection(a: NDArray[Any], b: NDArray[Any]) -> NDArray[np.float64]:
    """(N, M) intersection areas of pixel boxes x0, y0, x1, y1."""
    a64 = np.asarray(a, np.float64).reshape(-1, 4)
    b64 = np.asarray(b, np.float64).reshape(-1, 4)
    # per coordinate, so the temporaries are (N, M), not (N, M, 2)
    iw = np.minimum(a64[:, None, 2], b64[None, :, 2]) - np.maximum(a64[:, None, 0], b64[None, :, 0])
    ih = np.minimum(a64[:, None, 3], b64[None, :, 3]) - np.maximum(a64[:, None, 1], b64[None, :, 1])
    return np.clip(iw, 0, None, out=iw) * np.clip(ih, 0, None, out=ih)


def box_iou(a: NDArray[Any], b: NDArray[Any]) -> NDArray[np.float64]:
    inter = box_intersection(a, b)
    union = box_area(a)[:, None] + box_area(b)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)


def nms(boxes: NDArray[Any], scores: NDArray[Any], iou_threshold: float) -> NDArray[np.int64]:
    """Class-agnostic greedy NMS: indices of kept boxes, highest score first.

    A box is suppressed by a kept, higher-scoring box with IoU > ``iou_threshold`` (strict, as
    in torchvision). Each kept box is compared with the lower-scoring ones in one vector
    operation, so memory stays O(N) (an untrained OWLv2 can return thousands of boxes).
    """
    b = np.asarray(boxes, np.float64).reshape(-1, 4)
    s = np.asarray(scores, np.float64).reshape(-1)
    if len(b) != len(s):
        raise PerceptionInputError(f"nms: {len(b)} boxes but {len(s)} scores")
    order = np.argsort(-s, kind="stable")
    b = b[order]
    area = box_area(b)
    suppressed = np.zeros(len(b), bool)
    keep = []
    for i in range(len(b)):
        if suppressed[i]:
            continue
        keep.append(i)
        rest = b[i + 1 :]
        iw = np.minimum(b[i, 2], rest[:, 2]) - np.maximum(b[i, 0], rest[:, 0])
        ih = np.minimum(b[i, 3], rest[:, 3]) - np.maximum(b[i, 1], rest[:, 1])
        inter = iw.clip(min=0) * ih.clip(min=0)
        union = area[i] + area[i + 1 :] - inter
        iou = np.where(union > 0, inter / np.maximum(union, 1e-12), 0.0)
        suppressed[i + 1 :] |= iou > iou_threshold
    return order[np.asarray(keep, np.int64)].astype(np.int64)


def boxes_from_masks(masks: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Tight pixel boxes (x0, y0, x1 + 1, y1 + 1) of each mask; zeros for empty masks."""
    m = np.asarray(masks, bool).reshape(len(masks), *np.shape(masks)[1:])
    n = m.shape[0]
    out = np.zeros((n, 4), np.float32)
    if n == 0:
        return out
    rows: NDArray[np.bool_] = np.any(m, axis=2)
    cols: NDArray[np.bool_] = np.any(m, axis=1)
    has = np.any(rows, axis=1)
    h, w = m.shape[1:]
    out[:, 1] = np.where(has, rows.argmax(axis=1), 0)
    out[:, 3] = np.where(has, h - rows[:, ::-1].argmax(axis=1), 0)
    out[:, 0] = np.where(has, cols.argmax(axis=1), 0)
    out[:, 2] = np.where(has, w - cols[:, ::-1].argmax(axis=1), 0)
    return out


# ---- masks ---------------------------------------------------------------------------------
def check_masks(masks: NDArray[Any], image_shape: tuple[int, ...], what: str) -> NDArray[np.bool_]:
    masks = np.asarray(masks)
    if masks.ndim != 3 or masks.shape[1:] != tuple(image_shape[:2]):
        raise PerceptionInputError(
            f"{what}: masks of shape {masks.shape} do not match the image {tuple(image_shape[:2])}"
        )
    return masks.astype(bool, copy=False)


def exclude_pixels(
    masks: NDArray[np.bool_], excluded: NDArray[np.bool_] | None
) -> NDArray[np.bool_]:
    """Masks without the excluded pixels (the robot's body, a held object)."""
    if excluded is None:
        return masks
    excluded = np.asarray(excluded, bool)
    if excluded.shape != masks.shape[1:]:
        raise PerceptionInputError(
            f"excluded-pixel mask of shape {excluded.shape} "
            f"does not match the image {masks.shape[1:]}"
        )
    return masks & ~excluded[None]


def mask_filter(
    masks: NDArray[np.bool_],
    scores: NDArray[Any],
    params: PostprocessParams,
    labels: Sequence[str] | None = None,
) -> NDArray[np.bool_]:
    """Which detections survive: enough pixels, not too much of the image, confident enough.

    A detection whose label is one of ``params.large_classes`` (furniture) may cover up to
    ``max_mask_fraction_large`` of the image (ours): the paper's 30 % limit removes background
    boxes, but it also removes every close view of a bed or a wardrobe.
    """
    area = masks.sum(axis=(1, 2))
    image_pixels = masks.shape[1] * masks.shape[2]
    scores = np.asarray(scores, np.float64)
    limit = np.full(len(masks), params.max_mask_fraction)
    if labels is not None and params.large_classes:
        if len(labels) != len(masks):
            raise PerceptionInputError(f"{len(masks)} masks but {len(labels)} labels")
        large = np.array([label in params.large_classes for label in labels], dtype=bool)
        limit[large] = max(params.max_mask_fraction, params.max_mask_fraction_large)
    return (
        (area >= params.min_pixels(masks.shape[2]))
        & (area <= limit * image_pixels)
        & (scores >= params.min_score)
    )


def contained_pairs(boxes: Boxes, inner: float, outer: float) -> NDArray[np.bool_]:
    """(N, N) ``c[i, j]``: box j lies inside box i.

    intersection / area_j > ``inner`` (j is mostly within i) and intersection / area_i <
    ``outer`` (i is clearly bigger than j, so near-duplicates do not erase each other).
    """
    inter = box_intersection(boxes, boxes)
    area = box_area(boxes)
    with np.errstate(divide="ignore", invalid="ignore"):
        share_of_j = np.where(area[None, :] > 0, inter / area[None, :], 0.0)
        share_of_i = np.where(area[:, None] > 0, inter / area[:, None], 1.0)
    c = (share_of_j > inner) & (share_of_i < outer)
    np.fill_diagonal(c, False)
    return c


def subtract_contained(
    boxes: Boxes, masks: NDArray[np.bool_], inner: float = 0.8, outer: float = 0.7
) -> NDArray[np.bool_]:
    """Remove each contained box's mask from its container's mask (a cup off the table).

    One matrix product over flattened masks, restricted to the containers and the contained:
    pixel p leaves mask i when any j contained in i covers p.
    """
    n = len(masks)
    if n < 2:
        return masks
    c = contained_pairs(boxes, inner, outer)
    rows, cols = c.any(axis=1), c.any(axis=0)
    if not rows.any():
        return masks
    flat = masks.reshape(n, -1).copy()
    pairs = c[np.ix_(rows, cols)].astype(np.float32)
    covered = (pairs @ flat[cols].astype(np.float32)) > 0
    flat[rows] &= ~covered
    return flat.reshape(masks.shape)


@dataclass
class Kept:
    """What survives post-processing: indices into the detector's output and final masks."""

    index: NDArray[np.int64]
    masks: NDArray[np.bool_]
    boxes: NDArray[np.float32]
    mask_scores: NDArray[np.float32]


def select_boxes(
    boxes: Boxes, scores: NDArray[Any], params: PostprocessParams
) -> NDArray[np.int64]:
    """Class-agnostic NMS, then the ``max_detections`` best (bounds the segmenter's cost)."""
    keep = nms(boxes, scores, params.nms_iou)
    return keep[: params.max_detections] if params.max_detections > 0 else keep


def filter_segments(
    boxes: Boxes,
    scores: NDArray[Any],
    masks: NDArray[Any],
    mask_scores: NDArray[Any],
    image_shape: tuple[int, ...],
    params: PostprocessParams,
    excluded: NDArray[np.bool_] | None = None,
    labels: Sequence[str] | None = None,
) -> Kept:
    """Everything between the segmenter and the encoder (see the module docstring)."""
    masks = check_masks(masks, image_shape, "segmenter output")
    boxes = np.asarray(boxes, np.float32).reshape(-1, 4)
    if not (len(boxes) == len(masks) == len(scores) == len(mask_scores)):
        raise PerceptionInputError(
            f"{len(boxes)} boxes, {len(scores)} scores, {len(masks)} masks, "
            f"{len(mask_scores)} mask scores: counts differ"
        )
    # the pixel counts are only needed when some pixels are excluded and the rule is on
    counted = excluded is not None and params.max_excluded_share < 1.0
    total = masks.sum(axis=(1, 2)) if counted else None
    masks = exclude_pixels(masks, excluded)
    on_robot = np.zeros(len(masks), dtype=bool)
    if total is not None:
        on_robot = masks.sum(axis=(1, 2)) < (1.0 - params.max_excluded_share) * total
    index = np.flatnonzero(mask_filter(masks, scores, params, labels) & ~on_robot)
    sub = subtract_contained(
        boxes[index], masks[index], params.contained_inner, params.contained_outer
    )
    left = sub.sum(axis=(1, 2)) >= params.min_pixels(masks.shape[2])
    index, sub = index[left], sub[left]
    return Kept(
        index=index.astype(np.int64),
        masks=sub,
        boxes=boxes_from_masks(sub),
        mask_scores=np.asarray(mask_scores, np.float32)[index],
    )


# ---- crops and the visual feature ---------------------------------------------------------
def padded_bounds(box: NDArray[Any], padding: int, height: int, width: int) -> tuple[int, ...]:
    """Integer crop bounds (x0, y0, x1, y1) of ``box`` grown by ``padding``, inside the image,
    at least one pixel wide and high."""
    x0 = int(np.clip(np.floor(box[0]) - padding, 0, width - 1))
    y0 = int(np.clip(np.floor(box[1]) - padding, 0, height - 1))
    x1 = int(np.clip(np.ceil(box[2]) + padding, x0 + 1, width))
    y1 = int(np.clip(np.ceil(box[3]) + padding, y0 + 1, height))
    return x0, y0, x1, y1


def crops(
    image: Image, masks: NDArray[np.bool_], boxes: Boxes, padding: int
) -> tuple[list[Image], list[Image]]:
    """Per detection: the padded crop with the background blacked out, and the plain one."""
    height, width = image.shape[:2]
    masked, plain = [], []
    for mask, box in zip(masks, np.asarray(boxes), strict=True):
        x0, y0, x1, y1 = padded_bounds(box, padding, height, width)
        crop = image[y0:y1, x0:x1]
        plain.append(crop.copy())
        masked.append(np.where(mask[y0:y1, x0:x1, None], crop, 0).astype(np.uint8))
    return masked, plain


def fuse_visual(
    masked: NDArray[Any], plain: NDArray[Any], masked_weight: float = 0.75
) -> NDArray[np.float32]:
    """normalise(w x masked-crop embedding + (1 - w) x padded-crop embedding)."""
    m, p = normalise_rows(masked), normalise_rows(plain)
    if m.shape != p.shape:
        raise PerceptionInputError(f"embeddings of shape {m.shape} and {p.shape} differ")
    return normalise_rows(masked_weight * m + (1.0 - masked_weight) * p)
