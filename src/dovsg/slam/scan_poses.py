"""Poses for a whole scan: track, floor-align, and write a native scan folder with them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.config import Config
from dovsg.geometry.camera import frame_points
from dovsg.geometry.floor import FloorAlignment, align_poses, find_floor
from dovsg.io.base import DatasetReader, FrameSelection
from dovsg.io.native import NativeScanWriter
from dovsg.slam.tracker import Trajectory, track


@dataclass(frozen=True)
class ScanPoses:
    indices: tuple[int, ...]
    """Dataset frame indices the poses belong to."""
    poses: NDArray[np.float64]
    """(N, 4, 4) camera-to-world in the floor-aligned world (floor z = 0, +z up)."""
    trajectory: Trajectory
    floor: FloorAlignment | None
    """None when the caller supplied the transform."""
    floor_transform: NDArray[np.float64]


def scan_points(
    reader: DatasetReader,
    indices: list[int],
    poses: NDArray[Any],
    cfg: Config,
) -> NDArray[np.float64]:
    """World points of every ``floor_frame_stride``-th frame (pixel-strided) for the floor."""
    o = cfg.odometry
    chunks = []
    for k in range(0, len(indices), max(1, o.floor_frame_stride)):
        f = reader.frame(indices[k])
        pts, _ = frame_points(
            f.depth, f.intrinsics, poses[k], o.depth_min_m, o.depth_max_m, o.floor_pixel_stride
        )
        chunks.append(pts)
    return np.vstack(chunks) if chunks else np.zeros((0, 3))


def estimate_scan_poses(
    reader: DatasetReader,
    cfg: Config,
    selection: FrameSelection | str | None = None,
    floor_transform: NDArray[Any] | None = None,
) -> ScanPoses:
    """Track the selected frames, then align the floor (or apply ``floor_transform``)."""
    sel = selection if isinstance(selection, FrameSelection) else FrameSelection.parse(selection)
    indices = list(sel.indices(len(reader)))
    traj = track((reader.frame(i) for i in indices), cfg.odometry)
    floor: FloorAlignment | None = None
    if floor_transform is None:
        kf_frames = list(traj.keyframes)
        pts = scan_points(reader, [indices[k] for k in kf_frames], traj.poses[kf_frames], cfg)
        floor = find_floor(pts, traj.poses[kf_frames], cfg.floor)
        transform = floor.transform
    else:
        transform = np.asarray(floor_transform, dtype=np.float64)
    return ScanPoses(tuple(indices), align_poses(traj.poses, transform), traj, floor, transform)


def write_posed_scan(reader: DatasetReader, result: ScanPoses, out: str | Path) -> Path:
    """Copy the frames into a native scan folder with the estimated poses."""
    meta: dict[str, Any] = {
        "source": str(reader.root),
        "poses": "estimated by dovsg.slam (keyframe RGB-D odometry + pose graph), floor-aligned",
        "floor_transform": result.floor_transform.tolist(),
        "keyframes": [result.indices[k] for k in result.trajectory.keyframes],
    }
    with NativeScanWriter(Path(out), meta=meta) as writer:
        for i, pose in zip(result.indices, result.poses, strict=True):
            writer.add(dataclasses.replace(reader.frame(i), pose=pose))
    return Path(out) / "scan.json"
