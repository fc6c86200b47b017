"""Pose estimation for scans without poses: keyframe odometry, loop closure, pose graph.

1. Every frame is first registered to the **previous frame** from no motion, retried from
   the constant-velocity prediction when that fails the fitness/RMSE check. Small steps
   converge reliably; this chain is the motion prior.
2. The frame is then registered to the current **keyframe**, starting from the chain (so
   errors do not add up frame by frame). The result is kept when it passes the same check
   and stays within ``track_max_jump_*`` of the chain; otherwise the chain is kept and the
   frame becomes a keyframe (the keyframe no longer explains it).
3. A frame becomes a keyframe when it moved or turned far enough or overlaps too little
   (:class:`KeyframePolicy`). The new keyframe is also registered to a few previous
   keyframes (local edges), to older keyframes close in pose, and to older keyframes that
   look alike (ORB place recognition with a 3-D RANSAC start); edges that converge, overlap
   enough and agree with their start join the pose graph.
4. The keyframe pose graph is optimised; every frame keeps its pose relative to its keyframe.

Depth gives metric scale. The world frame is the first camera; floor alignment comes after.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.config import OdometryConfig
from dovsg.errors import DovsgError
from dovsg.geometry.transforms import invert
from dovsg.slam.keyframes import KeyframePolicy
from dovsg.slam.loop_closure import proximity_candidates, verify_edge
from dovsg.slam.odometry import Registration, disagreement, information, register, rigid
from dovsg.slam.place_recognition import PlaceDatabase, describe
from dovsg.slam.pose_graph import Edge, PoseGraph
from dovsg.slam.rgbd import WorkingImage, prepare
from dovsg.types import RGBDFrame

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Trajectory:
    poses: NDArray[np.float64]
    """(N, 4, 4) camera-to-world, world = first camera (before floor alignment)."""
    keyframes: tuple[int, ...]
    """Frame positions (0..N-1) that became keyframes."""
    keyframe_of: NDArray[np.int64]
    """(N,) keyframe number each frame was tracked against."""
    loop_edges: int
    """Verified non-odometry edges (local + proximity + appearance)."""
    tracking_failures: int
    """Frames whose frame-to-frame registration failed every try (pose held)."""
    keyframe_rejections: int = 0
    """Frames whose keyframe registration was rejected (the chain was kept)."""
    place_edges: int = 0
    """Loop edges found by appearance."""


@dataclass
class _Keyframe:
    frame: int
    image: WorkingImage


def _frame_to_frame(
    img: WorkingImage, prev: WorkingImage, velocity: NDArray[np.float64], cfg: OdometryConfig
) -> Registration | None:
    """The step from the previous frame: from no motion, else from constant velocity."""
    first = register(img, prev, np.eye(4), cfg)
    if first.passes(cfg):
        return first
    second = register(img, prev, velocity, cfg)
    passing = [r for r in (first, second) if r.passes(cfg)]
    return max(passing, key=lambda r: r.overlap) if passing else None


def track(frames: Iterable[RGBDFrame], cfg: OdometryConfig | None = None) -> Trajectory:
    """Estimate camera-to-world poses of an RGB-D sequence (see the module docstring)."""
    cfg = cfg or OdometryConfig()
    policy = KeyframePolicy.from_config(cfg)
    graph = PoseGraph()
    places = PlaceDatabase(cfg)
    keyframes: list[_Keyframe] = []
    poses: list[NDArray[np.float64]] = []
    to_keyframe: list[NDArray[np.float64]] = []
    keyframe_of: list[int] = []
    failures = rejections = 0
    velocity = np.eye(4)
    prev_img: WorkingImage | None = None
    counters = {"loop": 0, "place": 0}

    for i, frame in enumerate(frames):
        img = prepare(frame, cfg.image_scale, cfg.depth_min_m, cfg.depth_max_m)
        small = (
            img
            if cfg.chain_scale == cfg.image_scale
            else prepare(frame, cfg.chain_scale, cfg.depth_min_m, cfg.depth_max_m)
        )
        if prev_img is None:
            graph.add_node(np.eye(4))
            keyframes.append(_Keyframe(i, img))
            if cfg.place_recognition:
                places.add(describe(frame, cfg))
            poses.append(np.eye(4))
            to_keyframe.append(np.eye(4))
            keyframe_of.append(0)
            prev_img = small
            continue
        kf_id = len(keyframes) - 1
        step = _frame_to_frame(small, prev_img, velocity, cfg)
        if step is None:
            failures += 1
            log.warning("frame %d: odometry lost; holding the previous pose", i)
            motion = np.eye(4)
        else:
            motion = step.transform
        chain = rigid(to_keyframe[-1] @ motion)
        reg = register(img, keyframes[kf_id].image, chain, cfg)
        jump_m, jump_deg = disagreement(reg.transform, chain)
        accepted = (
            reg.passes(cfg)
            and jump_m <= cfg.track_max_jump_m
            and jump_deg <= cfg.track_max_jump_deg
        )
        if not accepted:
            rejections += 1
        relative = reg.transform if accepted else chain
        pose = rigid(graph.poses[kf_id] @ relative)
        velocity = rigid(invert(poses[-1]) @ pose)
        poses.append(pose)
        to_keyframe.append(relative)
        keyframe_of.append(kf_id)
        prev_img = small
        if not accepted or policy.is_new_keyframe(relative, reg.overlap if accepted else 0.0):
            new_id = graph.add_node(pose)
            info = information(img, keyframes[kf_id].image, relative, cfg)
            graph.add_edge(Edge(new_id, kf_id, relative, info, loop=False))
            keyframes.append(_Keyframe(i, img))
            if cfg.place_recognition:
                places.add(describe(frame, cfg))
            to_keyframe[-1], keyframe_of[-1] = np.eye(4), new_id
            _add_constraints(graph, keyframes, places, new_id, cfg, counters)

    if not poses:
        raise DovsgError("no frames to track")
    kf_poses = graph.optimise(cfg) if graph.edges else np.array(graph.poses)
    out = np.array([rigid(kf_poses[k] @ t) for k, t in zip(keyframe_of, to_keyframe, strict=True)])
    return Trajectory(
        out,
        tuple(k.frame for k in keyframes),
        np.array(keyframe_of, dtype=np.int64),
        counters["loop"],
        failures,
        rejections,
        counters["place"],
    )


def _add_constraints(
    graph: PoseGraph,
    keyframes: list[_Keyframe],
    places: PlaceDatabase,
    new_id: int,
    cfg: OdometryConfig,
    counters: dict[str, int],
) -> None:
    """Local edges to the few previous keyframes, proximity and appearance loop closures."""
    poses = np.array(graph.poses)
    starts: dict[int, tuple[NDArray[np.float64], bool]] = {}
    for old in range(max(0, new_id - 1 - cfg.local_edges), new_id - 1):
        starts[old] = (invert(poses[old]) @ poses[new_id], False)
    for old in proximity_candidates(poses, new_id, cfg):
        starts.setdefault(old, (invert(poses[old]) @ poses[new_id], False))
    if cfg.place_recognition:
        for match in places.candidates(new_id):
            if match.keyframe not in starts:
                starts[match.keyframe] = (match.transform, True)
    for old, (start, by_place) in sorted(starts.items()):
        source, target = keyframes[new_id].image, keyframes[old].image
        reg = verify_edge(source, target, start, cfg)
        if reg is None:
            continue
        info = information(source, target, reg.transform, cfg)
        graph.add_edge(Edge(new_id, old, reg.transform, info, loop=True))
        counters["loop"] += 1
        counters["place"] += by_place
