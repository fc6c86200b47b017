"""A depth noise model of an active-stereo camera (RealSense D4xx-like), pure numpy.

Stereo depth z = f b / d: disparity noise of sigma_d pixels gives depth noise growing with z^2,
disparity is quantised to sub-pixel steps, pixels at depth discontinuities often have no depth
(the matcher fails where the two views see different surfaces), and a few pixels drop at random.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.config import SimConfig


def depth_edges(depth: NDArray[np.float32], jump_m: float) -> NDArray[np.bool_]:
    """Pixels next to a depth jump larger than ``jump_m`` (4-neighbourhood)."""
    d = depth.astype(np.float64)
    edge = np.zeros(d.shape, dtype=bool)
    dx = np.abs(np.diff(d, axis=1)) > jump_m
    dy = np.abs(np.diff(d, axis=0)) > jump_m
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    return edge


def noisy_depth(
    depth: NDArray[np.float32], fx: float, cfg: SimConfig, rng: np.random.Generator
) -> NDArray[np.float32]:
    """Apply the noise model to exact depth (metres, 0 = none); returns a new array."""
    valid = depth > 0
    fb = fx * cfg.depth_baseline_m
    disparity = np.where(valid, fb / np.where(valid, depth, 1.0), 0.0)
    disparity = disparity + rng.normal(0.0, cfg.depth_subpixel, depth.shape)
    step = cfg.depth_disparity_step
    disparity = np.round(disparity / step) * step
    ok = valid & (disparity > step)
    out = np.where(ok, fb / np.where(ok, disparity, 1.0), 0.0)
    drop = depth_edges(depth, cfg.depth_edge_jump_m) & (
        rng.random(depth.shape) < cfg.depth_edge_dropout
    )
    drop |= rng.random(depth.shape) < cfg.depth_random_dropout
    out[drop | (out > cfg.depth_max_m)] = 0.0
    return out.astype(np.float32)
