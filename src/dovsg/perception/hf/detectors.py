"""Open-vocabulary box detectors: Grounding DINO and OWLv2, class names as text queries.

Both return raw thresholded boxes; class-agnostic NMS and the mask filters run afterwards in
:mod:`dovsg.perception.postprocess`, the same for every detector.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.perception.base import BoxDetections, Image
from dovsg.perception.hf.common import Placement, load, load_model, to_device


def empty_detections() -> BoxDetections:
    return BoxDetections(np.zeros((0, 4), np.float32), np.zeros(0, np.float32), [])


def cxcywh_to_xyxy(boxes: NDArray[Any], width: float, height: float) -> NDArray[np.float32]:
    """Normalised centre boxes -> pixel corners, clipped to the image."""
    cx, cy, w, h = (boxes[:, i] for i in range(4))
    xyxy = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
    xyxy *= np.array([width, height, width, height], dtype=np.float64)
    xyxy[:, 0::2] = xyxy[:, 0::2].clip(0, width)
    xyxy[:, 1::2] = xyxy[:, 1::2].clip(0, height)
    return xyxy.astype(np.float32)


def class_scores(
    token_probs: NDArray[Any], offsets: NDArray[Any], spans: list[tuple[int, int, int]]
) -> NDArray[np.float32]:
    """(queries, classes): each class's best token probability within its character span.

    ``token_probs`` is (queries, tokens); ``offsets`` (tokens', 2) character ranges, with
    specials and padding at (0, 0); tokens beyond ``offsets`` (padding to the model's text
    length) belong to no class.
    """
    starts = np.array([cs for _, cs, _ in spans])
    ends = np.array([ce for _, _, ce in spans])
    n_tok = min(len(offsets), token_probs.shape[1])
    s, e = offsets[:n_tok, 0:1], offsets[:n_tok, 1:2]
    member = (e > s) & (s >= starts[None]) & (e <= ends[None])  # (tokens, classes)
    masked = np.where(member[None], token_probs[:, :n_tok, None], -np.inf)
    best = masked.max(axis=1)
    return np.where(np.isfinite(best), best, 0.0).astype(np.float32)


def _pil(image: Image) -> Any:
    from PIL import Image as PILImage

    return PILImage.fromarray(np.ascontiguousarray(image))


class GroundingDinoDetector:
    """Grounding DINO with the class list as a ``"a . b . c ."`` prompt.

    A query's label is the class whose tokens score highest (max token sigmoid over that
    class's span), rather than decoding the tokens above the text threshold into a phrase,
    so every label is exactly one of ``classes``. Class lists longer than the text encoder's
    token budget are split into several prompts run as one batch over the same image.
    """

    def __init__(
        self,
        model: str,
        *,
        placement: Placement,
        box_threshold: float = 0.2,
        text_threshold: float = 0.2,
    ) -> None:
        from transformers import AutoProcessor, GroundingDinoForObjectDetection

        self.placement = placement
        self.box_threshold = box_threshold
        self.text_threshold = text_threshold
        self.model = load_model(
            GroundingDinoForObjectDetection, model, "detector", placement, ("grounding-dino",)
        )
        self.processor = load(AutoProcessor, model, "Grounding DINO processor")
        self.max_tokens = int(getattr(self.model.config, "max_text_len", 256))

    def _prompts(self, classes: list[str]) -> list[tuple[str, list[tuple[int, int, int]]]]:
        """Pack classes into prompts; each with (class index, first char, end char) spans."""
        tok = self.processor.tokenizer
        lengths = [len(tok(c, add_special_tokens=False)["input_ids"]) + 1 for c in classes]
        prompts: list[tuple[str, list[tuple[int, int, int]]]] = []
        spans: list[tuple[int, int, int]] = []
        text, used = "", 2  # [CLS] and [SEP]
        for idx, (name, n) in enumerate(zip(classes, lengths, strict=True)):
            if spans and used + n > self.max_tokens:
                prompts.append((text, spans))
                text, spans, used = "", [], 2
            start = len(text)
            text += f"{name} . "
            spans.append((idx, start, start + len(name)))
            used += n
        if spans:
            prompts.append((text.strip(), spans))
        return prompts

    def detect(self, image: Image, classes: list[str]) -> BoxDetections:
        import torch

        classes = [c.strip().lower() for c in classes if c.strip()]
        if not classes:
            return empty_detections()
        height, width = image.shape[:2]
        prompts = self._prompts(classes)
        texts = [p for p, _ in prompts]
        inputs = self.processor(
            images=[_pil(image)] * len(texts), text=texts, padding="longest", return_tensors="pt"
        )
        offsets = self.processor.tokenizer(texts, padding="longest", return_offsets_mapping=True)[
            "offset_mapping"
        ]
        inputs = to_device(inputs, self.placement)
        with torch.inference_mode():
            out = self.model(**inputs)
        probs = out.logits.float().sigmoid().cpu().numpy()  # (B, Q, max_text_len)
        pred = out.pred_boxes.float().cpu().numpy()  # (B, Q, 4) normalised cx, cy, w, h
        boxes, scores, labels = [], [], []
        for b, (_, spans) in enumerate(prompts):
            per_class = class_scores(probs[b], np.asarray(offsets[b]), spans)
            best = per_class.argmax(axis=1)
            score = per_class[np.arange(len(best)), best]
            keep = score > max(self.box_threshold, self.text_threshold)
            boxes.append(cxcywh_to_xyxy(pred[b][keep], width, height))
            scores.append(score[keep])
            labels += [classes[spans[c][0]] for c in best[keep]]
        return BoxDetections(
            np.concatenate(boxes).astype(np.float32),
            np.concatenate(scores).astype(np.float32),
            labels,
        )


class Owlv2Detector:
    """OWLv2: one text query per class (``prompt`` formats the name), boxes per image patch.

    OWLv2 pads images to a square at the bottom/right, so normalised boxes are scaled by the
    longer side before clipping to the image.
    """

    def __init__(
        self,
        model: str,
        *,
        placement: Placement,
        box_threshold: float = 0.2,
        prompt: str = "a photo of a {}",
    ) -> None:
        from transformers import AutoProcessor, Owlv2ForObjectDetection

        self.placement = placement
        self.box_threshold = box_threshold
        self.prompt = prompt
        self.model = load_model(Owlv2ForObjectDetection, model, "detector", placement, ("owlv2",))
        self.processor = load(AutoProcessor, model, "OWLv2 processor")
        self.max_query_tokens = int(self.model.config.text_config.max_position_embeddings)

    def detect(self, image: Image, classes: list[str]) -> BoxDetections:
        import torch

        classes = [c.strip().lower() for c in classes if c.strip()]
        if not classes:
            return empty_detections()
        height, width = image.shape[:2]
        queries = [self.prompt.format(c) for c in classes]
        inputs = self.processor(
            text=[queries],
            images=_pil(image),
            padding="max_length",
            truncation=True,
            max_length=self.max_query_tokens,
            return_tensors="pt",
        )
        inputs = to_device(inputs, self.placement)
        with torch.inference_mode():
            out = self.model(**inputs)
        probs = out.logits[0].float().sigmoid().cpu().numpy()  # (patches, classes)
        pred = out.pred_boxes[0].float().cpu().numpy()
        best = probs.argmax(axis=1)
        score = probs[np.arange(len(best)), best]
        keep = score > self.box_threshold
        side = float(max(width, height))
        boxes = cxcywh_to_xyxy(pred[keep], side, side)
        boxes[:, 0::2] = boxes[:, 0::2].clip(0, width)
        boxes[:, 1::2] = boxes[:, 1::2].clip(0, height)
        return BoxDetections(
            boxes, score[keep].astype(np.float32), [classes[c] for c in best[keep]]
        )
