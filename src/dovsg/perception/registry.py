"""Back-end names -> factories; every heavy import happens inside the factory.

``build_pipeline(cfg)`` turns ``Config.perception`` into a ready :class:`PerceptionPipeline`
(this is what ``dovsg map --perception transformers`` should call).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from dovsg.config import Config, PerceptionConfig
from dovsg.errors import ConfigError
from dovsg.perception.base import Detector, ImageTextEncoder, Segmenter, Tagger
from dovsg.perception.pipeline import PerceptionPipeline
from dovsg.perception.postprocess import PostprocessParams


def _placement(cfg: PerceptionConfig) -> Any:
    from dovsg.perception.hf.common import resolve_placement

    return resolve_placement(cfg.device, cfg.half_precision)


def _grounding_dino(cfg: PerceptionConfig, placement: Any) -> Detector:
    from dovsg.perception.hf.detectors import GroundingDinoDetector

    return GroundingDinoDetector(
        cfg.detector_model,
        placement=placement,
        box_threshold=cfg.box_threshold,
        text_threshold=cfg.text_threshold,
    )


def _owlv2(cfg: PerceptionConfig, placement: Any) -> Detector:
    from dovsg.perception.hf.detectors import Owlv2Detector

    return Owlv2Detector(
        cfg.detector_model,
        placement=placement,
        box_threshold=cfg.box_threshold,
        prompt=cfg.owl_prompt,
    )


def _sam(cfg: PerceptionConfig, placement: Any) -> Segmenter:
    from dovsg.perception.hf.segmenters import SamSegmenter

    return SamSegmenter(
        cfg.segmenter_model,
        placement=placement,
        box_batch=cfg.segmenter_box_batch,
        multimask=cfg.sam_multimask > 1,
    )


def _sam2(cfg: PerceptionConfig, placement: Any) -> Segmenter:
    from dovsg.perception.hf.segmenters import Sam2Segmenter

    return Sam2Segmenter(
        cfg.segmenter_model,
        placement=placement,
        box_batch=cfg.segmenter_box_batch,
        multimask=cfg.sam_multimask > 1,
    )


def _encoder(family: str) -> Callable[[PerceptionConfig, Any], ImageTextEncoder]:
    def build(cfg: PerceptionConfig, placement: Any) -> ImageTextEncoder:
        from dovsg.perception.hf.encoders import HFImageTextEncoder

        return HFImageTextEncoder(
            cfg.encoder_model,
            family=family,
            placement=placement,
            batch_size=cfg.encoder_batch_size,
        )

    return build


def _zeroshot(cfg: PerceptionConfig, encoder: ImageTextEncoder, placement: Any) -> Tagger:
    from dovsg.perception.taggers import ZeroShotTagger, read_vocabulary

    return ZeroShotTagger(
        encoder,
        read_vocabulary(cfg.tagger_vocabulary or None),
        prompt=cfg.tagger_prompt,
        top_k=cfg.tagger_top_k,
        min_probability=cfg.tagger_min_probability,
        grid=cfg.tagger_grid,
    )


def _classes(cfg: PerceptionConfig, encoder: ImageTextEncoder, placement: Any) -> Tagger:
    from dovsg.perception.taggers import FixedClassTagger

    return FixedClassTagger(cfg.tagger_classes)


def _ram(cfg: PerceptionConfig, encoder: ImageTextEncoder, placement: Any) -> Tagger:
    from dovsg.perception.taggers import RecognizeAnythingTagger

    return RecognizeAnythingTagger(cfg.tagger_model, device=placement.device)


DETECTORS: dict[str, Callable[[PerceptionConfig, Any], Detector]] = {
    "grounding-dino": _grounding_dino,
    "owlv2": _owlv2,
}
SEGMENTERS: dict[str, Callable[[PerceptionConfig, Any], Segmenter]] = {
    "sam": _sam,
    "sam2": _sam2,
}
ENCODERS: dict[str, Callable[[PerceptionConfig, Any], ImageTextEncoder]] = {
    "clip": _encoder("clip"),
    "siglip": _encoder("siglip"),
}
TAGGERS: dict[str, Callable[[PerceptionConfig, ImageTextEncoder, Any], Tagger]] = {
    "zeroshot": _zeroshot,
    "classes": _classes,
    "ram": _ram,
}


def _pick(table: dict[str, Any], name: str, key: str) -> Any:
    if name not in table:
        raise ConfigError(
            f"perception.{key}: unknown back end {name!r} (known: {', '.join(table)})"
        )
    return table[name]


def check_names(cfg: PerceptionConfig) -> None:
    """Fail early, before any model loads, on a misspelt back-end name."""
    _pick(DETECTORS, cfg.detector, "detector")
    _pick(SEGMENTERS, cfg.segmenter, "segmenter")
    _pick(ENCODERS, cfg.encoder, "encoder")
    _pick(TAGGERS, cfg.tagger, "tagger")


@dataclass
class Stages:
    """The configured back ends, built one by one (``dovsg models check`` reports each)."""

    cfg: PerceptionConfig

    def placement(self) -> Any:
        return _placement(self.cfg)

    def detector(self, placement: Any) -> Detector:
        return _pick(DETECTORS, self.cfg.detector, "detector")(self.cfg, placement)

    def segmenter(self, placement: Any) -> Segmenter:
        return _pick(SEGMENTERS, self.cfg.segmenter, "segmenter")(self.cfg, placement)

    def encoder(self, placement: Any) -> ImageTextEncoder:
        return _pick(ENCODERS, self.cfg.encoder, "encoder")(self.cfg, placement)

    def tagger(self, encoder: ImageTextEncoder, placement: Any) -> Tagger:
        return _pick(TAGGERS, self.cfg.tagger, "tagger")(self.cfg, encoder, placement)


def build_pipeline(cfg: Config | PerceptionConfig) -> PerceptionPipeline:
    """Load every configured model (hub id or local folder) on the configured device."""
    pcfg = cfg.perception if isinstance(cfg, Config) else cfg
    check_names(pcfg)
    stages = Stages(pcfg)
    placement = stages.placement()
    encoder = stages.encoder(placement)
    return PerceptionPipeline(
        tagger=stages.tagger(encoder, placement),
        detector=stages.detector(placement),
        segmenter=stages.segmenter(placement),
        encoder=encoder,
        params=PostprocessParams.from_config(pcfg),
        device=placement.device,
    )
