"""Image features for relocalisation: a global thumbnail descriptor and RootSIFT keypoints.

OpenCV is imported lazily so that importing the package stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.types import Intrinsics

F32 = NDArray[np.float32]


@dataclass(frozen=True)
class LocalFeatures:
    """Keypoints at full-resolution pixel coordinates with unit-norm RootSIFT descriptors."""

    uv: F32  # (N, 2) u, v
    desc: F32  # (N, 128)

    def __len__(self) -> int:
        return int(self.uv.shape[0])

    def subset(self, keep: NDArray[Any]) -> LocalFeatures:
        return LocalFeatures(self.uv[keep], self.desc[keep])


def to_gray(rgb: NDArray[np.uint8]) -> NDArray[Any]:
    import cv2

    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def global_descriptor(rgb: NDArray[np.uint8], size: tuple[int, int]) -> F32:
    """A tiny blurred, zero-mean, unit-norm grey thumbnail: cosine similarity ranks places.

    Cheap (about a millisecond) and, for a map of nearby keyframes, enough to pick the few
    that local matching then verifies.
    """
    import cv2

    thumb: NDArray[Any] = cv2.resize(to_gray(rgb), size, interpolation=cv2.INTER_AREA)
    thumb = thumb.astype(np.float32)
    thumb = cv2.GaussianBlur(thumb, (3, 3), 0)
    thumb -= thumb.mean()
    norm = float(np.linalg.norm(thumb))
    return (thumb.reshape(-1) / norm if norm > 0 else thumb.reshape(-1)).astype(np.float32)


def train_vocabulary(descriptors: F32, words: int, seed: int = 0) -> F32:
    """k-means centres of (a sample of) the keyframes' RootSIFT descriptors."""
    from scipy.cluster.vq import kmeans2

    rng = np.random.default_rng(seed)
    sample = descriptors
    if len(sample) > 200 * words:
        sample = sample[rng.choice(len(sample), 200 * words, replace=False)]
    words = max(1, min(words, len(sample)))
    centres, _ = kmeans2(sample.astype(np.float64), words, iter=20, minit="++", seed=seed)
    return centres.astype(np.float32)


def vlad(desc: F32, vocabulary: F32) -> F32:
    """VLAD (Jegou et al. 2010) with intra- and power-normalisation (Arandjelovic 2013).

    Residuals to the nearest word, summed per word: a global descriptor that reuses the local
    features the query computes anyway, and is far less sensitive to viewpoint than pixels.
    """
    k, dim = vocabulary.shape
    out = np.zeros((k, dim), dtype=np.float32)
    if len(desc):
        d2 = (vocabulary**2).sum(axis=1)[None, :] - 2.0 * desc @ vocabulary.T
        word = np.argmin(d2, axis=1)
        np.add.at(out, word, desc - vocabulary[word])
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
    flat = out.reshape(-1)
    flat = np.sign(flat) * np.sqrt(np.abs(flat))
    return (flat / max(float(np.linalg.norm(flat)), 1e-12)).astype(np.float32)


def extract_sift(rgb: NDArray[np.uint8], cfg: RelocConfig) -> LocalFeatures:
    import cv2

    gray: NDArray[Any] = to_gray(rgb)
    scale = float(cfg.sift_image_scale)
    if scale != 1.0:
        h, w = gray.shape
        gray = cv2.resize(gray, (round(w * scale), round(h * scale)), interpolation=cv2.INTER_AREA)
    sift = cv2.SIFT_create(nfeatures=int(cfg.sift_features))  # type: ignore[attr-defined]
    keypoints, desc = sift.detectAndCompute(gray, None)
    if desc is None or len(keypoints) == 0:
        return LocalFeatures(np.zeros((0, 2), np.float32), np.zeros((0, 128), np.float32))
    uv = np.array([kp.pt for kp in keypoints], dtype=np.float32)
    if scale != 1.0:  # pixel centres: x + 0.5 = (x' + 0.5) / s
        uv = (uv + 0.5) / scale - 0.5
    return LocalFeatures(uv, root_sift(desc))


def root_sift(desc: NDArray[Any]) -> F32:
    """Hellinger-normalised SIFT (Arandjelovic & Zisserman 2012): L1, sqrt, unit L2 norm."""
    d = np.asarray(desc, dtype=np.float32)
    d = np.sqrt(d / np.maximum(d.sum(axis=1, keepdims=True), 1e-12))
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)


def lift_to_3d(
    uv: F32,
    depth: NDArray[Any],
    intr: Intrinsics,
    pose: NDArray[Any] | None,
    cfg: RelocConfig,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """3-D points of keypoints (world if ``pose``), and which keypoints have trustworthy depth.

    A keypoint is kept only where the depth is valid, below ``depth_max_m`` and locally smooth:
    keypoints sit on edges, where colour and depth of a Kinect disagree by a few pixels.
    """
    import cv2

    d = np.where(np.isfinite(depth), depth, 0).astype(np.float32)
    kernel = np.ones((5, 5), np.uint8)
    big = np.float32(1e3)
    lo = cv2.erode(np.where(d > 0, d, big), kernel)  # min over valid neighbours
    hi = cv2.dilate(d, kernel)
    u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, intr.width - 1)
    v = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, intr.height - 1)
    z = d[v, u].astype(np.float64)
    spread = hi[v, u] - lo[v, u]
    ok = (z > 0) & (z <= cfg.depth_max_m) & (spread <= cfg.depth_edge_m)
    x = (uv[:, 0] - intr.cx) / intr.fx * z
    y = (uv[:, 1] - intr.cy) / intr.fy * z
    pts = np.stack([x, y, z], axis=1)
    if pose is not None:
        pts = pts @ np.asarray(pose)[:3, :3].T + np.asarray(pose)[:3, 3]
    return pts, ok


def ratio_matches(
    query: F32, train: F32, ratio: float
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Nearest-neighbour matches passing Lowe's ratio test, by one exact matrix product.

    For unit-norm descriptors the squared distance is 2 - 2 * dot, so a GEMM gives every pair.
    Returns (query indices, train indices).
    """
    empty = np.zeros(0, np.int64)
    if len(query) == 0 or len(train) < 2:
        return empty, empty
    sim = query @ train.T
    top2 = np.argpartition(-sim, 1, axis=1)[:, :2]
    rows = np.arange(len(query))
    s0, s1 = sim[rows, top2[:, 0]], sim[rows, top2[:, 1]]
    first = np.where(s0 >= s1, top2[:, 0], top2[:, 1])
    best, second = np.maximum(s0, s1), np.minimum(s0, s1)
    d_best = np.sqrt(np.maximum(2.0 - 2.0 * best, 0.0))
    d_second = np.sqrt(np.maximum(2.0 - 2.0 * second, 0.0))
    keep = d_best < ratio * d_second
    return rows[keep].astype(np.int64), first[keep].astype(np.int64)
