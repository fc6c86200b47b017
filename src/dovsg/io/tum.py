"""TUM RGB-D: ``rgb.txt``, ``depth.txt``, ``groundtruth.txt``; depth factor 5000."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from dovsg.errors import DatasetError
from dovsg.io.base import (
    DatasetReader,
    check_intrinsics,
    check_sizes,
    image_size,
    read_color,
    read_depth_image,
    read_matrix,
    validate_pose,
)
from dovsg.types import Intrinsics, Pose, RGBDFrame

DEPTH_SCALE = 5000.0
MAX_DT_S = 0.02  # TUM's associate.py default
INTRINSICS_FILES = ("camera-intrinsics.txt", "intrinsics.txt")
# The published calibrations of the three Freiburg Kinects (TUM RGB-D "file formats" page).
FREIBURG = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}


def _read_list(path: Path, min_cols: int) -> list[list[str]]:
    if not path.is_file():
        raise DatasetError(path, "missing file")
    rows = []
    for n, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        cols = line.replace(",", " ").split()
        if len(cols) < min_cols:
            raise DatasetError(path, f"line {n} has {len(cols)} columns, expected {min_cols}")
        try:
            float(cols[0])
        except ValueError:
            raise DatasetError(path, f"line {n}: timestamp {cols[0]!r} is not a number") from None
        rows.append(cols)
    return rows


def _nearest(query: NDArray[np.float64], ref: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
    """Index into sorted ``ref`` of each query's nearest timestamp, and the gap."""
    pos = np.clip(np.searchsorted(ref, query), 1, max(len(ref) - 1, 1))
    left = ref[pos - 1]
    right = ref[np.minimum(pos, len(ref) - 1)]
    use_left = np.abs(query - left) <= np.abs(query - right)
    idx = np.where(use_left, pos - 1, np.minimum(pos, len(ref) - 1))
    return idx, np.abs(ref[idx] - query)


class TumReader(DatasetReader):
    format_name = "tum"
    description = "TUM RGB-D (rgb.txt, depth.txt, groundtruth.txt; depth / 5000)"

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (root / "rgb.txt").is_file() and (root / "depth.txt").is_file()

    def __init__(self, root: str | Path) -> None:
        super().__init__(root)
        rgb_rows = _read_list(self.root / "rgb.txt", 2)
        depth_rows = _read_list(self.root / "depth.txt", 2)
        if not rgb_rows or not depth_rows:
            raise DatasetError(self.root, "rgb.txt or depth.txt lists no frames")
        rgb_t = np.array([float(r[0]) for r in rgb_rows])
        depth_t = np.array([float(r[0]) for r in depth_rows])
        order = np.argsort(depth_t)
        depth_t, depth_rows = depth_t[order], [depth_rows[i] for i in order]
        idx, gap = _nearest(rgb_t, depth_t)
        keep = np.flatnonzero(gap <= MAX_DT_S)
        if keep.size == 0:
            raise DatasetError(self.root / "depth.txt", "no depth image within 20 ms of a colour")
        self._times = rgb_t[keep]
        self._rgb = [self.root / rgb_rows[i][1] for i in keep]
        self._depth = [self.root / depth_rows[idx[i]][1] for i in keep]
        self._poses = self._associate_poses()

    def _associate_poses(self) -> list[Pose | None] | None:
        path = self.root / "groundtruth.txt"
        if not path.is_file():
            return None
        rows = _read_list(path, 8)
        if not rows:
            return None
        data = np.array([[float(v) for v in r[:8]] for r in rows])
        data = data[np.argsort(data[:, 0])]
        idx, gap = _nearest(self._times, data[:, 0])
        poses: list[Pose | None] = []
        for i, g in zip(idx, gap, strict=True):
            if g > MAX_DT_S:
                poses.append(None)
                continue
            t, q = data[i, 1:4], data[i, 4:8]  # tx ty tz qx qy qz qw
            if not np.all(np.isfinite(data[i])) or np.linalg.norm(q) < 1e-9:
                raise DatasetError(path, f"pose at t={data[i, 0]:.4f} is not finite or zero")
            m = np.eye(4)
            m[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
            m[:3, 3] = t
            poses.append(validate_pose(m, path))
        return poses

    def __len__(self) -> int:
        return len(self._rgb)

    @cached_property
    def intrinsics(self) -> Intrinsics:
        w, h = image_size(self._depth[0])
        for name in INTRINSICS_FILES:
            path = self.root / name
            if path.is_file():
                k = read_matrix(path, (3, 3), "intrinsics")
                return Intrinsics.from_matrix(k, w, h)
        lowered = str(self.root.resolve()).lower()
        for key, (fx, fy, cx, cy) in FREIBURG.items():
            if key in lowered:
                return Intrinsics(fx, fy, cx, cy, w, h)
        raise DatasetError(
            self.root,
            "intrinsics missing: add camera-intrinsics.txt (3x3 K) or keep the "
            "'freiburgN' sequence name in the folder name",
        )

    @property
    def has_poses(self) -> bool:
        return self._poses is not None and all(p is not None for p in self._poses)

    def frame(self, index: int) -> RGBDFrame:
        self._check_index(index)
        rgb = read_color(self._rgb[index])
        depth = read_depth_image(self._depth[index], DEPTH_SCALE)
        check_sizes(self._rgb[index], rgb, depth)
        intr = self.intrinsics
        check_intrinsics(self.root, intr, depth.shape[1], depth.shape[0])
        pose = None if self._poses is None else self._poses[index]
        return RGBDFrame(
            rgb,
            depth,
            intr,
            pose,
            frame_id=self._rgb[index].stem,
            index=index,
            timestamp=float(self._times[index]),
        )
