"""Box-prompted segmenters: SAM and SAM2, the best of the multimask outputs by predicted IoU.

The image is encoded once; boxes are decoded in chunks of ``box_batch`` against that
embedding. SAM uses its transformers processor. ``Sam2Processor`` needs torchvision, which does
not work beside torch 2.13, so SAM2's pre-processing (resize to the model's square input,
ImageNet normalisation) and mask up-sampling are done here with PIL and torch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.perception.base import Boxes, Image
from dovsg.perception.hf.common import Placement, is_local, load, load_model


def best_of_multimask(
    masks: NDArray[Any], iou_scores: NDArray[Any]
) -> tuple[NDArray[Any], NDArray[np.float32]]:
    """(N, K, h, w) masks and (N, K) predicted IoUs -> the best (N, h, w) and its score."""
    best = iou_scores.argmax(axis=1)
    rows = np.arange(len(best))
    return masks[rows, best], iou_scores[rows, best].astype(np.float32)


def _empty(height: int, width: int) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
    return np.zeros((0, height, width), bool), np.zeros(0, np.float32)


class SamSegmenter:
    def __init__(
        self, model: str, *, placement: Placement, box_batch: int = 64, multimask: bool = True
    ) -> None:
        from transformers import AutoProcessor, SamModel

        self.placement = placement
        self.box_batch = max(1, box_batch)
        self.multimask = multimask  # False: the single-mask head (paper: best of 3)
        self.model = load_model(SamModel, model, "segmenter", placement, ("sam",))
        self.processor = load(AutoProcessor, model, "SAM processor")

    def segment(self, image: Image, boxes: Boxes) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
        import torch
        from PIL import Image as PILImage

        height, width = image.shape[:2]
        if len(boxes) == 0:
            return _empty(height, width)
        inputs = self.processor(
            images=PILImage.fromarray(np.ascontiguousarray(image)),
            input_boxes=[np.asarray(boxes, np.float64).tolist()],
            return_tensors="pt",
        )
        pixel_values = inputs["pixel_values"].to(self.placement.device, self.placement.dtype)
        prompt_boxes = inputs["input_boxes"].to(self.placement.device, self.placement.dtype)
        masks, scores = [], []
        with torch.inference_mode():
            embedding = self.model.get_image_embeddings(pixel_values)
            for start in range(0, prompt_boxes.shape[1], self.box_batch):
                out = self.model(
                    image_embeddings=embedding,
                    input_boxes=prompt_boxes[:, start : start + self.box_batch],
                    multimask_output=self.multimask,
                )
                low, iou = best_of_multimask(
                    out.pred_masks[0].float().cpu().numpy(), out.iou_scores[0].float().cpu().numpy()
                )
                full = self.processor.image_processor.post_process_masks(
                    [torch.from_numpy(low[:, None])],
                    inputs["original_sizes"].tolist(),
                    inputs["reshaped_input_sizes"].tolist(),
                )[0]
                masks.append(np.asarray(full[:, 0], dtype=bool))
                scores.append(iou)
        return np.concatenate(masks), np.concatenate(scores)


class Sam2Segmenter:
    """SAM2 image predictor without ``Sam2Processor`` (see the module docstring)."""

    def __init__(
        self, model: str, *, placement: Placement, box_batch: int = 64, multimask: bool = True
    ) -> None:
        from transformers import Sam2Model

        self.placement = placement
        self.box_batch = max(1, box_batch)
        self.multimask = multimask  # False: the single-mask head (paper: best of 3)
        self.model = load_model(Sam2Model, model, "segmenter", placement, ("sam2",))
        self.input_size, self.mean, self.std = self._preprocessing(model)

    def _preprocessing(self, model: str) -> tuple[tuple[int, int], NDArray[Any], NDArray[Any]]:
        """Input size and normalisation from preprocessor_config.json, else the model's own."""
        size = self.model.config.vision_config.backbone_config.image_size
        side = (int(size[0]), int(size[1])) if isinstance(size, list | tuple) else (size, size)
        cfg: dict[str, Any] = {}
        if is_local(model):
            path = Path(model).expanduser() / "preprocessor_config.json"
            if path.is_file():
                cfg = json.loads(path.read_text(encoding="utf-8"))
        else:
            try:
                from huggingface_hub import hf_hub_download

                cfg = json.loads(
                    Path(hf_hub_download(model, "preprocessor_config.json")).read_text("utf-8")
                )
            except Exception:  # not every SAM2 repo ships one; the defaults below are SAM2's
                cfg = {}
        if "size" in cfg:
            side = (int(cfg["size"]["height"]), int(cfg["size"]["width"]))
        mean = np.asarray(cfg.get("image_mean", [0.485, 0.456, 0.406]), np.float32)
        std = np.asarray(cfg.get("image_std", [0.229, 0.224, 0.225]), np.float32)
        return side, mean, std

    def pixel_values(self, image: Image) -> NDArray[np.float32]:
        """(1, 3, H', W') normalised input: bilinear resize without keeping the aspect ratio."""
        from PIL import Image as PILImage

        h_in, w_in = self.input_size
        resized = PILImage.fromarray(np.ascontiguousarray(image)).resize(
            (w_in, h_in), PILImage.Resampling.BILINEAR
        )
        x = (np.asarray(resized, np.float32) / 255.0 - self.mean) / self.std
        return np.ascontiguousarray(x.transpose(2, 0, 1)[None], dtype=np.float32)

    def scaled_boxes(self, boxes: Boxes, height: int, width: int) -> NDArray[np.float32]:
        h_in, w_in = self.input_size
        scale = np.array([w_in / width, h_in / height] * 2, np.float32)
        return (np.asarray(boxes, np.float32) * scale)[None]

    def segment(self, image: Image, boxes: Boxes) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
        import torch
        import torch.nn.functional as F

        height, width = image.shape[:2]
        if len(boxes) == 0:
            return _empty(height, width)
        dev, dtype = self.placement.device, self.placement.dtype
        pixels = torch.from_numpy(self.pixel_values(image)).to(dev, dtype)
        prompt_boxes = torch.from_numpy(self.scaled_boxes(boxes, height, width)).to(dev, dtype)
        masks, scores = [], []
        with torch.inference_mode():
            embedding = self.model.get_image_embeddings(pixels)
            for start in range(0, prompt_boxes.shape[1], self.box_batch):
                out = self.model(
                    image_embeddings=embedding,
                    input_boxes=prompt_boxes[:, start : start + self.box_batch],
                    multimask_output=self.multimask,
                )
                iou = out.iou_scores[0].float()
                best = iou.argmax(dim=1)
                rows = torch.arange(len(best), device=best.device)
                low = out.pred_masks[0][rows, best].float()[:, None]  # (n, 1, h, w) logits
                full = F.interpolate(low, (height, width), mode="bilinear", align_corners=False)
                masks.append((full[:, 0] > 0).cpu().numpy())
                scores.append(iou[rows, best].cpu().numpy().astype(np.float32))
        return np.concatenate(masks), np.concatenate(scores)
