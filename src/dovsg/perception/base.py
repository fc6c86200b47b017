"""Small protocols every perception back end implements, and the record they produce.

A pipeline is tagger -> detector -> segmenter -> image-text encoder (the paper: RAM ->
Grounding DINO -> SAM2 -> CLIP). Back ends live in their own modules and import their heavy
dependencies lazily; they are chosen by name in ``Config.perception``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

Image = NDArray[np.uint8]
"""HxWx3 RGB uint8."""
Boxes = NDArray[np.float32]
"""(N, 4) pixel boxes x0, y0, x1, y1."""


@dataclass
class Detection:
    """One 2-D object hypothesis in one view.

    ``mask`` is HxW bool; features are unit vectors (or None before encoding).
    """

    mask: NDArray[np.bool_]
    box: NDArray[np.float32]
    label: str
    score: float
    visual_feature: NDArray[np.float32] | None = None
    text_feature: NDArray[np.float32] | None = None
    meta: dict[str, Any] | None = None


@dataclass
class BoxDetections:
    boxes: Boxes
    scores: NDArray[np.float32]
    labels: list[str]

    def __len__(self) -> int:
        return len(self.labels)


@runtime_checkable
class Tagger(Protocol):
    def tag(self, image: Image) -> list[str]:
        """Class names present in the image."""
        ...


@runtime_checkable
class Detector(Protocol):
    def detect(self, image: Image, classes: list[str]) -> BoxDetections:
        """Boxes, scores and labels (one of ``classes``) in pixel coordinates."""
        ...


@runtime_checkable
class Segmenter(Protocol):
    def segment(self, image: Image, boxes: Boxes) -> tuple[NDArray[np.bool_], NDArray[np.float32]]:
        """(N, H, W) masks, one per box, and their predicted quality scores."""
        ...


@runtime_checkable
class TextEncoder(Protocol):
    @property
    def dim(self) -> int: ...

    def encode_text(self, texts: list[str]) -> NDArray[np.float32]:
        """(N, D) unit vectors."""
        ...


@runtime_checkable
class ImageTextEncoder(TextEncoder, Protocol):
    def encode_images(self, crops: list[Image]) -> NDArray[np.float32]:
        """(N, D) unit vectors in the same space as :meth:`encode_text`."""
        ...


def normalise_rows(x: NDArray[Any], eps: float = 1e-12) -> NDArray[np.float32]:
    x = np.asarray(x, dtype=np.float32)
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), eps)
