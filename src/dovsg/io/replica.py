"""Replica as used by NICE-SLAM / iMAP: ``results/frameNNNNNN.jpg``, ``depthNNNNNN.png``,
``traj.txt`` (one row-major 4x4 camera-to-world per line), depth scale 6553.5."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import numpy as np

from dovsg.errors import DatasetError
from dovsg.io.base import (
    DatasetReader,
    check_intrinsics,
    check_sizes,
    image_size,
    read_color,
    read_depth_image,
    sorted_numbered,
    validate_pose,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame

DEPTH_SCALE = 6553.5
# NICE-SLAM's configs/Replica/replica.yaml camera (used when no cam_params.json is present).
DEFAULT_CAMERA = {"w": 1200, "h": 680, "fx": 600.0, "fy": 600.0, "cx": 599.5, "cy": 339.5}


class ReplicaReader(DatasetReader):
    format_name = "replica"
    description = "Replica / NICE-SLAM (results/frame*.jpg, results/depth*.png, traj.txt)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (root / "results").is_dir() and any((root / "results").glob("frame*.jpg"))

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        results = self.root / "results"
        self._rgb = sorted_numbered(list(results.glob("frame*.jpg")))
        self._depth = sorted_numbered(list(results.glob("depth*.png")))
        if not self._rgb:
            raise DatasetError(results, "no frame*.jpg images")
        if len(self._depth) != len(self._rgb):
            raise DatasetError(
                results, f"{len(self._rgb)} colour images but {len(self._depth)} depth images"
            )
        self._poses = self._read_traj()

    def _read_traj(self) -> list[Pose] | None:
        path = self.root / "traj.txt"
        if not path.is_file():
            return None
        try:
            rows = np.loadtxt(path, dtype=np.float64, ndmin=2)
        except ValueError as exc:
            raise DatasetError(path, f"cannot parse trajectory ({exc})") from None
        if rows.shape[1] != 16:
            raise DatasetError(path, f"each line must hold 16 numbers, found {rows.shape[1]}")
        if len(rows) < len(self._rgb):
            raise DatasetError(path, f"{len(rows)} poses for {len(self._rgb)} frames")
        return [
            validate_pose(r.reshape(4, 4), path, f"pose on line {i + 1}")
            for i, r in enumerate(rows[: len(self._rgb)])
        ]

    def __len__(self) -> int:
        return len(self._rgb)

    @cached_property
    def intrinsics(self) -> Intrinsics:
        for path in (self.root / "cam_params.json", self.root.parent / "cam_params.json"):
            if path.is_file():
                try:
                    cam = json.loads(path.read_text(encoding="utf-8"))["camera"]
                    return Intrinsics(
                        float(cam["fx"]),
                        float(cam["fy"]),
                        float(cam["cx"]),
                        float(cam["cy"]),
                        int(cam["w"]),
                        int(cam["h"]),
                    )
                except (KeyError, TypeError, ValueError) as exc:
                    raise DatasetError(path, f"invalid camera parameters ({exc})") from None
        w, h = image_size(self._depth[0])
        if (w, h) != (DEFAULT_CAMERA["w"], DEFAULT_CAMERA["h"]):
            raise DatasetError(
                self.root,
                f"intrinsics missing: images are {w}x{h}, not the standard Replica 1200x680; "
                "add cam_params.json",
            )
        c = DEFAULT_CAMERA
        return Intrinsics(c["fx"], c["fy"], c["cx"], c["cy"], w, h)

    @property
    def has_poses(self) -> bool:
        return self._poses is not None

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        rgb = read_color(self._rgb[index])
        depth = read_depth_image(self._depth[index], DEPTH_SCALE)
        check_sizes(self._rgb[index], rgb, depth)
        intr = self.intrinsics
        check_intrinsics(self.root, intr, depth.shape[1], depth.shape[0])
        pose = None if self._poses is None else self._poses[index]
        return RGBDFrame(rgb, depth, intr, pose, frame_id=self._rgb[index].stem, index=index)
