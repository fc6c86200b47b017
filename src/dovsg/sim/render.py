"""Rendering a world from an OpenCV camera pose: colour, metric depth, instance ids.

PyBullet's view matrix is OpenGL (x right, y up, z backwards, column-major world-to-camera);
ours are OpenCV camera-to-world poses (x right, y down, z forward). The projection matrix is
built from the pinhole intrinsics so that pixel (u, v) of the image is the OpenCV pixel
(u, v): back-projecting the rendered depth with the same intrinsics returns world points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dovsg.sim.world import SimWorld
from dovsg.types import Intrinsics

# TinyRenderer samples pixel centres at integer window coordinates with rows counted from the
# bottom; in OpenCV terms columns need no shift and rows one pixel (measured: back-projected
# floor and wall pixels land on their planes to < 0.1 mm with these, ~3 mm off without).
PIXEL_OFFSET_U = 0.0
PIXEL_OFFSET_V = 1.0
GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])


def view_matrix(camera_to_world: NDArray[Any]) -> list[float]:
    """PyBullet view matrix (column-major world-to-camera, OpenGL axes) of an OpenCV pose."""
    gl_to_world = np.asarray(camera_to_world, dtype=np.float64) @ GL_FROM_CV
    world_to_gl = np.linalg.inv(gl_to_world)
    return world_to_gl.T.reshape(-1).tolist()


def projection_matrix(intr: Intrinsics, near: float, far: float) -> list[float]:
    """OpenGL projection (column-major) whose rendered pixels match OpenCV's (u, v)."""
    w, h = intr.width, intr.height
    m = np.zeros((4, 4))
    m[0, 0] = 2 * intr.fx / w
    m[1, 1] = 2 * intr.fy / h
    m[0, 2] = 1 - 2 * (intr.cx + PIXEL_OFFSET_U) / w
    m[1, 2] = 2 * (intr.cy + PIXEL_OFFSET_V) / h - 1
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1
    return m.T.reshape(-1).tolist()


def linearise_depth(zbuffer: NDArray[Any], near: float, far: float) -> NDArray[np.float32]:
    """Depth along the optical axis (metres) from the [0, 1] z-buffer; 0 where nothing was hit."""
    z = np.asarray(zbuffer, dtype=np.float64)
    depth = far * near / (far - (far - near) * z)
    depth[z >= 1.0 - 1e-7] = 0.0
    return depth.astype(np.float32)


@dataclass
class View:
    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32]  # metres, exact (no noise)
    instances: NDArray[np.int32]  # ground-truth instance ids, 0 = none (a robot included)
    bodies: NDArray[np.int64]  # PyBullet body uid per pixel, -1 = nothing (robot/held masks)


def render(
    world: SimWorld, camera_to_world: NDArray[Any], intr: Intrinsics, near: float, far: float
) -> View:
    p = world.p
    _, _, rgba, zbuf, seg = p.getCameraImage(
        intr.width,
        intr.height,
        view_matrix(camera_to_world),
        projection_matrix(intr, near, far),
        renderer=p.ER_TINY_RENDERER,
        flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        shadow=0,
        lightDirection=[0.4, -0.3, 1.0],
        lightAmbientCoeff=0.6,
        lightDiffuseCoeff=0.45,
        lightSpecularCoeff=0.05,
        physicsClientId=world.client,
    )
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)
    depth = linearise_depth(np.asarray(zbuf).reshape(intr.height, intr.width), near, far)
    seg = np.asarray(seg, dtype=np.int64).reshape(intr.height, intr.width)
    bodies = np.where(seg >= 0, seg & 0xFFFFFF, -1)
    return View(np.ascontiguousarray(rgba[..., :3]), depth, instance_ids(world, seg), bodies)


def instance_ids(world: SimWorld, seg: NDArray[np.int64]) -> NDArray[np.int32]:
    """Map PyBullet's uid + (link + 1) << 24 segmentation to instance ids (0 = background)."""
    lut = world.instance_lut()
    valid = seg >= 0
    uid = np.where(valid, seg & 0xFFFFFF, 0)
    link_col = np.where(valid, seg >> 24, 0)  # link + 1; 0 is the base
    ok = valid & (uid < lut.shape[0]) & (link_col < lut.shape[1])
    out = np.zeros(seg.shape, dtype=np.int32)
    out[ok] = lut[uid[ok], link_col[ok]]
    return out
