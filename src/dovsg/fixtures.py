"""A tiny synthetic RGB-D scan, ray-cast analytically with numpy (no simulator, no downloads).

It backs the demo before the simulator exists and gives the tests a scene whose geometry is
known exactly: a box room with the floor at z = 0, a table and a box on the floor, textured
surfaces, and a camera orbiting the room centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.transforms import look_at
from dovsg.types import Intrinsics, RGBDFrame


@dataclass(frozen=True)
class Box:
    name: str
    instance: int
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    colour: tuple[int, int, int]


ROOM = Box("room", 1, (0.0, 0.0, 0.0), (4.0, 3.0, 2.5), (190, 180, 160))
SOLIDS = (
    Box("table", 3, (1.4, 1.0, 0.0), (2.6, 2.0, 0.75), (140, 90, 50)),
    Box("box", 4, (1.8, 1.3, 0.75), (2.1, 1.6, 0.95), (40, 120, 200)),
    Box("cabinet", 5, (0.1, 0.2, 0.0), (0.6, 1.0, 0.9), (170, 30, 30)),
)
FLOOR_INSTANCE, WALL_INSTANCE = 1, 2
LABELS = {1: "floor", 2: "wall", 3: "table", 4: "box", 5: "cabinet"}


def _slabs(
    o: NDArray[np.float64], d: NDArray[np.float64], lo: NDArray[np.float64], hi: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t0 = (lo - o) * inv
        t1 = (hi - o) * inv
    t_near = np.nanmax(np.minimum(t0, t1), axis=-1)
    t_far = np.nanmin(np.maximum(t0, t1), axis=-1)
    return t_near, t_far


def _texture(points: NDArray[np.float64], seed: int) -> NDArray[np.float64]:
    """Deterministic value noise + checker in [0.6, 1.2], so images have features."""
    cells = np.floor(points / 0.05).astype(np.int64)
    h = (cells[:, 0] * 73856093) ^ (cells[:, 1] * 19349663) ^ (cells[:, 2] * 83492791) ^ seed
    noise = (h % 1000) / 1000.0
    checker = (np.floor(points / 0.25).astype(np.int64).sum(axis=1) % 2).astype(np.float64)
    return 0.6 + 0.35 * noise + 0.25 * checker


def render(
    pose: NDArray[np.float64], intr: Intrinsics, seed: int = 0
) -> tuple[NDArray[np.uint8], NDArray[np.float32], NDArray[np.int32]]:
    """Ray-cast the fixture scene: (rgb, depth in metres, instance ids)."""
    u, v = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    rays_cam = np.stack(
        [(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, dtype=float)], -1
    ).reshape(-1, 3)
    d = rays_cam @ pose[:3, :3].T
    o = np.broadcast_to(pose[:3, 3], d.shape)
    # inside the room: the exit distance of the room box is the wall/floor/ceiling hit
    _, t_best = _slabs(o, d, np.array(ROOM.lo), np.array(ROOM.hi))
    p = o + d * t_best[:, None]
    inst = np.where(p[:, 2] < 1e-6 + ROOM.lo[2], FLOOR_INSTANCE, WALL_INSTANCE)
    colour = np.where(
        (inst == FLOOR_INSTANCE)[:, None], np.array([120, 110, 100]), np.array(ROOM.colour)
    ).astype(np.float64)
    for box in SOLIDS:
        t_near, t_far = _slabs(o, d, np.array(box.lo), np.array(box.hi))
        hit = (t_near <= t_far) & (t_near > 1e-6) & (t_near < t_best)
        t_best = np.where(hit, t_near, t_best)
        inst = np.where(hit, box.instance, inst)
        colour[hit] = box.colour
    points = o + d * t_best[:, None]
    rgb = np.clip(colour * _texture(points, seed)[:, None], 0, 255).astype(np.uint8)
    depth = (t_best * rays_cam[:, 2]).astype(np.float32)  # z in the camera frame
    shape = (intr.height, intr.width)
    return rgb.reshape(*shape, 3), depth.reshape(shape), inst.reshape(shape).astype(np.int32)


def default_intrinsics(width: int = 160, height: int = 120) -> Intrinsics:
    f = 0.9 * width  # ~58 degrees horizontal field of view
    return Intrinsics(f, f, (width - 1) / 2, (height - 1) / 2, width, height)


def orbit_poses(n_frames: int, radius: float = 1.3, height: float = 1.4) -> list[NDArray]:
    centre = np.array([2.0, 1.5, 0.5])
    poses = []
    for k in range(n_frames):
        a = 2 * np.pi * k / n_frames
        eye = centre + np.array([radius * np.cos(a), radius * np.sin(a), height - centre[2]])
        poses.append(look_at(eye, centre))
    return poses


def synthetic_scan(
    n_frames: int = 12, width: int = 160, height: int = 120, seed: int = 0
) -> tuple[list[RGBDFrame], list[NDArray[np.int32]]]:
    """Frames (with ground-truth poses) and their instance masks."""
    intr = default_intrinsics(width, height)
    frames, masks = [], []
    for k, pose in enumerate(orbit_poses(n_frames)):
        rgb, depth, inst = render(pose, intr, seed)
        frames.append(
            RGBDFrame(rgb, depth, intr, pose, frame_id=f"{k:06d}", index=k, timestamp=k / 30.0)
        )
        masks.append(inst)
    return frames, masks
