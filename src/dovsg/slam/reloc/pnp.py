"""One base pose from the 2-D-3-D matches of every view of an observation.

Every view ``v`` sees world point X at ``K_v * (C_v^-1 * B^-1 * X)``, with ``C_v`` its
camera_to_base and ``B`` the shared base-to-world pose. Hypotheses come from OpenCV's
PnP-RANSAC on each view (and on each keyframe's matches of that view); each is turned into a
base pose, scored by its inliers over *all* views, and the best is refined by robust
least squares over all views' inliers at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.transforms import invert, make_pose
from dovsg.types import Pose

MIN_RANSAC_POINTS = 6


@dataclass(frozen=True)
class ViewMatches:
    """Matches of one view: pixels, world points, and the keyframe each match came from."""

    k: NDArray[np.float64]  # 3x3 calibration
    camera_to_base: Pose
    uv: NDArray[np.float64]  # (n, 2)
    xyz: NDArray[np.float64]  # (n, 3) world
    keyframe: NDArray[np.int64]  # (n,)
    query_xyz: NDArray[np.float64] | None = None  # (n, 3) camera frame, NaN without depth


@dataclass(frozen=True)
class PnPEstimate:
    base_pose: Pose
    inliers: int
    inlier_keyframes: dict[int, int]  # keyframe index -> inlier count


def reprojection_errors(base_pose: Pose, views: Sequence[ViewMatches]) -> list[NDArray[np.float64]]:
    """Pixel error of every match of every view under one base pose (inf behind the camera)."""
    out = []
    b_inv = invert(base_pose)
    for view in views:
        w2c = invert(view.camera_to_base) @ b_inv
        cam = view.xyz @ w2c[:3, :3].T + w2c[:3, 3]
        z = cam[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            proj = cam[:, :2] / z[:, None] * np.diag(view.k)[:2] + view.k[:2, 2]
        err = np.linalg.norm(proj - view.uv, axis=1)
        out.append(np.where(z > 1e-6, err, np.inf))
    return out


def _ransac(view: ViewMatches, sel: NDArray[np.bool_], threshold: float, iters: int) -> Pose | None:
    import cv2

    if int(sel.sum()) < MIN_RANSAC_POINTS:
        return None
    # OpenCV's RANSAC draws from a process-wide generator: seed it so a query's pose does not
    # depend on what ran before it in the process
    cv2.setRNGSeed(0)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        view.xyz[sel].astype(np.float64),
        view.uv[sel].astype(np.float64),
        view.k,
        None,
        iterationsCount=iters,
        reprojectionError=threshold,
        confidence=0.999,
    )
    if not ok or inl is None or len(inl) < MIN_RANSAC_POINTS:
        return None
    w2c = make_pose(cv2.Rodrigues(rvec)[0], tvec)
    return invert(w2c) @ invert(view.camera_to_base)  # camera-to-world times base-to-camera


def _refine(
    base_pose: Pose, views: Sequence[ViewMatches], masks: list[NDArray[np.bool_]], threshold: float
) -> Pose:
    """Robust (Huber) least squares on the 6-dof base pose over every view's inliers."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    subsets = [
        ViewMatches(v.k, v.camera_to_base, v.uv[m], v.xyz[m], v.keyframe[m])
        for v, m in zip(views, masks, strict=True)
    ]

    def pose_of(x: NDArray[np.float64]) -> Pose:
        return make_pose(Rotation.from_rotvec(x[:3]).as_matrix(), x[3:])

    def residuals(x: NDArray[np.float64]) -> NDArray[np.float64]:
        b_inv = invert(pose_of(x))
        res = []
        for view in subsets:
            w2c = invert(view.camera_to_base) @ b_inv
            cam = view.xyz @ w2c[:3, :3].T + w2c[:3, 3]
            z = np.maximum(cam[:, 2], 1e-6)
            proj = cam[:, :2] / z[:, None] * np.diag(view.k)[:2] + view.k[:2, 2]
            res.append((proj - view.uv).reshape(-1))
        return np.concatenate(res)

    x0 = np.concatenate([Rotation.from_matrix(base_pose[:3, :3]).as_rotvec(), base_pose[:3, 3]])
    sol = least_squares(residuals, x0, loss="huber", f_scale=threshold / 2, max_nfev=50)
    return pose_of(sol.x)


def kabsch(src: NDArray[np.float64], dst: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rigid transforms (..., 4, 4) taking src onto dst, batched over leading axes."""
    cs, cd = src.mean(axis=-2, keepdims=True), dst.mean(axis=-2, keepdims=True)
    h = np.swapaxes(src - cs, -1, -2) @ (dst - cd)
    u, _, vt = np.linalg.svd(h)
    v, ut = np.swapaxes(vt, -1, -2), np.swapaxes(u, -1, -2)
    fix = np.ones(u.shape[:-1])
    fix[..., -1] = np.sign(np.linalg.det(v @ ut))  # no reflections
    r = v @ (fix[..., :, None] * ut)
    out = np.zeros((*src.shape[:-2], 4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = cd[..., 0, :] - (r @ np.swapaxes(cs, -1, -2))[..., 0]
    out[..., 3, 3] = 1.0
    return out


def rigid_ransac(
    src: NDArray[np.float64],
    dst: NDArray[np.float64],
    threshold_m: float,
    iterations: int,
    seed: int = 0,
) -> tuple[Pose, NDArray[np.bool_]] | None:
    """3-point RANSAC on 3-D-3-D matches (all hypotheses at once), refit on the inliers."""
    n = len(src)
    if n < 3:
        return None
    rng = np.random.default_rng(seed)
    idx = np.argsort(rng.random((iterations, n)), axis=1)[:, :3]
    hyp = kabsch(src[idx], dst[idx])
    moved = np.einsum("hij,nj->hni", hyp[:, :3, :3], src) + hyp[:, None, :3, 3]
    inl = np.linalg.norm(moved - dst[None], axis=2) < threshold_m
    best = inl[int(np.argmax(inl.sum(axis=1)))]
    if best.sum() < 3:
        return None
    pose = kabsch(src[best], dst[best])
    inl = np.linalg.norm(src @ pose[:3, :3].T + pose[:3, 3] - dst, axis=1) < threshold_m
    return pose, inl


def _rigid_hypothesis(
    views: Sequence[ViewMatches], threshold_m: float, iterations: int
) -> tuple[Pose, int] | None:
    """Base pose from all views' matched keypoints that have depth (base frame -> world)."""
    src, dst = [], []
    for view in views:
        if view.query_xyz is None:
            continue
        ok = np.all(np.isfinite(view.query_xyz), axis=1)
        c2b = view.camera_to_base
        src.append(view.query_xyz[ok] @ c2b[:3, :3].T + c2b[:3, 3])
        dst.append(view.xyz[ok])
    if not src:
        return None
    found = rigid_ransac(np.concatenate(src), np.concatenate(dst), threshold_m, iterations)
    return None if found is None else (found[0], int(found[1].sum()))


def solve_base_pose(
    views: Sequence[ViewMatches],
    threshold_px: float,
    iterations: int,
    min_inliers: int,
    rigid_threshold_m: float = 0.05,
    min_rigid_inliers: int = 0,
) -> PnPEstimate | None:
    """The best-supported base pose over all views, or None below ``min_inliers``.

    With query depth (``query_xyz``) a 3-D-3-D RANSAC hypothesis joins the PnP ones; when PnP
    has too few inliers, it alone is kept if ``min_rigid_inliers`` matches agree with it in 3-D
    (ICP and its fitness test then have to confirm it).
    """
    rigid = _rigid_hypothesis(views, rigid_threshold_m, iterations) if min_rigid_inliers else None
    hypotheses: list[Pose] = []
    for view in views:
        everything = np.ones(len(view.uv), dtype=bool)
        candidates = [everything] + [view.keyframe == kf for kf in np.unique(view.keyframe)]
        for sel in candidates:
            if sel is not everything and int(sel.sum()) < min_inliers:
                continue
            pose = _ransac(view, sel, threshold_px, iterations)
            if pose is not None:
                hypotheses.append(pose)
    if rigid is not None:
        hypotheses.append(rigid[0])
    if not hypotheses:
        return None
    scores = [
        sum(int((e < threshold_px).sum()) for e in reprojection_errors(h, views))
        for h in hypotheses
    ]
    best = hypotheses[int(np.argmax(scores))]
    if max(scores) < min_inliers:
        if rigid is None or rigid[1] < min_rigid_inliers:
            return None
        # few matches, but they agree in 3-D: hand the rigid estimate to ICP unrefined
        return PnPEstimate(rigid[0], rigid[1], _per_keyframe(rigid[0], views, 2 * threshold_px))
    for _ in range(2):
        masks = [e < threshold_px for e in reprojection_errors(best, views)]
        best = _refine(best, views, masks, threshold_px)
    masks = [e < threshold_px for e in reprojection_errors(best, views)]
    inliers = int(sum(int(m.sum()) for m in masks))
    if inliers < min_inliers:
        return None
    return PnPEstimate(best, inliers, _per_keyframe(best, views, threshold_px))


def _per_keyframe(pose: Pose, views: Sequence[ViewMatches], threshold_px: float) -> dict[int, int]:
    per_kf: dict[int, int] = {}
    for view, e in zip(views, reprojection_errors(pose, views), strict=True):
        kfs, counts = np.unique(view.keyframe[e < threshold_px], return_counts=True)
        for kf, c in zip(kfs.tolist(), counts.tolist(), strict=True):
            per_kf[int(kf)] = per_kf.get(int(kf), 0) + int(c)
    return per_kf
