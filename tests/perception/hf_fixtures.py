"""Tiny random-weight checkpoints for the transformers back-end tests (built once per session).

Importing this module sets ``HF_HUB_OFFLINE=1`` so nothing can reach the hub.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_VERBOSITY", "error")

pytest.importorskip("transformers")
torch = pytest.importorskip("torch")

from dovsg.perception.taggers import read_vocabulary  # noqa: E402
from dovsg.perception.tiny import FAMILIES, build_tiny  # noqa: E402

TEST_CLASSES = ["mug", "kitchen table", "chair", "bottle", "sofa", "plant"]


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """family -> folder of a tiny checkpoint written with save_pretrained."""
    root = tmp_path_factory.mktemp("tiny-models")
    vocabulary = read_vocabulary() + TEST_CLASSES
    threads = torch.get_num_threads()
    # one thread: tiny models gain nothing from more, and the CI machine is shared
    torch.set_num_threads(1)
    try:
        yield {f: build_tiny(f, root / f, vocabulary=vocabulary) for f in FAMILIES}
    finally:
        torch.set_num_threads(threads)
