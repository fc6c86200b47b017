"""A deterministic text encoder for tests: one seeded random unit vector per word, summed and
normalised, so phrases that share words score higher (a stand-in for MiniLM)."""

from __future__ import annotations

import zlib

import numpy as np
from numpy.typing import NDArray


class WordEncoder:
    @property
    def dim(self) -> int:
        return 256

    def encode_text(self, texts: list[str]) -> NDArray[np.float32]:
        out = np.zeros((len(texts), 256), np.float32)
        for i, t in enumerate(texts):
            for w in t.lower().split():
                out[i] += np.random.default_rng(zlib.crc32(w.encode())).normal(size=256)
        return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-9)
