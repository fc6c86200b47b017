"""One image through tagger -> detector -> segmenter -> post-processing -> encoder.

:func:`detect_objects` is the function the mapper calls per keyframe (with the frame's robot
and held-object masks); it works with any back ends that satisfy the protocols in
:mod:`dovsg.perception.base`. Per-stage wall time is accumulated in a :class:`StageTimes`.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from dovsg.perception.base import (
    Detection,
    Detector,
    Image,
    ImageTextEncoder,
    Segmenter,
    Tagger,
)
from dovsg.perception.postprocess import (
    PerceptionInputError,
    PostprocessParams,
    crops,
    filter_segments,
    fuse_visual,
    select_boxes,
)
from dovsg.types import RGBDFrame

STAGES = ("tag", "detect", "segment", "postprocess", "encode")


@dataclass
class StageTimes:
    """Seconds spent per stage over ``images`` calls."""

    seconds: dict[str, float] = field(default_factory=lambda: dict.fromkeys(STAGES, 0.0))
    images: int = 0

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - start

    def per_image(self) -> dict[str, float]:
        n = max(self.images, 1)
        out = {k: v / n for k, v in self.seconds.items()}
        out["total"] = sum(out.values())
        return out


def check_image(image: object) -> Image:
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8 or 0 in arr.shape[:2]:
        raise PerceptionInputError(
            f"perception needs an HxWx3 uint8 RGB image, got shape {arr.shape} {arr.dtype}"
        )
    return arr


def detect_objects(
    image: Image,
    *,
    tagger: Tagger,
    detector: Detector,
    segmenter: Segmenter,
    encoder: ImageTextEncoder,
    params: PostprocessParams,
    excluded: NDArray[np.bool_] | None = None,
    times: StageTimes | None = None,
) -> list[Detection]:
    """Detections of one RGB image, masks without the ``excluded`` pixels, features unit-norm.

    ``meta`` of each record holds the detector box, the mask-quality score and the tags.
    """
    image = check_image(image)
    times = times if times is not None else StageTimes()
    times.images += 1
    with times.stage("tag"):
        tags = tagger.tag(image)
    if not tags:
        return []
    with times.stage("detect"):
        found = detector.detect(image, tags)
        chosen = select_boxes(found.boxes, found.scores, params)
    if chosen.size == 0:
        return []
    boxes, scores = found.boxes[chosen], found.scores[chosen]
    labels = [found.labels[i] for i in chosen]
    with times.stage("segment"):
        masks, mask_scores = segmenter.segment(image, boxes)
    with times.stage("postprocess"):
        kept = filter_segments(
            boxes, scores, masks, mask_scores, image.shape, params, excluded, labels
        )
        masked, plain = crops(image, kept.masks, kept.boxes, params.crop_padding_px)
    if kept.index.size == 0:
        return []
    with times.stage("encode"):
        n = len(masked)
        embedded = encoder.encode_images(masked + plain)  # one batched pass for both crop kinds
        visual = fuse_visual(embedded[:n], embedded[n:], params.masked_crop_weight)
        kept_labels = [labels[i] for i in kept.index]
        names = list(dict.fromkeys(kept_labels))
        text = dict(zip(names, encoder.encode_text(names), strict=True))
    return [
        Detection(
            mask=kept.masks[k],
            box=kept.boxes[k],
            label=kept_labels[k],
            score=float(scores[i]),
            visual_feature=visual[k],
            text_feature=text[kept_labels[k]],
            meta={
                "detector_box": boxes[i].tolist(),
                "mask_score": float(kept.mask_scores[k]),
                "tags": tags,
            },
        )
        for k, i in enumerate(kept.index)
    ]


@dataclass
class PerceptionPipeline:
    """The four back ends and the post-processing parameters, callable per image."""

    tagger: Tagger
    detector: Detector
    segmenter: Segmenter
    encoder: ImageTextEncoder
    params: PostprocessParams
    device: str = "cpu"
    times: StageTimes = field(default_factory=StageTimes)

    def __call__(self, image: Image, excluded: NDArray[np.bool_] | None = None) -> list[Detection]:
        return detect_objects(
            image,
            tagger=self.tagger,
            detector=self.detector,
            segmenter=self.segmenter,
            encoder=self.encoder,
            params=self.params,
            excluded=excluded,
            times=self.times,
        )

    def frame(self, frame: RGBDFrame) -> list[Detection]:
        """One RGB-D frame: its robot and held-object pixels are excluded."""
        return self(frame.rgb, frame.excluded_mask)
