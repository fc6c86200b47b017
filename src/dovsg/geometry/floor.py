"""Floor alignment without a detector: the world frame with the floor at z = 0 and +z up.

Method (issue 3; the release fits one RANSAC plane to detector floor points): extract up to
``max_planes`` RANSAC planes from successive remainders of a subsampled scan cloud, keep those
with enough support whose normal is within ``max_angle_to_down_deg`` of the cameras' mean
"down" (their image y-axis) and that lie *below* the camera centres, and take the lowest one.
Hand-held cameras are tilted, and on real scans the floor is often a small share of the points
below a larger table plane, so "largest plane" or "most vertical normal" would both be wrong.

When a perception back end supplies floor masks, their points are fitted directly instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import FloorConfig
from dovsg.errors import DovsgError
from dovsg.geometry.transforms import make_pose, rotation_between, transform_points
from dovsg.types import Pose


class FloorNotFoundError(DovsgError):
    """No plane qualified as the floor; the user must pass the alignment transform."""


@dataclass(frozen=True)
class Plane:
    """``normal . x + offset = 0``; ``normal`` is unit length and points "up" once oriented."""

    normal: NDArray[np.float64]
    offset: float
    support: float
    """Share of the (subsampled) points that are inliers."""
    inliers: int

    def signed_distance(self, points: NDArray[Any]) -> NDArray[np.float64]:
        return np.asarray(np.asarray(points, dtype=np.float64) @ self.normal + self.offset)

    def flipped(self) -> Plane:
        return Plane(-self.normal, -self.offset, self.support, self.inliers)


@dataclass(frozen=True)
class FloorAlignment:
    """The chosen floor and the world transform that puts it at z = 0 with +z up."""

    transform: Pose
    """4x4 old-world -> aligned-world; apply to points, left-multiply camera-to-world poses."""
    floor: Plane
    candidates: tuple[Plane, ...]
    camera_height_m: float
    """Median height of the camera centres above the floor after alignment."""

    def apply_to_poses(self, poses: NDArray[Any]) -> NDArray[np.float64]:
        return align_poses(poses, self.transform)


def mean_down(poses: NDArray[Any]) -> NDArray[np.float64]:
    """Unit mean of the cameras' +y axes (OpenCV: image down) in the world."""
    p = np.asarray(poses, dtype=np.float64).reshape(-1, 4, 4)
    down = p[:, :3, 1].mean(axis=0)
    norm = np.linalg.norm(down)
    if norm < 1e-6:
        raise FloorNotFoundError("camera 'down' directions cancel out; cannot tell up from down")
    return np.asarray(down / norm)


def align_poses(poses: NDArray[Any], transform: NDArray[Any]) -> NDArray[np.float64]:
    """Camera-to-world poses expressed in the aligned world: ``transform @ pose``."""
    p = np.asarray(poses, dtype=np.float64)
    return np.asarray(np.asarray(transform, dtype=np.float64) @ p)


def floor_transform(plane: Plane) -> Pose:
    """Rotate ``plane.normal`` (oriented up) onto +z and shift the plane to z = 0."""
    r = rotation_between(plane.normal, np.array([0.0, 0.0, 1.0]))
    # a point x on the plane has (R x)_z = normal . x = -offset, so lift by +offset
    return make_pose(r, np.array([0.0, 0.0, plane.offset]))


def _oriented(plane: Plane, centres: NDArray[np.float64]) -> Plane:
    """Flip the plane so that most camera centres have positive signed distance."""
    return plane if np.median(plane.signed_distance(centres)) >= 0 else plane.flipped()


def _refit(points: NDArray[np.float64], plane: Plane, band_m: float) -> Plane:
    """Least-squares plane through the points within ``band_m`` of a RANSAC plane."""
    near = points[np.abs(plane.signed_distance(points)) <= band_m]
    if near.shape[0] < 3:
        return plane
    centroid = near.mean(axis=0)
    _, _, vt = np.linalg.svd(near - centroid, full_matrices=False)
    n = vt[2] if vt[2] @ plane.normal >= 0 else -vt[2]
    return Plane(n, float(-n @ centroid), plane.support, plane.inliers)


def extract_planes(points: NDArray[Any], cfg: FloorConfig, seed: int = 0) -> list[Plane]:
    """RANSAC planes (Open3D ``segment_plane``) from successive remainders of ``points``."""
    import open3d as o3d

    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    total = pts.shape[0]
    remaining = pts
    planes: list[Plane] = []
    o3d.utility.random.seed(seed)
    while len(planes) < cfg.max_planes and remaining.shape[0] >= max(cfg.ransac_n, 3) * 10:
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(remaining))
        model, idx = cloud.segment_plane(
            distance_threshold=cfg.ransac_distance_m,
            ransac_n=cfg.ransac_n,
            num_iterations=cfg.ransac_iterations,
        )
        if len(idx) < cfg.ransac_n:
            break
        a, b, c, d = (float(v) for v in model)
        scale = float(np.linalg.norm([a, b, c]))
        planes.append(Plane(np.array([a, b, c]) / scale, d / scale, len(idx) / total, len(idx)))
        if len(idx) < cfg.min_support_ratio * total:
            break  # RANSAC finds the largest plane first: later ones would be smaller still
        keep = np.ones(remaining.shape[0], dtype=bool)
        keep[np.asarray(idx, dtype=np.int64)] = False
        remaining = remaining[keep]
    return planes


def _subsample(points: NDArray[Any], n: int, seed: int) -> NDArray[np.float64]:
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if pts.shape[0] > n:
        pts = pts[np.random.default_rng(seed).choice(pts.shape[0], n, replace=False)]
    return pts


def find_floor(
    points: NDArray[Any],
    camera_poses: NDArray[Any],
    cfg: FloorConfig | None = None,
    floor_points: NDArray[Any] | None = None,
    seed: int = 0,
) -> FloorAlignment:
    """Choose the floor plane of a scan and the transform that aligns it (see module doc).

    ``points`` are world points of the scan, ``camera_poses`` its (N, 4, 4) camera-to-world
    poses. ``floor_points``, when given (pixels a segmenter labelled "floor"), replace the
    candidate search: the best plane of those points is the floor.
    """
    cfg = cfg or FloorConfig()
    poses = np.asarray(camera_poses, dtype=np.float64).reshape(-1, 4, 4)
    if poses.shape[0] == 0:
        raise FloorNotFoundError("floor alignment needs at least one camera pose")
    centres = poses[:, :3, 3]
    up_guess = -mean_down(poses)
    max_angle = np.radians(cfg.max_angle_to_down_deg)

    from_mask = floor_points is not None and len(floor_points) >= cfg.ransac_n * 10
    source = floor_points if from_mask else points
    assert source is not None
    pts = _subsample(source, cfg.sample_points, seed)
    if pts.shape[0] < cfg.ransac_n * 10:
        raise FloorNotFoundError(
            f"only {pts.shape[0]} valid points; too few to fit a floor plane. "
            "Pass the floor transform explicitly."
        )
    candidates = [_oriented(p, centres) for p in extract_planes(pts, cfg, seed)]

    def qualifies(p: Plane) -> bool:
        angle = np.arccos(np.clip(p.normal @ up_guess, -1.0, 1.0))
        below = np.median(p.signed_distance(centres)) > 0
        return bool(
            angle <= max_angle and below and (from_mask or p.support >= cfg.min_support_ratio)
        )

    good = [p for p in candidates if qualifies(p)]
    if not good:
        found = ", ".join(
            f"{p.support:.1%} at "
            f"{np.degrees(np.arccos(np.clip(p.normal @ up_guess, -1, 1))):.0f} deg"
            for p in candidates
        )
        raise FloorNotFoundError(
            f"no floor plane: none of {len(candidates)} RANSAC planes ({found or 'none'}) has "
            f">= {cfg.min_support_ratio:.0%} support, a normal within "
            f"{cfg.max_angle_to_down_deg:.0f} deg of the cameras' down direction, and the cameras "
            "above it. Pass the floor transform explicitly (a 4x4 world -> floor-aligned matrix)."
        )
    # Lowest = farthest below the cameras; with a mask the best-supported plane wins.
    if from_mask:
        floor = max(good, key=lambda p: p.support)
    else:
        floor = max(good, key=lambda p: float(np.median(p.signed_distance(centres))))
    floor = _oriented(_refit(pts, floor, cfg.ransac_distance_m / 2), centres)
    transform = floor_transform(floor)
    heights = transform_points(transform, centres)[:, 2]
    return FloorAlignment(transform, floor, tuple(candidates), float(np.median(heights)))
