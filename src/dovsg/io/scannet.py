"""ScanNet exports of the SensReader: ``color/N.jpg``, ``depth/N.png`` (mm), ``pose/N.txt``,
``intrinsic/intrinsic_depth.txt``. Colour is resized to the depth resolution."""

from __future__ import annotations

import logging
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from dovsg.errors import DatasetError
from dovsg.io.base import (
    DatasetReader,
    image_size,
    intrinsics_from_k,
    read_color,
    read_depth_image,
    read_matrix,
    sorted_numbered,
    validate_pose,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame

log = logging.getLogger(__name__)
DEPTH_SCALE = 1000.0


class ScanNetReader(DatasetReader):
    format_name = "scannet"
    description = "ScanNet export (color/, depth/, pose/, intrinsic/)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (
            (root / "color").is_dir()
            and (root / "depth").is_dir()
            and ((root / "intrinsic").is_dir() or (root / "pose").is_dir())
        )

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self._depth = sorted_numbered(list((self.root / "depth").glob("*.png")))
        if not self._depth:
            raise DatasetError(self.root / "depth", "no depth images")
        self._ids = [p.stem for p in self._depth]

    def __len__(self) -> int:
        return len(self._ids)

    @cached_property
    def intrinsics(self) -> Intrinsics:
        path = self.root / "intrinsic" / "intrinsic_depth.txt"
        if not path.is_file():
            raise DatasetError(path, "intrinsics missing")
        k = read_matrix(path, (4, 4), "intrinsics")[:3, :3]
        w, h = image_size(self._depth[0])
        return intrinsics_from_k(path, k, w, h)

    @cached_property
    def has_poses(self) -> bool:
        return all((self.root / "pose" / f"{i}.txt").is_file() for i in self._ids)

    def _color_path(self, frame_id: str) -> Path:
        for ext in (".jpg", ".png"):
            p = self.root / "color" / f"{frame_id}{ext}"
            if p.is_file():
                return p
        raise DatasetError(self.root / "color" / f"{frame_id}.jpg", "missing colour image")

    def _pose(self, frame_id: str) -> Pose | None:
        path = self.root / "pose" / f"{frame_id}.txt"
        if not path.is_file():
            return None
        m = read_matrix(path, (4, 4), "pose")
        if np.all(np.isneginf(m[:3])):
            # The SensReader writes all -inf for frames its tracker lost: "pose unknown".
            log.warning("%s: tracking lost (all -inf), pose treated as unknown", path)
            return None
        return validate_pose(m, path)

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        fid = self._ids[index]
        depth = read_depth_image(self._depth[index], DEPTH_SCALE)
        rgb = read_color(self._color_path(fid))
        h, w = depth.shape
        if rgb.shape[:2] != (h, w):
            rgb = np.ascontiguousarray(cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA))
        return RGBDFrame(rgb, depth, self.intrinsics, self._pose(fid), frame_id=fid, index=index)
