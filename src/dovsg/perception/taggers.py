"""Taggers: which class names to ask the detector for in an image.

The paper tags with Recognize-Anything (RAM), whose weights are not published in a
transformers format; the default here is zero-shot tagging with the image-text encoder over a
shipped household vocabulary. A fixed class list and an adapter for the ``ram`` package are
the alternatives.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.errors import DovsgError
from dovsg.perception.base import Image, ImageTextEncoder


def read_vocabulary(path: str | Path | None = None) -> list[str]:
    """Class names, one per line, '#' comments and blanks skipped, duplicates removed.

    ``None`` or an empty string reads the shipped household vocabulary.
    """
    if path:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except OSError as exc:
            raise DovsgError(
                f"{path}: cannot read the tagging vocabulary ({exc.strerror})"
            ) from None
        origin = str(path)
    else:
        text = resources.files("dovsg").joinpath("data/household_vocabulary.txt").read_text("utf-8")
        origin = "shipped vocabulary"
    names = [line.split("#", 1)[0].strip().lower() for line in text.splitlines()]
    names = list(dict.fromkeys(n for n in names if n))
    if not names:
        raise DovsgError(f"{origin}: no class names in the tagging vocabulary")
    return names


def image_views(image: Image, grid: int) -> list[Image]:
    """The whole image plus a ``grid`` x ``grid`` tiling (grid <= 1: the whole image only)."""
    views = [image]
    if grid > 1:
        h, w = image.shape[:2]
        ys = np.linspace(0, h, grid + 1).astype(int)
        xs = np.linspace(0, w, grid + 1).astype(int)
        views += [
            image[ys[i] : ys[i + 1], xs[j] : xs[j + 1]]
            for i in range(grid)
            for j in range(grid)
            if ys[i + 1] > ys[i] and xs[j + 1] > xs[j]
        ]
    return views


def select_tags(
    probabilities: NDArray[Any], names: list[str], top_k: int, min_probability: float
) -> list[str]:
    """Classes by their best per-view probability, those >= ``min_probability``, at most k."""
    best = np.asarray(probabilities, np.float64).max(axis=0)
    order = np.argsort(-best, kind="stable")[: max(top_k, 0)]
    return [names[i] for i in order if best[i] >= min_probability]


class ZeroShotTagger:
    """Scores every vocabulary entry against the image and its tiles with CLIP-style softmax."""

    def __init__(
        self,
        encoder: ImageTextEncoder,
        vocabulary: list[str],
        *,
        prompt: str = "a photo of a {}",
        top_k: int = 20,
        min_probability: float = 0.02,
        grid: int = 2,
    ) -> None:
        if not vocabulary:
            raise DovsgError("zero-shot tagger: empty vocabulary")
        self.encoder = encoder
        self.vocabulary = list(vocabulary)
        self.prompt = prompt
        self.top_k = top_k
        self.min_probability = min_probability
        self.grid = grid
        self._text: NDArray[np.float32] | None = None

    @property
    def text_features(self) -> NDArray[np.float32]:
        if self._text is None:  # encoded once per tagger, on first use
            self._text = self.encoder.encode_text([self.prompt.format(c) for c in self.vocabulary])
        return self._text

    def probabilities(self, image: Image) -> NDArray[np.float64]:
        """(views, classes) softmax over the vocabulary per view."""
        views = self.encoder.encode_images(image_views(image, self.grid))
        scale = float(getattr(self.encoder, "logit_scale", 100.0))
        logits = scale * (views.astype(np.float64) @ self.text_features.T.astype(np.float64))
        logits -= logits.max(axis=1, keepdims=True)
        p = np.exp(logits)
        return p / p.sum(axis=1, keepdims=True)

    def tag(self, image: Image) -> list[str]:
        return select_tags(
            self.probabilities(image), self.vocabulary, self.top_k, self.min_probability
        )


class FixedClassTagger:
    """Always the same class list (a user who knows what to look for)."""

    def __init__(self, classes: list[str]) -> None:
        names = list(dict.fromkeys(c.strip().lower() for c in classes if c.strip()))
        if not names:
            raise DovsgError("class-list tagger: perception.tagger_classes is empty")
        self.classes = names

    def tag(self, image: Image) -> list[str]:
        return list(self.classes)


class RecognizeAnythingTagger:
    """Adapter for the ``recognize-anything`` package (``ram``) and a RAM / RAM++ checkpoint.

    Not installable from PyPI; users install it from its repository and name the checkpoint
    file in ``perception.tagger_model``.
    """

    def __init__(
        self, checkpoint: str, *, device: str = "cpu", image_size: int = 384, plus: bool = True
    ) -> None:
        try:
            from ram import get_transform
            from ram import inference_ram as inference
            from ram.models import ram, ram_plus
        except ImportError:
            raise DovsgError(
                "tagger 'ram' needs the recognize-anything package "
                "(pip install git+https://github.com/xinyu1205/recognize-anything) "
                "and a checkpoint in perception.tagger_model; or use tagger=zeroshot"
            ) from None
        if not checkpoint or not Path(checkpoint).is_file():
            raise DovsgError(f"{checkpoint or '(empty)'}: RAM checkpoint file not found")
        build = ram_plus if plus else ram
        self.model = build(pretrained=checkpoint, image_size=image_size, vit="swin_l")
        self.model = self.model.eval().to(device)
        self.transform = get_transform(image_size=image_size)
        self.device = device
        self._inference = inference

    def tag(self, image: Image) -> list[str]:
        from PIL import Image as PILImage

        x = self.transform(PILImage.fromarray(np.ascontiguousarray(image))).unsqueeze(0)
        english = self._inference(x.to(self.device), self.model)[0]
        return [t.strip().lower() for t in english.split("|") if t.strip()]
