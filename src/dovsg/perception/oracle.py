"""The oracle perception back end: detections from a simulated scan's ground truth.

Masks and labels come from the ``gt/`` sidecar (instance masks + instance -> label), made
imperfect with the realism defaults of ``perception.oracle_*`` (issue 6):

- each instance is missed in a frame with probability 0.10;
- each reported mask is eroded or dilated by k pixels, k uniform in [-2, 2] at 640 px width
  (scaled with the width below ``perception.reference_width``: [-1, 1] at 320x240);
- its label is replaced with probability 0.05 by a synonym or similar class
  (:mod:`dovsg.perception.synonyms`);
- with probability 0.05 a spurious fragment (the pixels of a random sub-window of the
  instance's box, 20-60 % of its width and height) is reported as its own detection.

Scores are uniform in [0.5, 1.0] (fragments [0.3, 0.7]). The robot's and the held object's
pixels are removed and the paper's post-processing after segmentation applied exactly as for
the model back ends (``postprocess.filter_segments``: mask-size and score filters, then the
masks of contained boxes subtracted from their containers, so a drawer's dilated mask gives
its handle's pixels back).
Visual features come from the crop pixels only (:mod:`dovsg.perception.pixelstats`, masked
and padded crops mixed 0.75 / 0.25 as for CLIP), never from the instance id; text features
from the configured text encoder. Everything is deterministic given ``perception.seed`` and
the frame: scan frames are seeded by their index; a robot observation's views (frames with an
``observation_id``) also by a digest of the observation id and the depth image, so two
observations that reuse the same view indices (every observation folder starts at view 0) draw
independent misses and jitter, while the same folder read twice gives the same detections.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from dovsg.config import PerceptionConfig
from dovsg.perception.base import Detection, TextEncoder
from dovsg.perception.pixelstats import PixelStatsEncoder
from dovsg.perception.postprocess import (
    PostprocessParams,
    boxes_from_masks,
    filter_segments,
    fuse_visual,
)
from dovsg.perception.synonyms import similar_to
from dovsg.types import RGBDFrame

GtMaskSource = Callable[[int], NDArray[np.integer[Any]]]


@dataclass
class NoisyDetection:
    mask: NDArray[np.bool_]
    label: str
    score: float
    instance: int
    kind: str  # "instance" | "fragment"


def jitter_mask(mask: NDArray[np.bool_], k: int) -> NDArray[np.bool_]:
    """Dilate (k > 0) or erode (k < 0) by |k| pixels with a square kernel."""
    if k == 0:
        return mask
    kernel = np.ones((2 * abs(k) + 1, 2 * abs(k) + 1), np.uint8)
    op = cv2.dilate if k > 0 else cv2.erode
    return op(mask.astype(np.uint8), kernel, borderValue=0).astype(bool)


def fragment_of(mask: NDArray[np.bool_], rng: np.random.Generator) -> NDArray[np.bool_]:
    """The mask's pixels inside a random sub-window of its box."""
    ys, xs = np.nonzero(mask)
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    fh = max(1, round(float(y1 - y0) * rng.uniform(0.2, 0.6)))
    fw = max(1, round(float(x1 - x0) * rng.uniform(0.2, 0.6)))
    top = int(rng.integers(y0, max(y0 + 1, y1 - fh + 1)))
    left = int(rng.integers(x0, max(x0 + 1, x1 - fw + 1)))
    window = np.zeros_like(mask)
    window[top : top + fh, left : left + fw] = True
    return mask & window


def jitter_bound(cfg: PerceptionConfig, width: int) -> int:
    """``oracle_mask_jitter_px`` at ``width``: scaled by width below ``reference_width``
    (a segmenter's masks are upsampled from a fixed low-resolution grid, so its boundary
    error is a share of the image, not a pixel count), never under 1 px when jitter is on."""
    px = cfg.oracle_mask_jitter_px
    ref = cfg.reference_width
    if px <= 0 or ref <= 0 or width >= ref:
        return px
    return max(1, round(px * width / ref))


def perturb(
    instance_mask: NDArray[np.integer[Any]],
    labels: Mapping[int, str],
    cfg: PerceptionConfig,
    rng: np.random.Generator,
) -> list[NoisyDetection]:
    """The noisy detections of one ground-truth instance image (see the module docstring)."""
    ids = [int(i) for i in np.unique(instance_mask) if int(i) in labels]
    jitter = jitter_bound(cfg, instance_mask.shape[1])
    out: list[NoisyDetection] = []
    for iid in ids:
        # draw every random number for every instance so one choice does not shift the others
        missed = rng.random() < cfg.oracle_miss_rate
        k = int(rng.integers(-jitter, jitter + 1))
        swap = rng.random() < cfg.oracle_label_swap_rate
        pick = rng.random()
        frag = rng.random() < cfg.oracle_fragment_rate
        score = float(rng.uniform(0.5, 1.0))
        frag_seed = int(rng.integers(1 << 31))
        if missed:
            continue
        exact = instance_mask == iid
        label = labels[iid]
        options = similar_to(label)
        if swap and options:
            label = options[min(int(pick * len(options)), len(options) - 1)]
        out.append(NoisyDetection(jitter_mask(exact, k), label, score, iid, "instance"))
        if frag:
            frng = np.random.default_rng(frag_seed)
            piece = fragment_of(exact, frng)
            out.append(
                NoisyDetection(piece, labels[iid], float(frng.uniform(0.3, 0.7)), iid, "fragment")
            )
    return out


def noise_seed(seed: int, frame: RGBDFrame) -> list[int]:
    """Entropy for one frame's noise draw (see the module docstring)."""
    if frame.observation_id is None:
        return [seed, frame.index]
    digest = hashlib.blake2b(frame.observation_id.encode("utf-8"), digest_size=8)
    digest.update(np.ascontiguousarray(frame.depth).tobytes())
    return [seed, frame.index, int.from_bytes(digest.digest(), "little")]


class OraclePerception:
    """``frame(frame) -> list[Detection]`` from ground-truth masks, with realism noise."""

    def __init__(
        self,
        instances: Mapping[int, Mapping[str, Any]],
        gt_mask: GtMaskSource,
        cfg: PerceptionConfig,
        text_encoder: TextEncoder,
    ) -> None:
        self.labels = {int(k): str(v["label"]) for k, v in instances.items() if "label" in v}
        self.gt_mask = gt_mask
        self.cfg = cfg
        self.params = PostprocessParams.from_config(cfg)
        self.text_encoder = text_encoder
        self.visual = PixelStatsEncoder()

    @classmethod
    def from_reader(
        cls, reader: Any, cfg: PerceptionConfig, text_encoder: TextEncoder
    ) -> OraclePerception:
        """From a scan reader with a ground-truth sidecar (``NativeScanReader``)."""
        return cls(reader.gt_instances, reader.gt_instance_mask, cfg, text_encoder)

    def frame(self, frame: RGBDFrame) -> list[Detection]:
        inst = np.asarray(self.gt_mask(frame.index))
        if inst.shape != frame.depth.shape:
            raise ValueError(
                f"frame {frame.frame_id}: ground-truth mask {inst.shape} does not match the "
                f"image {frame.depth.shape}"
            )
        rng = np.random.default_rng(noise_seed(self.cfg.seed, frame))
        noisy = perturb(inst, self.labels, self.cfg, rng)
        if not noisy:
            return []
        masks = np.stack([d.mask for d in noisy])
        scores = np.array([d.score for d in noisy])
        labels = [d.label for d in noisy]
        kept = filter_segments(
            boxes_from_masks(masks),
            scores,
            masks,
            scores,
            masks.shape[1:],
            self.params,
            frame.excluded_mask,
            labels,
        )
        if kept.index.size == 0:
            return []
        keep, masks, boxes = kept.index, kept.masks, kept.boxes
        # the masked and plain crops' features (postprocess.crops), from one pass over the image
        masked, plain = self.visual.encode_regions(
            frame.rgb, masks, boxes, self.params.crop_padding_px
        )
        visual = fuse_visual(masked, plain, self.params.masked_crop_weight)
        labels = [labels[i] for i in keep]
        names = list(dict.fromkeys(labels))
        text = dict(zip(names, self.text_encoder.encode_text(names), strict=True))
        return [
            Detection(
                mask=masks[n],
                box=boxes[n],
                label=labels[n],
                score=noisy[i].score,
                visual_feature=visual[n],
                text_feature=text[labels[n]],
                meta={"source": "oracle", "kind": noisy[i].kind},
            )
            for n, i in enumerate(keep)
        ]
