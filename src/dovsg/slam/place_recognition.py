"""Appearance-based loop-closure candidates: ORB keypoints lifted to 3-D by depth, matched
between keyframes, and a 3-point rigid RANSAC that also gives the registration its start.

Pose proximity alone misses a loop once the track has drifted by more than its search radius;
matching appearance does not depend on the current pose estimate, and the RANSAC transform
lets the dense registration start near the truth even when the poses disagree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.geometry.transforms import rigid_align, transform_points
from dovsg.types import RGBDFrame


@dataclass(frozen=True)
class PlaceFeatures:
    """Keypoints of one keyframe that have valid depth: camera-frame 3-D points + ORB bits."""

    points: NDArray[np.float64]
    """(N, 3) camera coordinates, metres."""
    descriptors: NDArray[np.uint8]
    """(N, 32) ORB descriptors."""

    def __len__(self) -> int:
        return int(self.points.shape[0])


@dataclass(frozen=True)
class PlaceMatch:
    keyframe: int
    inliers: int
    transform: NDArray[np.float64]
    """Query camera -> matched keyframe camera (``pose_kf @ transform = pose_query``)."""


def describe(frame: RGBDFrame, cfg: OdometryConfig) -> PlaceFeatures:
    """ORB keypoints of a frame with depth in range, lifted to camera coordinates."""
    import cv2

    gray = cv2.cvtColor(np.ascontiguousarray(frame.rgb), cv2.COLOR_RGB2GRAY)
    orb = cv2.ORB_create(nfeatures=int(cfg.place_features))  # type: ignore[attr-defined]
    keypoints, desc = orb.detectAndCompute(gray, None)
    if desc is None or not keypoints:
        return PlaceFeatures(np.zeros((0, 3)), np.zeros((0, 32), np.uint8))
    uv = np.array([kp.pt for kp in keypoints], dtype=np.float64)
    h, w = frame.depth.shape
    col = np.clip(np.round(uv[:, 0]).astype(np.int64), 0, w - 1)
    row = np.clip(np.round(uv[:, 1]).astype(np.int64), 0, h - 1)
    z = np.asarray(frame.depth, dtype=np.float64)[row, col]
    ok = (z >= cfg.depth_min_m) & (z <= cfg.depth_max_m)
    intr = frame.intrinsics
    points = np.column_stack(
        [(uv[ok, 0] - intr.cx) / intr.fx * z[ok], (uv[ok, 1] - intr.cy) / intr.fy * z[ok], z[ok]]
    )
    return PlaceFeatures(points, np.asarray(desc[ok], dtype=np.uint8))


def ratio_matches(
    query: NDArray[np.uint8], stored: NDArray[np.uint8], ratio: float
) -> NDArray[Any]:
    """(M, 2) index pairs (query, stored) passing Lowe's ratio test on Hamming distance."""
    import cv2

    if len(query) < 2 or len(stored) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(query, stored, k=2)
    pairs = [
        (m.queryIdx, m.trainIdx)
        for m, n in (p for p in knn if len(p) == 2)
        if m.distance < ratio * n.distance
    ]
    return np.array(pairs, dtype=np.int64).reshape(-1, 2)


def _batch_kabsch(src: NDArray[Any], dst: NDArray[Any]) -> NDArray[np.float64]:
    """(H, 4, 4) rigid transforms with ``dst[h] ~ T[h] @ src[h]`` for (H, K, 3) point sets."""
    cs, cd = src.mean(axis=1, keepdims=True), dst.mean(axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(np.einsum("hki,hkj->hij", dst - cd, src - cs))
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.ones((len(src), 3))
    fix[:, 2] = d
    r = (u * fix[:, None, :]) @ vt
    out = np.tile(np.eye(4), (len(src), 1, 1))
    out[:, :3, :3] = r
    out[:, :3, 3] = cd[:, 0] - np.einsum("hij,hj->hi", r, cs[:, 0])
    return out


def rigid_ransac(
    src: NDArray[Any], dst: NDArray[Any], threshold: float, iterations: int, seed: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Rigid transform ``dst ~ T @ src`` from 3-point samples, refit on the best inlier set
    (all hypotheses scored at once)."""
    src, dst = np.asarray(src, dtype=np.float64), np.asarray(dst, dtype=np.float64)
    n = len(src)
    if n < 3:
        return np.eye(4), np.zeros(n, dtype=bool)
    rng = np.random.default_rng(seed)
    samples = np.argsort(rng.random((iterations, n)), axis=1)[:, :3]
    hyp = _batch_kabsch(src[samples], dst[samples])
    moved = np.einsum("hij,nj->hni", hyp[:, :3, :3], src) + hyp[:, None, :3, 3]
    inliers = np.linalg.norm(moved - dst[None], axis=2) < threshold
    best = inliers[int(np.argmax(inliers.sum(axis=1)))]
    if best.sum() < 3:
        return np.eye(4), best
    t, _ = rigid_align(src[best], dst[best])
    return t, np.linalg.norm(transform_points(t, src) - dst, axis=1) < threshold


@dataclass
class PlaceDatabase:
    """Per-keyframe place features, queried by every new keyframe."""

    cfg: OdometryConfig
    features: list[PlaceFeatures] = field(default_factory=list)

    def add(self, features: PlaceFeatures) -> int:
        self.features.append(features)
        return len(self.features) - 1

    def candidates(self, query: int) -> list[PlaceMatch]:
        """Older keyframes (beyond ``loop_min_separation``) that share enough geometrically
        consistent ORB matches with keyframe ``query``, most inliers first."""
        cfg = self.cfg
        q = self.features[query]
        found: list[PlaceMatch] = []
        for k in range(0, query - cfg.loop_min_separation + 1):
            stored = self.features[k]
            pairs = ratio_matches(q.descriptors, stored.descriptors, cfg.place_ratio)
            if len(pairs) < cfg.place_min_inliers:
                continue
            t, inl = rigid_ransac(
                q.points[pairs[:, 0]],
                stored.points[pairs[:, 1]],
                cfg.place_inlier_m,
                cfg.place_ransac_iterations,
                seed=query * 100003 + k,
            )
            if int(inl.sum()) >= cfg.place_min_inliers:
                found.append(PlaceMatch(k, int(inl.sum()), t))
        found.sort(key=lambda m: -m.inliers)
        return found[: cfg.place_max_candidates]
