"""RGBDFrame -> Open3D (tensor) RGB-D images at the odometry's working resolution (lazy Open3D)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.filters import filter_depth
from dovsg.types import Intrinsics, RGBDFrame


@dataclass(frozen=True)
class WorkingImage:
    """One frame prepared for Open3D odometry."""

    image: Any
    """``open3d.t.geometry.RGBDImage`` (colour float32 in [0, 1], depth float32 metres);
    None once the pixels were dropped."""
    intrinsics: Intrinsics
    valid_pixels: int

    @property
    def camera_matrix(self) -> Any:
        """(3, 3) float64 ``open3d.core.Tensor`` of the working intrinsics."""
        import open3d.core as o3c

        i = self.intrinsics
        k = np.array([[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]])
        return o3c.Tensor(k, o3c.float64)


def working_intrinsics(intr: Intrinsics, scale: float) -> Intrinsics:
    if not 0 < scale <= 1:
        raise ValueError(f"odometry image_scale must be in (0, 1], got {scale}")
    if scale == 1:
        return intr
    return intr.scaled(max(1, round(intr.width * scale)), max(1, round(intr.height * scale)))


def resample(
    rgb: NDArray[np.uint8], depth: NDArray[np.float32], intr: Intrinsics
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Colour by area averaging, depth by nearest neighbour (averaging would blend edges)."""
    import cv2

    h, w = depth.shape
    if (w, h) == (intr.width, intr.height):
        return rgb, depth
    size = (intr.width, intr.height)
    small_rgb = np.asarray(cv2.resize(rgb, size, interpolation=cv2.INTER_AREA), dtype=np.uint8)
    small_depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
    return small_rgb, np.asarray(small_depth, dtype=np.float32)


def prepare(frame: RGBDFrame, scale: float, depth_min: float, depth_max: float) -> WorkingImage:
    import open3d as o3d
    import open3d.core as o3c

    intr = working_intrinsics(frame.intrinsics, scale)
    rgb, depth = resample(frame.rgb, filter_depth(frame.depth, depth_min, depth_max), intr)
    colour = np.ascontiguousarray(rgb, dtype=np.float32) / np.float32(255.0)
    image = o3d.t.geometry.RGBDImage(
        o3d.t.geometry.Image(o3c.Tensor(colour)),
        o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth[..., None], np.float32))),
    )
    return WorkingImage(image, intr, int(np.count_nonzero(depth)))


def drop_pixels(image: WorkingImage) -> WorkingImage:
    """The same frame without its pixels (for frames that are never registered against)."""
    return WorkingImage(None, image.intrinsics, image.valid_pixels)
