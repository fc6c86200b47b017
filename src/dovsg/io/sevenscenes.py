"""7-Scenes / 3DMatch layout: ``frame-NNNNNN.color.jpg|png``, ``.depth.png``, ``.pose.txt``."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

from dovsg.errors import DatasetError
from dovsg.io.base import (
    DatasetReader,
    check_intrinsics,
    check_sizes,
    image_size,
    intrinsics_from_k,
    read_color,
    read_depth_image,
    read_matrix,
    sorted_numbered,
    validate_pose,
)
from dovsg.types import Intrinsics, RGBDFrame

INTRINSICS_FILE = "camera-intrinsics.txt"
DEPTH_SCALE = 1000.0  # millimetres
INVALID_DEPTH = (0, 65535)  # 7-Scenes marks missing depth with 65535


class SevenScenesReader(DatasetReader):
    format_name = "7scenes"
    description = "7-Scenes / 3DMatch (frame-NNNNNN.color|depth|pose, camera-intrinsics.txt)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return any(root.glob("frame-*.depth.png"))

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        self._depths = sorted_numbered(list(self.root.glob("frame-*.depth.png")))
        if not self._depths:
            raise DatasetError(self.root, "no frame-*.depth.png files")
        self._stems = [p.name[: -len(".depth.png")] for p in self._depths]

    def __len__(self) -> int:
        return len(self._stems)

    def _color_path(self, stem: str) -> Path:
        for ext in (".color.jpg", ".color.png"):
            p = self.root / f"{stem}{ext}"
            if p.is_file():
                return p
        raise DatasetError(self.root / f"{stem}.color.jpg", "missing colour image")

    @cached_property
    def intrinsics(self) -> Intrinsics:
        path = self.root / INTRINSICS_FILE
        if not path.is_file():
            raise DatasetError(path, "intrinsics missing (expected a 3x3 matrix)")
        k = read_matrix(path, (3, 3), "intrinsics")
        w, h = image_size(self._depths[0])
        return intrinsics_from_k(path, k, w, h)

    @cached_property
    def has_poses(self) -> bool:
        return all((self.root / f"{s}.pose.txt").is_file() for s in self._stems)

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        stem = self._stems[index]
        color_path = self._color_path(stem)
        rgb = read_color(color_path)
        depth = read_depth_image(self._depths[index], DEPTH_SCALE, INVALID_DEPTH)
        check_sizes(color_path, rgb, depth)
        intr = self.intrinsics
        check_intrinsics(self.root / INTRINSICS_FILE, intr, depth.shape[1], depth.shape[0])
        pose_path = self.root / f"{stem}.pose.txt"
        pose = None
        if pose_path.is_file():
            pose = validate_pose(read_matrix(pose_path, (4, 4), "pose"), pose_path)
        return RGBDFrame(rgb, depth, intr, pose, frame_id=stem, index=index)
