"""Pose estimation for scans without poses: keyframe odometry, loop closure, pose graph.

1. Every frame is registered to the current **keyframe** (not the previous frame, so errors do
   not add up frame by frame), initialised by a constant-velocity guess.
2. A frame becomes a keyframe when it moved or turned far enough or overlaps too little
   (:class:`KeyframePolicy`). The new keyframe is also registered to a few older keyframes
   (local edges) and to older keyframes close in pose (loop candidates); edges that converge,
   overlap enough and agree with the guess join the pose graph.
3. The keyframe pose graph is optimised; every frame keeps its pose relative to its keyframe.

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
from dovsg.slam.odometry import Registration, register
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
    tracking_failures: int


@dataclass
class _Keyframe:
    frame: int
    image: WorkingImage


@dataclass
class _Tracked:
    """The latest frame: its image, pose, and registration to its keyframe."""

    index: int
    image: WorkingImage
    pose: NDArray[np.float64]
    to_keyframe: NDArray[np.float64]
    information: NDArray[np.float64]
    keyframe: int


def _plausible(reg: Registration, guess: NDArray[np.float64], cfg: OdometryConfig) -> bool:
    """Converged, explains enough pixels, and lands near the motion prediction."""
    jump = float(np.linalg.norm(reg.transform[:3, 3] - guess[:3, 3]))
    return reg.ok and reg.overlap >= cfg.track_min_overlap and jump <= cfg.track_max_jump_m


def track(
    frames: Iterable[RGBDFrame],
    cfg: OdometryConfig | None = None,
    mode: str = "keyframe",
) -> Trajectory:
    """Estimate camera-to-world poses of an RGB-D sequence.

    ``mode="keyframe"`` is the full method; ``mode="frame"`` is plain frame-to-frame odometry
    (the baseline the benchmark compares against: every frame is the next one's keyframe,
    no extra edges, no optimisation).
    """
    cfg = cfg or OdometryConfig()
    if mode not in {"keyframe", "frame"}:
        raise DovsgError(f"unknown tracking mode {mode!r} (keyframe | frame)")
    policy = KeyframePolicy.from_config(cfg)
    graph = PoseGraph()
    keyframes: list[_Keyframe] = []
    tracked: list[_Tracked] = []
    failures = 0
    velocity = np.eye(4)

    def promote(t: _Tracked) -> None:
        """Make a tracked frame a keyframe: a graph node, an odometry edge, extra edges."""
        new_id = graph.add_node(t.pose)
        if new_id > 0:
            graph.add_edge(Edge(new_id, t.keyframe, t.to_keyframe, t.information, loop=False))
        keyframes.append(_Keyframe(t.index, t.image))
        t.keyframe, t.to_keyframe = new_id, np.eye(4)
        if mode == "keyframe" and new_id > 0:
            _add_constraints(graph, keyframes, new_id, cfg)

    for i, frame in enumerate(frames):
        img = prepare(frame, cfg.image_scale, cfg.depth_min_m, cfg.depth_max_m)
        if not tracked:
            tracked.append(_Tracked(i, img, np.eye(4), np.eye(4), np.eye(6), 0))
            promote(tracked[-1])
            continue
        prev = tracked[-1]
        kf_id = len(keyframes) - 1
        guess = invert(graph.poses[kf_id]) @ prev.pose @ velocity
        reg = register(img, keyframes[kf_id].image, guess, cfg)
        if not _plausible(reg, guess, cfg):
            # The keyframe no longer explains this view: the previous frame becomes the
            # keyframe and we register to it, from the motion guess, then from no motion.
            if keyframes[kf_id].frame != prev.index:
                promote(prev)
                kf_id = len(keyframes) - 1
            # From the motion guess and from no motion; keep the result that explains the
            # most pixels (low overlap is how a diverged registration shows).
            tries = [
                (register(img, keyframes[kf_id].image, g, cfg), g) for g in (velocity, np.eye(4))
            ]
            reg, guess = max(tries, key=lambda rg: rg[0].overlap if rg[0].ok else -1.0)
        if reg.ok and reg.overlap >= cfg.track_min_overlap:
            transform, info = reg.transform, reg.information
        else:
            failures += 1
            log.warning("frame %d: odometry lost; holding the previous pose", i)
            transform, info = invert(graph.poses[kf_id]) @ prev.pose, np.eye(6)
        pose = graph.poses[kf_id] @ transform
        velocity = invert(prev.pose) @ pose
        current = _Tracked(i, img, pose, transform, info, kf_id)
        tracked.append(current)
        if mode == "frame" or policy.is_new_keyframe(transform, reg.overlap):
            promote(current)
        prev.image = _drop_image(prev.image)  # keyframes hold their own reference
        if mode == "frame" and len(keyframes) > 1:
            keyframes[-2].image = _drop_image(keyframes[-2].image)

    if not tracked:
        raise DovsgError("no frames to track")
    optimise = mode == "keyframe" and bool(graph.edges)
    kf_poses = graph.optimise(cfg) if optimise else np.array(graph.poses)
    poses = np.array([kf_poses[t.keyframe] @ t.to_keyframe for t in tracked])
    return Trajectory(
        poses,
        tuple(k.frame for k in keyframes),
        np.array([t.keyframe for t in tracked], dtype=np.int64),
        graph.loop_edges,
        failures,
    )


def _drop_image(image: WorkingImage) -> WorkingImage:
    """Free the pixels of an image that will not be registered against again."""
    return WorkingImage(None, image.intrinsics, image.valid_pixels)


def _add_constraints(
    graph: PoseGraph, keyframes: list[_Keyframe], new_id: int, cfg: OdometryConfig
) -> None:
    """Local edges to the few previous keyframes, then proximity loop closures."""
    local = range(max(0, new_id - 1 - cfg.local_edges), new_id - 1)
    loops = proximity_candidates(np.array(graph.poses), new_id, cfg)
    for old in sorted(set(local) | set(loops)):
        reg = verify_edge(
            keyframes[new_id].image,
            keyframes[old].image,
            graph.poses[new_id],
            graph.poses[old],
            cfg,
        )
        if reg is not None:
            graph.add_edge(Edge(new_id, old, reg.transform, reg.information, loop=True))
