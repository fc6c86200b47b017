"""Image-text encoders: CLIP and SigLIP, unit vectors in one joint space.

Image processor and tokenizer are loaded separately (``AutoImageProcessor`` /
``AutoTokenizer``), so a checkpoint works whichever processor class it was saved with.
SigLIP was trained on texts padded to a fixed length, so its texts are padded to
``max_length``; CLIP pads to the longest text and uses the attention mask.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.perception.base import Image, normalise_rows
from dovsg.perception.hf.common import Placement, first_tensor, load, load_model

FAMILIES = {"clip": ("clip",), "siglip": ("siglip",)}


class HFImageTextEncoder:
    def __init__(
        self, model: str, *, family: str, placement: Placement, batch_size: int = 32
    ) -> None:
        from transformers import AutoImageProcessor, AutoModel, AutoTokenizer

        if family not in FAMILIES:
            raise ValueError(f"unknown encoder family {family!r} (known: {', '.join(FAMILIES)})")
        self.family = family
        self.placement = placement
        self.batch_size = max(1, batch_size)
        self.model = load_model(AutoModel, model, "encoder", placement, FAMILIES[family])
        self.image_processor = load(AutoImageProcessor, model, f"{family} image processor")
        self.tokenizer = load(AutoTokenizer, model, f"{family} tokenizer")
        text_cfg = self.model.config.text_config
        self.max_text_tokens = int(getattr(text_cfg, "max_position_embeddings", 64))
        self._dim: int | None = None

    @property
    def dim(self) -> int:
        if self._dim is None:
            self._dim = int(self.encode_text(["object"]).shape[1])
        return self._dim

    @property
    def logit_scale(self) -> float:
        """The model's learned temperature (CLIP: ~100), for softmax over similarities."""
        scale = getattr(self.model, "logit_scale", None)
        return float(scale.exp().item()) if scale is not None else 100.0

    def encode_text(self, texts: list[str]) -> NDArray[np.float32]:
        import torch

        if not texts:
            return np.zeros((0, self._dim or 0), np.float32)
        out = []
        for start in range(0, len(texts), self.batch_size):
            chunk = [
                t.lower() if self.family == "siglip" else t
                for t in texts[start : start + self.batch_size]
            ]
            tokens = self.tokenizer(
                chunk,
                padding="max_length" if self.family == "siglip" else True,
                truncation=True,
                max_length=self.max_text_tokens,
                return_tensors="pt",
            )
            kwargs: dict[str, Any] = {"input_ids": tokens["input_ids"].to(self.placement.device)}
            if self.family == "clip" and "attention_mask" in tokens:
                kwargs["attention_mask"] = tokens["attention_mask"].to(self.placement.device)
            with torch.inference_mode():
                feats = first_tensor(self.model.get_text_features(**kwargs))
            out.append(feats.float().cpu().numpy())
        return normalise_rows(np.concatenate(out))

    def encode_images(self, crops: list[Image]) -> NDArray[np.float32]:
        import torch
        from PIL import Image as PILImage

        if not crops:
            return np.zeros((0, self._dim or 0), np.float32)
        out = []
        for start in range(0, len(crops), self.batch_size):
            images = [
                PILImage.fromarray(np.ascontiguousarray(c))
                for c in crops[start : start + self.batch_size]
            ]
            pixels = self.image_processor(images=images, return_tensors="pt")["pixel_values"]
            pixels = pixels.to(self.placement.device, self.placement.dtype)
            with torch.inference_mode():
                feats = first_tensor(self.model.get_image_features(pixel_values=pixels))
            out.append(feats.float().cpu().numpy())
        return normalise_rows(np.concatenate(out))
