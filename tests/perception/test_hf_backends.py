"""The transformers back ends on tiny random-weight checkpoints, loaded by the real code path.

Random weights give random boxes, masks and features: these tests check shapes, dtypes,
ranges, unit norms, thresholds and the plumbing from files to Detection records.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.errors import ConfigError, DovsgError
from dovsg.perception.base import BoxDetections, Detector, ImageTextEncoder, Segmenter, Tagger
from dovsg.perception.hf.common import ModelLoadError, resolve_placement
from dovsg.perception.hf.detectors import GroundingDinoDetector, Owlv2Detector, cxcywh_to_xyxy
from dovsg.perception.hf.encoders import HFImageTextEncoder
from dovsg.perception.hf.segmenters import Sam2Segmenter, SamSegmenter, best_of_multimask
from dovsg.perception.registry import build_pipeline
from dovsg.perception.taggers import ZeroShotTagger, image_views
from tests.perception.hf_fixtures import TEST_CLASSES, tiny_models  # noqa: F401

CPU = resolve_placement("cpu")
H, W = 48, 64


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
    img[10:30, 20:40] = (200, 30, 30)
    return img


def _check_boxes(found: BoxDetections, classes: list[str], threshold: float) -> None:
    assert found.boxes.dtype == np.float32 and found.boxes.shape == (len(found), 4)
    assert found.scores.dtype == np.float32 and found.scores.shape == (len(found),)
    b = found.boxes
    assert (b[:, 0] >= 0).all() and (b[:, 2] <= W).all() and (b[:, 1] >= 0).all()
    assert (b[:, 3] <= H).all() and (b[:, 0] <= b[:, 2]).all() and (b[:, 1] <= b[:, 3]).all()
    assert ((found.scores > threshold) & (found.scores <= 1)).all()
    assert set(found.labels) <= set(classes)


def test_placement_cpu_is_fp32() -> None:
    import torch

    assert CPU.device == "cpu" and not CPU.half and CPU.dtype == torch.float32
    if not torch.cuda.is_available():
        assert resolve_placement("auto").device == "cpu"
        with pytest.raises(ModelLoadError, match="CUDA is not available"):
            resolve_placement("cuda")


def test_cxcywh_to_xyxy_scales_and_clips() -> None:
    out = cxcywh_to_xyxy(np.array([[0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.4, 0.4]]), 100, 50)
    np.testing.assert_allclose(out, [[25, 12.5, 75, 37.5], [0, 0, 20, 10]])


def test_grounding_dino_detects_only_given_classes(tiny_models, image) -> None:  # noqa: F811
    det = GroundingDinoDetector(
        str(tiny_models["grounding-dino"]), placement=CPU, box_threshold=0.0, text_threshold=0.0
    )
    assert isinstance(det, Detector)
    found = det.detect(image, TEST_CLASSES)
    assert len(found) > 0
    _check_boxes(found, TEST_CLASSES, 0.0)
    strict = GroundingDinoDetector(
        str(tiny_models["grounding-dino"]), placement=CPU, box_threshold=0.6, text_threshold=0.2
    ).detect(image, TEST_CLASSES)
    _check_boxes(strict, TEST_CLASSES, 0.6)
    assert len(strict) <= len(found)
    assert len(det.detect(image, [])) == 0


def test_grounding_dino_prompt_packing(tiny_models, image) -> None:  # noqa: F811
    det = GroundingDinoDetector(str(tiny_models["grounding-dino"]), placement=CPU)
    prompts = det._prompts(TEST_CLASSES)
    assert len(prompts) == 1
    text, spans = prompts[0]
    assert [text[s:e] for _, s, e in spans] == TEST_CLASSES
    det.max_tokens = 8  # force several prompts: batched over the same image
    prompts = det._prompts(TEST_CLASSES)
    assert len(prompts) > 1
    assert sorted(i for _, sp in prompts for i, _, _ in sp) == list(range(len(TEST_CLASSES)))
    det.box_threshold = det.text_threshold = 0.0
    found = det.detect(image, TEST_CLASSES)
    assert len(found) == len(prompts) * det.model.config.num_queries
    _check_boxes(found, TEST_CLASSES, 0.0)


def test_owlv2_detects_only_given_classes(tiny_models, image) -> None:  # noqa: F811
    det = Owlv2Detector(str(tiny_models["owlv2"]), placement=CPU, box_threshold=0.0)
    found = det.detect(image, TEST_CLASSES)
    patches = (det.model.config.vision_config.image_size // 16) ** 2
    assert len(found) == patches
    _check_boxes(found, TEST_CLASSES, 0.0)
    det.box_threshold = 0.5
    _check_boxes(det.detect(image, TEST_CLASSES), TEST_CLASSES, 0.5)


BOXES = np.array([[0, 0, 30, 20], [10, 10, 60, 40], [5, 5, 9, 9]], np.float32)


@pytest.mark.parametrize("family", ["sam", "sam2"])
def test_segmenters_one_mask_per_box(tiny_models, image, family: str) -> None:  # noqa: F811
    cls = SamSegmenter if family == "sam" else Sam2Segmenter
    seg = cls(str(tiny_models[family]), placement=CPU, box_batch=2)  # two decoder passes
    assert isinstance(seg, Segmenter)
    masks, scores = seg.segment(image, BOXES)
    assert masks.shape == (3, H, W) and masks.dtype == bool
    assert scores.shape == (3,) and scores.dtype == np.float32 and np.isfinite(scores).all()
    one_by_one = np.concatenate([seg.segment(image, BOXES[i : i + 1])[0] for i in range(3)])
    assert (one_by_one == masks).mean() > 0.99  # batching does not change the answer
    empty, empty_scores = seg.segment(image, np.zeros((0, 4), np.float32))
    assert empty.shape == (0, H, W) and empty_scores.shape == (0,)
    seg.multimask = False  # the single-mask head
    single, single_scores = seg.segment(image, BOXES)
    assert single.shape == (3, H, W) and single_scores.shape == (3,)


def test_sam2_preprocessing_without_its_processor(tiny_models) -> None:  # noqa: F811
    seg = Sam2Segmenter(str(tiny_models["sam2"]), placement=CPU)
    assert seg.input_size == (64, 64)
    grey = np.full((30, 50, 3), 128, np.uint8)
    px = seg.pixel_values(grey)
    assert px.shape == (1, 3, 64, 64) and px.dtype == np.float32
    expect = (128 / 255 - np.array([0.485, 0.456, 0.406])) / np.array([0.229, 0.224, 0.225])
    np.testing.assert_allclose(px[0, :, 10, 10], expect, rtol=1e-5)
    boxes = seg.scaled_boxes(np.array([[0, 0, 50, 30], [25, 15, 50, 30]]), 30, 50)
    np.testing.assert_allclose(boxes[0], [[0, 0, 64, 64], [32, 32, 64, 64]])


def test_best_of_multimask_picks_highest_iou() -> None:
    masks = np.arange(2 * 3 * 2 * 2).reshape(2, 3, 2, 2)
    best, score = best_of_multimask(masks, np.array([[0.1, 0.9, 0.3], [0.8, 0.2, 0.1]]))
    np.testing.assert_array_equal(best, masks[[0, 1], [1, 0]])
    np.testing.assert_allclose(score, [0.9, 0.8])


@pytest.mark.parametrize("family", ["clip", "siglip"])
def test_encoders_unit_vectors_in_one_space(tiny_models, family: str) -> None:  # noqa: F811
    enc = HFImageTextEncoder(str(tiny_models[family]), family=family, placement=CPU, batch_size=2)
    assert isinstance(enc, ImageTextEncoder)
    rng = np.random.default_rng(3)
    crops = [
        rng.integers(0, 255, (h, w, 3), dtype=np.uint8) for h, w in [(10, 20), (40, 5), (3, 3)]
    ]
    img = enc.encode_images(crops)
    txt = enc.encode_text(["mug", "a photo of a kitchen table", "mug"])
    assert img.shape == (3, enc.dim) and txt.shape == (3, enc.dim)
    assert img.dtype == np.float32 and txt.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(img, axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(txt, axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(txt[0], txt[2], atol=1e-6)
    assert not np.allclose(txt[0], txt[1])
    np.testing.assert_allclose(enc.encode_images(crops[2:]), img[2:], atol=1e-5)  # batch-free
    assert enc.encode_images([]).shape[0] == 0


def test_zero_shot_tagger_over_a_vocabulary(tiny_models, image) -> None:  # noqa: F811
    enc = HFImageTextEncoder(str(tiny_models["clip"]), family="clip", placement=CPU)
    tagger = ZeroShotTagger(enc, TEST_CLASSES, top_k=3, min_probability=0.0, grid=2)
    assert isinstance(tagger, Tagger)
    probs = tagger.probabilities(image)
    assert probs.shape == (1 + 4, len(TEST_CLASSES))
    np.testing.assert_allclose(probs.sum(axis=1), 1.0)
    tags = tagger.tag(image)
    assert len(tags) == 3 and set(tags) <= set(TEST_CLASSES)
    best = probs.max(axis=0)
    assert best[TEST_CLASSES.index(tags[0])] == best.max()
    tagger.min_probability = 1.01
    assert tagger.tag(image) == []
    assert len(image_views(image, 3)) == 10 and len(image_views(image, 1)) == 1


def test_loading_errors_are_clear(tiny_models, tmp_path: Path) -> None:  # noqa: F811
    with pytest.raises(ModelLoadError, match="is a 'clip' checkpoint"):
        SamSegmenter(str(tiny_models["clip"]), placement=CPU)
    with pytest.raises(ModelLoadError, match="folder does not exist"):
        Sam2Segmenter(str(tmp_path / "missing"), placement=CPU)
    (tmp_path / "broken").mkdir()
    (tmp_path / "broken" / "config.json").write_text("{not json")
    with pytest.raises(ModelLoadError, match="cannot read the model config"):
        Owlv2Detector(str(tmp_path / "broken"), placement=CPU)
    with pytest.raises(ModelLoadError, match="cannot load"):  # a hub id, offline, not cached
        HFImageTextEncoder("nobody/not-a-model", family="clip", placement=CPU)


def tiny_config(models: dict[str, Path], detector: str, segmenter: str, encoder: str) -> Config:
    cfg = Config()
    p = cfg.perception
    p.detector, p.detector_model = detector, str(models[detector])
    p.segmenter, p.segmenter_model = segmenter, str(models[segmenter])
    p.encoder, p.encoder_model = encoder, str(models[encoder])
    p.tagger_min_probability = 0.0
    p.box_threshold = p.text_threshold = 0.0
    p.min_score = 0.3
    p.device = "cpu"
    return cfg


@pytest.mark.parametrize(
    "combo", [("grounding-dino", "sam2", "clip"), ("owlv2", "sam", "siglip")], ids="-".join
)
def test_pipeline_end_to_end_into_detection_records(tiny_models, combo) -> None:  # noqa: F811
    cfg = tiny_config(tiny_models, *combo)
    pipe = build_pipeline(cfg)
    rng = np.random.default_rng(5)
    img = rng.integers(0, 255, (96, 128, 3), dtype=np.uint8)
    robot = np.zeros((96, 128), bool)
    robot[:, :40] = True
    dets = pipe(img, excluded=robot)
    assert pipe.times.images == 1 and pipe.times.seconds["detect"] > 0
    assert dets, "random tiny models at threshold 0 always yield some detection"
    p = cfg.perception
    labels = {d.label for d in dets}
    assert labels <= set(dets[0].meta["tags"])
    text = pipe.encoder.encode_text(sorted(labels))
    by_label = dict(zip(sorted(labels), text, strict=True))
    for d in dets:
        assert d.mask.shape == (96, 128) and d.mask.dtype == bool
        assert p.min_mask_pixels <= d.mask.sum() <= p.max_mask_fraction * 96 * 128
        assert not (d.mask & robot).any()
        assert d.score >= p.min_score
        ys, xs = np.nonzero(d.mask)
        np.testing.assert_array_equal(d.box, [xs.min(), ys.min(), xs.max() + 1, ys.max() + 1])
        assert d.visual_feature is not None and d.text_feature is not None
        assert d.visual_feature.shape == d.text_feature.shape == (pipe.encoder.dim,)
        assert abs(np.linalg.norm(d.visual_feature) - 1) < 1e-5
        np.testing.assert_allclose(d.text_feature, by_label[d.label], atol=1e-5)
    boxes = np.array([d.meta["detector_box"] for d in dets])
    from dovsg.perception.postprocess import box_iou

    iou = box_iou(boxes, boxes)
    np.fill_diagonal(iou, 0)
    assert (iou <= p.nms_iou).all()  # class-agnostic NMS ran


def test_pipeline_with_fixed_classes_and_bad_names(tiny_models) -> None:  # noqa: F811
    cfg = tiny_config(tiny_models, "grounding-dino", "sam", "clip")
    cfg.perception.tagger = "classes"
    cfg.perception.tagger_classes = ["Mug", "chair", "mug"]
    pipe = build_pipeline(cfg)
    assert pipe.tagger.tag(np.zeros((4, 4, 3), np.uint8)) == ["mug", "chair"]
    dets = pipe(np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8))
    assert {d.label for d in dets} <= {"mug", "chair"}
    cfg.perception.detector = "yolo"
    with pytest.raises(ConfigError, match="unknown back end 'yolo'"):
        build_pipeline(cfg)
    cfg.perception.detector = "grounding-dino"
    cfg.perception.tagger = "ram"
    with pytest.raises(DovsgError, match="recognize-anything"):
        build_pipeline(cfg)


def test_class_scores_take_the_best_token_of_each_span() -> None:
    from dovsg.perception.hf.detectors import class_scores

    # "mug . kitchen table ." -> [CLS] mug . kitchen table . [SEP] + padding to 10 tokens
    offsets = np.array([[0, 0], [0, 3], [4, 5], [6, 13], [14, 19], [20, 21], [0, 0]])
    spans = [(0, 0, 3), (1, 6, 19)]
    probs = np.zeros((2, 10))
    probs[0, [1, 3, 4]] = [0.9, 0.2, 0.4]
    probs[1, [2, 4, 8]] = [0.99, 0.7, 0.95]  # '.' and padding belong to no class
    out = class_scores(probs, offsets, spans)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, [[0.9, 0.4], [0.0, 0.7]])
