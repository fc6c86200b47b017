"""The per-image pipeline with hand-written back ends: the plumbing, exactly."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.perception.base import BoxDetections, Image, normalise_rows
from dovsg.perception.pipeline import PerceptionPipeline, StageTimes, check_image, detect_objects
from dovsg.perception.postprocess import PerceptionInputError, PostprocessParams
from dovsg.perception.taggers import FixedClassTagger, read_vocabulary, select_tags
from dovsg.types import Intrinsics, RGBDFrame

H, W = 60, 80


class BoxesDetector:
    def __init__(self, boxes: list[list[float]], scores: list[float], labels: list[str]) -> None:
        self.out = BoxDetections(np.array(boxes, np.float32), np.array(scores, np.float32), labels)
        self.asked: list[list[str]] = []

    def detect(self, image: Image, classes: list[str]) -> BoxDetections:
        self.asked.append(classes)
        return self.out


class BoxFillSegmenter:
    """Mask = the box itself; quality = box width / 100."""

    def segment(self, image: Image, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        masks = np.zeros((len(boxes), *image.shape[:2]), bool)
        for m, (x0, y0, x1, y1) in zip(masks, boxes.astype(int), strict=True):
            m[y0:y1, x0:x1] = True
        return masks, (boxes[:, 2] - boxes[:, 0]).astype(np.float32) / 100


class MeanColourEncoder:
    """Image feature = normalised mean RGB + 1; text feature = a hash-seeded random vector."""

    dim = 4
    calls: list[int]

    def __init__(self) -> None:
        self.calls = []

    def encode_images(self, crops: list[Image]) -> np.ndarray:
        self.calls.append(len(crops))
        return normalise_rows(np.array([[*c.reshape(-1, 3).mean(0), 1.0] for c in crops]))

    def encode_text(self, texts: list[str]) -> np.ndarray:
        return normalise_rows(
            np.array([np.random.default_rng(sum(map(ord, t))).normal(size=4) for t in texts])
        )


def scene() -> np.ndarray:
    img = np.full((H, W, 3), 50, np.uint8)
    img[10:50, 0:60] = (200, 150, 100)  # a table
    img[20:30, 10:20] = (255, 0, 0)  # a cup on it
    return img


def run(detector: BoxesDetector, excluded: np.ndarray | None = None, **params: object):  # type: ignore[no-untyped-def]
    enc = MeanColourEncoder()
    dets = detect_objects(
        scene(),
        tagger=FixedClassTagger(["table", "cup"]),
        detector=detector,
        segmenter=BoxFillSegmenter(),
        encoder=enc,
        params=PostprocessParams(**params),  # type: ignore[arg-type]
        excluded=excluded,
    )
    return dets, enc


def test_pipeline_table_and_cup() -> None:
    det = BoxesDetector(
        [[0, 10, 60, 50], [10, 20, 20, 30], [11, 20, 21, 30]],  # the third duplicates the cup
        [0.9, 0.8, 0.5],
        ["table", "cup", "mug"],
    )
    dets, enc = run(det, max_mask_fraction=0.6)
    assert det.asked == [["table", "cup"]]
    assert [d.label for d in dets] == ["table", "cup"]  # NMS removed the duplicate
    table, cup = dets
    assert table.mask.sum() == 60 * 40 - 100  # the cup was subtracted from the table
    assert not (table.mask & cup.mask).any()
    np.testing.assert_array_equal(cup.box, [10, 20, 20, 30])
    assert table.score == pytest.approx(0.9) and cup.meta["mask_score"] == pytest.approx(0.1)
    assert enc.calls == [4]  # masked + padded crops of both detections in one batch
    # cup feature: 0.75 x masked crop (red on black) + 0.25 x padded crop (mostly table/wall)
    masked = normalise_rows(np.array([[255 * 100 / 900 * 9, 0, 0, 1.0]]))
    assert cup.visual_feature is not None and cup.text_feature is not None
    assert np.linalg.norm(cup.visual_feature) == pytest.approx(1, abs=1e-6)
    assert float(cup.visual_feature @ masked[0]) > 0.5
    np.testing.assert_allclose(cup.text_feature, MeanColourEncoder().encode_text(["cup"])[0])


def test_pipeline_excludes_robot_pixels_and_drops_what_is_left_small() -> None:
    det = BoxesDetector([[0, 10, 60, 50], [10, 20, 20, 30]], [0.9, 0.8], ["table", "cup"])
    robot = np.zeros((H, W), bool)
    robot[:, :25] = True  # the arm covers the cup and part of the table
    dets, _ = run(det, excluded=robot, max_mask_fraction=0.6)
    assert [d.label for d in dets] == ["table"]
    assert not (dets[0].mask & robot).any()
    assert dets[0].box[0] == 25  # the box follows the mask that is left


def test_pipeline_empty_paths() -> None:
    nothing = BoxesDetector(np.zeros((0, 4)).tolist(), [], [])
    assert run(nothing)[0] == []
    low = BoxesDetector([[0, 10, 60, 50]], [0.1], ["table"])
    dets, enc = run(low, max_mask_fraction=0.6)
    assert dets == [] and enc.calls == []  # nothing to encode
    pipe = PerceptionPipeline(
        tagger=FixedClassTagger(["x"]),
        detector=nothing,
        segmenter=BoxFillSegmenter(),
        encoder=MeanColourEncoder(),
        params=PostprocessParams(),
    )

    class NoTags:
        def tag(self, image: Image) -> list[str]:
            return []

    pipe.tagger = NoTags()
    assert pipe(scene()) == [] and nothing.asked == [["table", "cup"]]


def test_pipeline_frame_uses_the_frames_masks() -> None:
    det = BoxesDetector([[0, 10, 60, 50]], [0.9], ["table"])
    held = np.zeros((H, W), bool)
    held[10:50, 0:30] = True
    frame = RGBDFrame(
        rgb=scene(),
        depth=np.ones((H, W), np.float32),
        intrinsics=Intrinsics(fx=50.0, fy=50.0, cx=W / 2, cy=H / 2, width=W, height=H),
        pose=None,
        frame_id="0",
        index=0,
        held_mask=held,
    )
    pipe = PerceptionPipeline(
        tagger=FixedClassTagger(["table"]),
        detector=det,
        segmenter=BoxFillSegmenter(),
        encoder=MeanColourEncoder(),
        params=PostprocessParams(max_mask_fraction=0.6),
    )
    (table,) = pipe.frame(frame)
    assert table.mask.sum() == 30 * 40 and not (table.mask & held).any()
    per_image = pipe.times.per_image()
    assert set(per_image) == {"tag", "detect", "segment", "postprocess", "encode", "total"}
    assert per_image["total"] == pytest.approx(sum(v for k, v in per_image.items() if k != "total"))


def test_check_image_rejects_bad_input() -> None:
    for bad in (np.zeros((4, 4), np.uint8), np.zeros((4, 4, 3), np.float32), np.zeros((0, 4, 3))):
        with pytest.raises(PerceptionInputError, match="HxWx3 uint8"):
            check_image(bad)


def test_stage_times_average_per_image() -> None:
    t = StageTimes()
    t.images = 2
    t.seconds["detect"] = 3.0
    assert t.per_image()["detect"] == 1.5 and t.per_image()["total"] == 1.5


def test_vocabulary_and_tag_selection(tmp_path) -> None:  # type: ignore[no-untyped-def]
    shipped = read_vocabulary()
    assert len(shipped) >= 150 and len(set(shipped)) == len(shipped)
    assert {"mug", "table", "fridge", "handle", "drawer"} <= set(shipped)
    f = tmp_path / "v.txt"
    f.write_text("# mine\nMug\n\ncup  # drinking\nmug\n")
    assert read_vocabulary(f) == ["mug", "cup"]
    f.write_text("# nothing\n")
    with pytest.raises(Exception, match="no class names"):
        read_vocabulary(f)
    with pytest.raises(Exception, match="cannot read"):
        read_vocabulary(tmp_path / "missing.txt")
    probs = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]])
    assert select_tags(probs, ["a", "b", "c"], 2, 0.0) == ["c", "a"]
    assert select_tags(probs, ["a", "b", "c"], 5, 0.4) == ["c", "a"]
    with pytest.raises(Exception, match="tagger_classes is empty"):
        FixedClassTagger([" "])
