"""RGBDFrame -> Open3D RGB-D images at the odometry's working resolution (lazy Open3D)."""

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
    """``open3d.geometry.RGBDImage`` (intensity in [0, 1], depth in metres)."""
    intrinsics: Intrinsics
    valid_pixels: int


def working_intrinsics(intr: Intrinsics, scale: float) -> Intrinsics:
    if not 0 < scale <= 1:
        raise ValueError(f"odometry image_scale must be in (0, 1], got {scale}")
    if scale == 1:
        return intr
    return intr.scaled(max(1, round(intr.width * scale)), max(1, round(intr.height * scale)))


def pinhole(intr: Intrinsics) -> Any:
    import open3d as o3d

    return o3d.camera.PinholeCameraIntrinsic(
        intr.width, intr.height, intr.fx, intr.fy, intr.cx, intr.cy
    )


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

    intr = working_intrinsics(frame.intrinsics, scale)
    rgb, depth = resample(frame.rgb, filter_depth(frame.depth, depth_min, depth_max), intr)
    image = o3d.geometry.RGBDImage.create_from_color_and_depth(
        o3d.geometry.Image(np.ascontiguousarray(rgb)),
        o3d.geometry.Image(np.ascontiguousarray(depth, dtype=np.float32)),
        depth_scale=1.0,
        depth_trunc=depth_max,
        convert_rgb_to_intensity=True,
    )
    return WorkingImage(image, intr, int(np.count_nonzero(depth)))
