"""Camera poses: a hand-held walk around a room, and robot stand-off views."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.config import SimConfig
from dovsg.geometry.transforms import look_at
from dovsg.sim.spec import RoomSpec
from dovsg.types import Intrinsics


def scan_intrinsics(
    cfg: SimConfig, width: int | None = None, height: int | None = None
) -> Intrinsics:
    """D455-like intrinsics defined at 640x480, resampled to the requested size."""
    base = Intrinsics(cfg.fx, cfg.fy, 319.5, 239.5, 640, 480)
    w, h = width or cfg.width, height or cfg.height
    return base if (w, h) == (640, 480) else base.scaled(w, h)


def _smoothstep(u: float, a: float, b: float) -> float:
    x = min(1.0, max(0.0, (u - a) / (b - a)))
    return x * x * (3 - 2 * x)


def handheld_trajectory(
    room: RoomSpec, n_frames: int, cfg: SimConfig, seed: int
) -> list[NDArray[np.float64]]:
    """Two closed laps on an ellipse inside the room: the first looking out at the furniture
    along the walls, the second looking in at the middle of the room (the table group).

    The turn between the laps and back at the end is spread over many frames, and height,
    heading and tilt wobble smoothly (sums of slow sines with seeded phases), as a person's
    hands do; consecutive frames overlap so odometry can follow them, and the last frame comes
    back to the first (a loop).
    """
    if n_frames < 1:
        raise ValueError("a scan needs at least one frame")
    rng = np.random.default_rng([seed, 17])
    ax = max(0.3, room.width / 2 - cfg.camera_wall_clearance_m)
    ay = max(0.3, room.depth / 2 - cfg.camera_wall_clearance_m)
    phase = rng.uniform(0, 2 * np.pi, size=6)
    poses = []
    for i in range(n_frames):
        u = i / n_frames
        s = 4 * np.pi * u  # two laps
        eye = np.array(
            [ax * np.cos(s), ay * np.sin(s), cfg.camera_height_m + 0.06 * np.sin(3 * s + phase[0])]
        )
        eye[:2] += 0.05 * np.array([np.sin(5 * s + phase[1]), np.cos(4 * s + phase[2])])
        outward = np.arctan2(eye[1] / ay**2, eye[0] / ax**2)  # ellipse normal
        turn = np.pi * (_smoothstep(u, 0.42, 0.58) - _smoothstep(u, 0.86, 1.0))
        yaw = outward + turn + np.deg2rad(cfg.camera_yaw_sweep_deg) * np.sin(2 * s + phase[3])
        pitch = np.deg2rad(cfg.camera_pitch_deg + 6 * np.sin(3 * s + phase[4]))
        direction = np.array(
            [np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), -np.sin(pitch)]
        )
        roll = np.deg2rad(3.0) * np.sin(2 * s + phase[5])
        pose = look_at(eye, eye + direction)
        c, r = np.cos(roll), np.sin(roll)
        pose[:3, :3] = pose[:3, :3] @ np.array([[c, -r, 0], [r, c, 0], [0, 0, 1]])
        poses.append(pose)
    return poses


def standoff_base_poses(
    target_xy: NDArray[np.float64], distance: float, n: int = 8
) -> list[NDArray[np.float64]]:
    """Base poses on a circle around a target, each facing it (x forward, z up)."""
    poses = []
    for a in np.linspace(0, 2 * np.pi, n, endpoint=False):
        pos = np.asarray(target_xy, dtype=float) + distance * np.array([np.cos(a), np.sin(a)])
        heading = a + np.pi
        m = np.eye(4)
        m[:2, :2] = [[np.cos(heading), -np.sin(heading)], [np.sin(heading), np.cos(heading)]]
        m[:2, 3] = pos
        poses.append(m)
    return poses
