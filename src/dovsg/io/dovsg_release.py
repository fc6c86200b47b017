"""The DovSG authors' scan folder: ``rgb/NNNNNN.jpg``, ``depth/NNNNNN.npy`` (uint16 mm),
``poses/`` or ``poses_droidslam/NNNNNN.txt``, ``metadata.json`` (w, h, K) or ``calib.txt``."""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from dovsg.errors import DatasetError
from dovsg.io.base import (
    DatasetReader,
    check_intrinsics,
    check_sizes,
    depth_units_to_metres,
    image_size,
    read_color,
    read_matrix,
    sorted_numbered,
    validate_pose,
)
from dovsg.types import Intrinsics, RGBDFrame

POSE_DIRS = ("poses", "poses_droidslam")


class DovsgReleaseReader(DatasetReader):
    format_name = "dovsg-release"
    description = "DovSG release scan (rgb/*.jpg, depth/*.npy, poses[_droidslam]/, metadata.json)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (root / "rgb").is_dir() and any((root / "depth").glob("*.npy"))

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self._depth = sorted_numbered(list((self.root / "depth").glob("*.npy")))
        if not self._depth:
            raise DatasetError(self.root / "depth", "no .npy depth maps")
        self._ids = [p.stem for p in self._depth]
        self._pose_dir = next((self.root / d for d in POSE_DIRS if (self.root / d).is_dir()), None)
        self._depth_scale = float(self._metadata.get("depth_scale", 1000.0))

    @cached_property
    def _metadata(self) -> dict[str, Any]:
        path = self.root / "metadata.json"
        if not path.is_file():
            return {}
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise DatasetError(path, f"invalid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise DatasetError(path, "must be a JSON object")
        return data

    def __len__(self) -> int:
        return len(self._ids)

    @cached_property
    def intrinsics(self) -> Intrinsics:
        meta_path = self.root / "metadata.json"
        meta = self._metadata
        if "K" in meta:
            try:
                k = np.asarray(meta["K"], dtype=np.float64).reshape(3, 3)
                w = int(meta.get("w") or image_size(self._color_path(self._ids[0]))[0])
                h = int(meta.get("h") or image_size(self._color_path(self._ids[0]))[1])
                return Intrinsics.from_matrix(k, w, h)
            except (ValueError, TypeError) as exc:
                raise DatasetError(meta_path, f"invalid K ({exc})") from None
        calib = self.root / "calib.txt"
        if calib.is_file():
            vals = read_matrix(calib, (1, 4), "calibration fx fy cx cy").reshape(-1)
            w, h = image_size(self._color_path(self._ids[0]))
            fx, fy, cx, cy = (float(v) for v in vals)
            return Intrinsics(fx, fy, cx, cy, w, h)
        raise DatasetError(self.root, "intrinsics missing: need metadata.json with K or calib.txt")

    @property
    def has_poses(self) -> bool:
        return self._pose_dir is not None and all(
            (self._pose_dir / f"{i}.txt").is_file() for i in self._ids
        )

    def _color_path(self, frame_id: str) -> Path:
        for ext in (".jpg", ".png"):
            p = self.root / "rgb" / f"{frame_id}{ext}"
            if p.is_file():
                return p
        raise DatasetError(self.root / "rgb" / f"{frame_id}.jpg", "missing colour image")

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        fid = self._ids[index]
        color_path = self._color_path(fid)
        rgb = read_color(color_path)
        try:
            raw = np.load(self._depth[index], allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            raise DatasetError(self._depth[index], f"cannot load depth array ({exc})") from None
        if raw.ndim != 2:
            raise DatasetError(self._depth[index], f"depth must be 2-D, got shape {raw.shape}")
        if np.issubdtype(raw.dtype, np.floating) and not np.all(np.isfinite(raw)):
            raw = np.where(np.isfinite(raw), raw, 0)
        depth = depth_units_to_metres(raw, self._depth_scale)
        check_sizes(color_path, rgb, depth)
        intr = self.intrinsics
        check_intrinsics(self.root / "metadata.json", intr, depth.shape[1], depth.shape[0])
        pose = None
        if self._pose_dir is not None:
            pp = self._pose_dir / f"{fid}.txt"
            if pp.is_file():
                pose = validate_pose(read_matrix(pp, (4, 4), "pose"), pp)
        return RGBDFrame(rgb, depth, intr, pose, frame_id=fid, index=index)
