"""The CPU default relocaliser: retrieval -> RootSIFT matching -> joint PnP -> coloured ICP.

It needs no training (the paper's ACE regressor and LightGlue need a GPU): keyframes are ranked
by their global descriptor, the top ones are matched with Lowe's ratio test, one base pose is
estimated from every view's 2-D-3-D matches, and multi-scale coloured ICP of all views' points
(expressed in the base frame) against the best-matched keyframes' points refines it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from dovsg.config import RelocConfig
from dovsg.geometry.camera import backproject, project_to_pixels
from dovsg.geometry.transforms import transform_points
from dovsg.slam.reloc.database import KeyframeCloud, KeyframeDatabase
from dovsg.slam.reloc.features import (
    LocalFeatures,
    extract_sift,
    global_descriptor,
    lift_to_3d,
    ratio_matches,
    vlad,
)
from dovsg.slam.reloc.icp import multiscale_coloured_icp
from dovsg.slam.reloc.pnp import ViewMatches, reprojection_errors, solve_base_pose
from dovsg.slam.reloc.result import FailureReason, RelocConfidence, RelocResult
from dovsg.slam.reloc.views import base_prior, camera_to_base, check_views
from dovsg.types import Pose, RGBDFrame


def _pixel_values(mask: NDArray[np.bool_], uv: NDArray[np.float32]) -> NDArray[np.bool_]:
    h, w = mask.shape
    u = np.clip(np.rint(uv[:, 0]).astype(np.int64), 0, w - 1)
    v = np.clip(np.rint(uv[:, 1]).astype(np.int64), 0, h - 1)
    return mask[v, u]


class FeatureRelocaliser:
    """Implements :class:`dovsg.slam.reloc.result.Relocaliser` over a :class:`KeyframeDatabase`."""

    def __init__(self, database: KeyframeDatabase, cfg: RelocConfig | None = None) -> None:
        self.database = database
        self.cfg = cfg or RelocConfig()
        if [float(v) for v in self.cfg.icp_voxel_sizes_m] != database.voxel_sizes_m:
            raise ValueError(
                f"database voxel sizes {database.voxel_sizes_m} differ from the config's "
                f"{self.cfg.icp_voxel_sizes_m}; rebuild the keyframes"
            )

    # ---- steps ------------------------------------------------------------------------
    def similarities(
        self, views: Sequence[RGBDFrame], feats: Sequence[LocalFeatures]
    ) -> NDArray[np.float32]:
        """Cosine similarity of every keyframe to the observation (best over its views)."""
        db, mode = self.database, self.cfg.global_descriptor
        per_view = []
        for view, f in zip(views, feats, strict=True):
            sim = np.zeros(len(db), dtype=np.float32)
            if mode in ("vlad", "both"):
                sim += db.vlad_descriptors @ vlad(f.desc, db.vocabulary)
            if mode in ("thumbnail", "both"):
                sim += db.global_descriptors @ global_descriptor(view.rgb, db.thumbnail_size)
            per_view.append(sim)
        return np.stack(per_view).max(axis=0)

    def candidates(
        self, views: Sequence[RGBDFrame], feats: Sequence[LocalFeatures], prior: Pose | None
    ) -> list[int]:
        """Top-k keyframes by global similarity, plus those near the prior."""
        db = self.database
        sims = self.similarities(views, feats)
        k = min(int(self.cfg.retrieval_top_k), len(db))
        ranked = [int(i) for i in np.argsort(-sims)[:k]]
        if prior is not None:
            centres = [(prior @ camera_to_base(v))[:3, 3] for v in views]
            dist = np.min([np.linalg.norm(db.poses[:, :3, 3] - c, axis=1) for c in centres], axis=0)
            near = [
                int(i) for i in np.argsort(dist)[:k] if dist[i] <= self.cfg.max_prior_distance_m
            ]
            ranked += [i for i in near if i not in ranked]
        return ranked

    def match(
        self, views: Sequence[RGBDFrame], feats: Sequence[LocalFeatures], keyframes: list[int]
    ) -> list[ViewMatches]:
        out = []
        for view, f in zip(views, feats, strict=True):
            q_xyz, q_ok = lift_to_3d(f.uv, view.depth, view.intrinsics, None, self.cfg)
            q_xyz[~q_ok] = np.nan
            uv, xyz, kf_of, qx = [], [], [], []
            for kf in keyframes:
                _, desc, pts = self.database.keypoints(kf)
                qi, ti = ratio_matches(f.desc, desc, float(self.cfg.ratio_test))
                uv.append(f.uv[qi])
                xyz.append(pts[ti])
                kf_of.append(np.full(len(qi), kf, dtype=np.int64))
                qx.append(q_xyz[qi])
            out.append(
                ViewMatches(
                    view.intrinsics.matrix,
                    camera_to_base(view),
                    np.concatenate(uv).astype(np.float64),
                    np.concatenate(xyz).astype(np.float64),
                    np.concatenate(kf_of),
                    np.concatenate(qx),
                )
            )
        return out

    def auto_stride(self, view: RGBDFrame) -> int:
        """Largest pixel stride whose footprint at the median depth fits in the finest voxel."""
        depth = np.asarray(view.depth)
        z = float(np.median(depth[np.isfinite(depth) & (depth > 0)]))
        finest = min(float(v) for v in self.cfg.icp_voxel_sizes_m)
        return max(1, int(finest * view.intrinsics.fx / max(z, 1e-3)))

    def source_points(self, views: Sequence[RGBDFrame]) -> tuple[NDArray[np.float64], NDArray]:
        """All views' points in the base frame (strided pixels) and their colours in [0, 1]."""
        xyz, rgb = [], []
        for view in views:
            depth = np.asarray(view.depth)
            stride = int(self.cfg.icp_query_pixel_stride) or self.auto_stride(view)
            keep = np.zeros(depth.shape, dtype=bool)
            keep[::stride, ::stride] = True
            keep &= ~view.excluded_mask & (depth <= self.cfg.depth_max_m)
            pts, flat = backproject(depth, view.intrinsics, mask=keep)
            xyz.append(transform_points(camera_to_base(view), pts))
            rgb.append(np.asarray(view.rgb).reshape(-1, 3)[flat] / 255.0)
        return np.concatenate(xyz), np.concatenate(rgb)

    def visible_in_views(
        self, xyz: NDArray[np.float32], views: Sequence[RGBDFrame], base_pose: Pose
    ) -> NDArray[np.bool_]:
        """Map points that some view sees: inside its image, near its measured depth."""
        keep = np.zeros(len(xyz), dtype=bool)
        margin = float(self.cfg.icp_visibility_margin_m)
        for view in views:
            idx, u, v, z = project_to_pixels(xyz, view.intrinsics, base_pose @ camera_to_base(view))
            d = np.asarray(view.depth)[v, u]
            keep[idx[(d > 0) & (np.abs(z - d) < margin)]] = True
        return keep

    def covering_keyframes(
        self, candidates: Sequence[int], views: Sequence[RGBDFrame], base_pose: Pose
    ) -> list[int]:
        """Greedy choice of ``icp_keyframes`` candidates that together see most of the views.

        Consecutive keyframes of a scan repeat one another; ranked by inliers alone, the ICP
        target can cover only part of the query. Each step takes the candidate adding the most
        query cells (16 px squares) where its coarse points land near the measured depth.
        """
        cell, coarsest = 16, int(np.argmax(self.database.voxel_sizes_m))
        margin = float(self.cfg.icp_visibility_margin_m)
        covers = []
        for kf in candidates:
            xyz = self.database.cloud([kf], coarsest).xyz
            seen: set[int] = set()
            for k, view in enumerate(views):
                _, u, v, z = project_to_pixels(
                    xyz, view.intrinsics, base_pose @ camera_to_base(view)
                )
                w = view.intrinsics.width
                d = np.asarray(view.depth)[v, u]
                near = (d > 0) & (np.abs(z - d) < margin)
                cells = (v[near] // cell) * (w // cell + 1) + u[near] // cell + k * 10**7
                seen.update(np.unique(cells).tolist())
            covers.append(seen)
        chosen: list[int] = []
        covered: set[int] = set()
        for _ in range(min(int(self.cfg.icp_keyframes), len(candidates))):
            gains = [len(c - covered) if i not in chosen else -1 for i, c in enumerate(covers)]
            best = int(np.argmax(gains))
            if gains[best] <= 0:
                break
            chosen.append(best)
            covered |= covers[best]
        return [int(candidates[i]) for i in chosen]

    def normal_spread(
        self, base_xyz: NDArray[np.float64], base_pose: Pose, keyframes: Sequence[int]
    ) -> float:
        """Smallest eigenvalue of the mean n n^T over the map normals that the query's points
        (base frame) meet within the finest voxel under ``base_pose``: 0 for one plane, 1/3
        at most; it bounds how well the point-to-plane geometry fixes each translation."""
        from scipy.spatial import cKDTree

        finest = int(np.argmin(self.database.voxel_sizes_m))
        cloud = self.database.cloud(list(keyframes), finest)
        if len(cloud.xyz) == 0:
            return 0.0
        world = transform_points(base_pose, base_xyz)
        dist, idx = cKDTree(cloud.xyz).query(
            world, distance_upper_bound=float(self.database.voxel_sizes_m[finest])
        )
        normals = np.asarray(cloud.normals, dtype=np.float64)[idx[np.isfinite(dist)]]
        if len(normals) < 3:
            return 0.0
        return float(np.linalg.eigvalsh(normals.T @ normals / len(normals))[0])

    # ---- the protocol -----------------------------------------------------------------
    def relocalise(self, views: Sequence[RGBDFrame], prior: Pose | None = None) -> RelocResult:
        t0 = time.perf_counter()
        views = list(views)
        failure = check_views(views)
        if failure is not None:
            return RelocResult(None, failure=failure)
        if len(self.database) == 0:
            return RelocResult.failed(FailureReason.EMPTY_MEMORY, "the memory holds no keyframes")
        cfg = self.cfg
        guess = base_prior(views, prior)

        feats = []
        for view in views:
            f = extract_sift(view.rgb, cfg)
            feats.append(f.subset(~_pixel_values(view.excluded_mask, f.uv)))
        t_feat = time.perf_counter()
        keyframes = self.candidates(views, feats, guess)
        matches = self.match(views, feats, keyframes)
        t_match = time.perf_counter()
        estimate = solve_base_pose(
            matches,
            float(cfg.pnp_reprojection_px),
            int(cfg.pnp_iterations),
            int(cfg.min_pnp_inliers),
            float(cfg.rigid_inlier_m),
            int(cfg.min_rigid_inliers),
        )
        t_pnp = time.perf_counter()
        timings = {"features": t_feat - t0, "match": t_match - t_feat, "pnp": t_pnp - t_match}
        n_matches = int(sum(len(m.uv) for m in matches))
        if estimate is not None:
            init, inliers = estimate.base_pose, estimate.inliers
            ranked = sorted(estimate.inlier_keyframes.items(), key=lambda kv: -kv[1])
            icp_kfs = [kf for kf, _ in ranked[: int(cfg.icp_keyframes)]]
            if cfg.icp_keyframe_choice == "coverage" and ranked:
                icp_kfs = self.covering_keyframes([kf for kf, _ in ranked], views, init)
            # a 3-D-only estimate may leave no keyframe with image inliers: use the retrieved
            icp_kfs = icp_kfs or keyframes[: int(cfg.icp_keyframes)]
        elif guess is not None:  # PnP found nothing: try the prior, ICP must then convince
            init, inliers = guess, 0
            # no inliers to rank by: the keyframes that together see most of the views under
            # the prior (the top retrieved alone may cover a fraction of them, and the fitness
            # then reads low for a right pose)
            icp_kfs = (
                self.covering_keyframes(keyframes, views, guess)
                or keyframes[: int(cfg.icp_keyframes)]
            )
        else:
            return RelocResult.failed(
                FailureReason.TOO_FEW_MATCHES,
                f"{n_matches} matches against {len(keyframes)} keyframes gave no pose with "
                f">= {cfg.min_pnp_inliers} inliers: a place the memory has not seen?",
                total=time.perf_counter() - t0,
                **timings,
            )

        src_xyz, src_rgb = self.source_points(views)

        def target(scale: int) -> KeyframeCloud:
            return self.database.cloud(icp_kfs, scale)

        def visible(xyz: NDArray[np.float32], base_pose: Pose) -> NDArray[np.bool_]:
            return self.visible_in_views(xyz, views, base_pose)

        icp = multiscale_coloured_icp(src_xyz, src_rgb, target, init, cfg, crop=visible)
        if (
            guess is not None
            and estimate is not None
            and (icp is None or icp.fitness < cfg.min_icp_fitness)
            and cfg.icp_retry_from_prior
        ):
            # ours: PnP can lock onto a look-alike place far from the odometry (bench changes:
            # 1.6-2.5 m and 140-170 deg off, fitness 0.02-0.03, with the odometry 4-9 cm off):
            # ICP from the prior as well, against the keyframes that cover the views there
            near = (
                self.covering_keyframes(keyframes, views, guess)
                or keyframes[: int(cfg.icp_keyframes)]
            )

            # odometry drifts by more than the coarsest voxel (ICP's capture range): one
            # coarser scale first, on the coarsest stored cloud (ICP voxelises it again)
            coarse = float(cfg.icp_prior_coarse_voxel_m)
            wide = replace(
                cfg,
                icp_voxel_sizes_m=[coarse, *cfg.icp_voxel_sizes_m],
                icp_iterations=[int(cfg.icp_iterations[0]), *cfg.icp_iterations],
            )

            def target_near(scale: int) -> KeyframeCloud:
                return self.database.cloud(near, max(scale - 1, 0))

            alt = multiscale_coloured_icp(src_xyz, src_rgb, target_near, guess, wide, crop=visible)
            if alt is not None and (icp is None or alt.fitness > icp.fitness):
                icp, icp_kfs, inliers = alt, near, 0
            timings["icp_prior"] = time.perf_counter() - t_pnp
        timings["icp"] = time.perf_counter() - t_pnp
        timings["total"] = time.perf_counter() - t0
        if icp is None:
            return RelocResult.failed(
                FailureReason.ICP_NOT_CONVERGED,
                "coloured ICP had too few correspondences at every scale",
                **timings,
            )
        if icp.fitness < cfg.min_icp_fitness:
            return RelocResult.failed(
                FailureReason.ICP_FITNESS_LOW,
                f"ICP fitness {icp.fitness:.3f} < {cfg.min_icp_fitness} (rmse {icp.rmse:.4f} m)",
                **timings,
            )
        if inliers == 0:
            # the pose rests on the prior and ICP alone: the matched surfaces must face enough
            # directions to pin all three translations (a lone wall or floor slides in-plane)
            spread = self.normal_spread(src_xyz, icp.base_pose, icp_kfs)
            if spread < cfg.min_normal_spread:
                return RelocResult.failed(
                    FailureReason.DEGENERATE,
                    f"no feature matches, and the surfaces ICP matched face too few directions "
                    f"(normal spread {spread:.3f} < {cfg.min_normal_spread}): the prior's "
                    "pose cannot be checked",
                    **timings,
                )
        # the feature matches must agree with the refined pose too (looser: colour and depth
        # of a Kinect are misregistered by a few pixels)
        verified = sum(
            int((e < 2.0 * cfg.pnp_reprojection_px).sum())
            for e in reprojection_errors(icp.base_pose, matches)
        )
        if verified < cfg.min_verified_inliers:
            return RelocResult.failed(
                FailureReason.INCONSISTENT,
                f"only {verified} feature matches agree with the ICP pose "
                f"(< {cfg.min_verified_inliers}); PnP {inliers} inliers, fitness {icp.fitness:.3f}",
                **timings,
            )
        ids = self.database.ids
        confidence = RelocConfidence(
            inliers,
            icp.fitness,
            icp.rmse,
            icp.scales_used,
            tuple(ids[k] for k in icp_kfs),
            verified,
        )
        cams = tuple(icp.base_pose @ camera_to_base(v) for v in views)
        return RelocResult(icp.base_pose, cams, confidence, None, timings)
