"""Colour-to-depth registration for sensors whose colour and depth cameras differ.

A Kinect v1 (7-Scenes) records colour and depth with two cameras: the depth camera has
f = 585 px (the intrinsics the dataset ships, and the camera its ground-truth poses belong to),
the colour camera f ~ 525 px and sits ~2.5 cm beside it. Reading both images as one aligned
frame with f = 585 misplaces colour by up to ~30 px at the image border, so keypoints get the
wrong depth and the wrong ray, and coloured ICP sees shifted colours. Measured on redkitchen
(map 0:300:5): PnP on the registered images finds 40-60 % more inliers.

:func:`register_colour_to_depth` resamples the colour image into the depth camera (a backward
warp: every depth pixel looks up its colour through its own depth), so the result is a
properly aligned frame with the depth camera's intrinsics and pose, the contract every stage
expects.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.geometry.camera import pixel_rays
from dovsg.types import Intrinsics, Pose, RGBDFrame


@dataclass(frozen=True)
class ColourCalibration:
    """The colour camera relative to the depth camera of one RGB-D sensor."""

    colour: Intrinsics
    depth_to_colour: Pose  # 4x4: point in the depth camera -> point in the colour camera


# Kinect v1 as used for 7-Scenes: colour focal 525 px (the value DSAC*/ACE use for these
# images), depth-to-colour extrinsics from the LIRIS Kinect calibration that the 7-Scenes
# set-up scripts of DSAC* and ACE apply to this dataset.
SEVEN_SCENES_KINECT = ColourCalibration(
    Intrinsics(525.0, 525.0, 320.0, 240.0, 640, 480),
    np.array(
        [
            [9.9996518012567637e-01, 2.6765126468950343e-03, -7.9041012313000904e-03, -0.025558943],
            [-2.7409311281316700e-03, 9.9996302803027592e-01, -8.1504520778013286e-03, 0.000101096],
            [7.8819942130445332e-03, 8.1718328771890631e-03, 9.9993554558014031e-01, 0.002031832],
            [0.0, 0.0, 0.0, 1.0],
        ]
    ),
)

CALIBRATIONS: dict[str, ColourCalibration | None] = {"none": None, "7scenes": SEVEN_SCENES_KINECT}


def colour_lookup(
    depth: NDArray[Any], depth_intr: Intrinsics, calib: ColourCalibration
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """Colour-image coordinates (x, y) of every depth pixel, and which ones have real depth.

    Pixels without depth are looked up at the frame's median depth, so the colour image stays
    whole for feature detection; only their colour is approximate (parallax of the baseline).
    """
    d = np.where(np.isfinite(depth) & (depth > 0), depth, 0.0).astype(np.float64)
    valid = d > 0
    fallback = float(np.median(d[valid])) if valid.any() else 1.0
    z = np.where(valid, d, fallback)
    pts = pixel_rays(depth_intr) * z[..., None]
    t = np.asarray(calib.depth_to_colour, dtype=np.float64)
    q = pts @ t[:3, :3].T + t[:3, 3]
    c = calib.colour
    zq = np.maximum(q[..., 2], 1e-6)
    x = (c.fx * q[..., 0] / zq + c.cx).astype(np.float32)
    y = (c.fy * q[..., 1] / zq + c.cy).astype(np.float32)
    return x, y, valid


def register_colour_to_depth(frame: RGBDFrame, calib: ColourCalibration) -> RGBDFrame:
    """The frame with its colour resampled into the depth camera (depth, pose unchanged).

    Depth pixels whose colour falls outside the colour image lose their depth: they have no
    colour to carry.
    """
    import cv2

    intr = frame.intrinsics
    if frame.rgb.shape[:2] != (calib.colour.height, calib.colour.width):
        raise ValueError(
            f"colour image {frame.rgb.shape[1]}x{frame.rgb.shape[0]} does not match the "
            f"calibration's {calib.colour.width}x{calib.colour.height}"
        )
    x, y, valid = colour_lookup(frame.depth, intr, calib)
    rgb = cv2.remap(
        np.ascontiguousarray(frame.rgb),
        x,
        y,
        interpolation=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    w, h = calib.colour.width, calib.colour.height
    inside = (x > -0.5) & (x < w - 0.5) & (y > -0.5) & (y < h - 0.5)  # within a pixel's area
    depth = np.where(valid & inside, frame.depth, 0).astype(np.float32)
    meta = dict(frame.meta, colour_registered=True)
    return replace(frame, rgb=np.ascontiguousarray(rgb, dtype=np.uint8), depth=depth, meta=meta)
