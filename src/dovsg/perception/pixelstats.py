"""A model-free visual feature: colour and texture statistics of an image crop.

With no CLIP weights offline, the oracle and geometric back ends describe a crop by what its
pixels look like (never by a ground-truth id). Three blocks, each centred (its mean bin value
subtracted, so unrelated crops score a cosine near 0 rather than near 1) and unit-normalised,
then concatenated with weights so that the cosine of two features is the weighted sum of the
blocks' cosines:

- colour (weight 0.6): joint HSV histogram, 8 hue x 3 saturation x 3 value bins, square-root
  (Hellinger) scaled;
- texture (0.3): gradient-orientation histogram (8 bins over 0..pi, magnitude-weighted) and
  gradient-magnitude histogram (6 log-spaced bins) of the grey image;
- moments (0.1): mean and standard deviation of R, G, B (centred on mid-grey).

Pure black pixels are the background of a masked crop (``postprocess.crops`` blacks it out)
and are ignored, so a masked crop describes only the object. 132 dimensions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from dovsg.perception.base import Image, normalise_rows

HUE_BINS, SAT_BINS, VAL_BINS = 8, 3, 3
ORIENT_BINS, MAG_BINS = 8, 6
WEIGHTS = (0.6, 0.3, 0.1)
DIM = HUE_BINS * SAT_BINS * VAL_BINS + ORIENT_BINS + MAG_BINS + 6


def _centred_unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    c = v - v.mean()
    n = np.linalg.norm(c)
    return c / n if n > 1e-12 else np.zeros_like(c)


def _hsv(rgb: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
    """(N, 3) RGB in [0, 1] -> hue [0, 1), saturation, value."""
    mx = rgb.max(axis=1)
    mn = rgb.min(axis=1)
    delta = mx - mn
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    safe = np.where(delta > 0, delta, 1.0)
    hue = np.where(
        mx == r, ((g - b) / safe) % 6, np.where(mx == g, (b - r) / safe + 2, (r - g) / safe + 4)
    )
    hue = np.where(delta > 0, hue / 6.0, 0.0)
    sat = np.where(mx > 0, delta / np.where(mx > 0, mx, 1.0), 0.0)
    return hue, sat, mx


def describe(crop: Image) -> NDArray[np.float32]:
    """The (DIM,) unit feature of one crop (black pixels ignored)."""
    img = np.asarray(crop, dtype=np.float64) / 255.0
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] * img.shape[1] == 0:
        raise ValueError(f"a crop must be HxWx3, got {img.shape}")
    fg = img.max(axis=2) > 0
    blocks: list[NDArray[np.float64]] = []
    px = img[fg]
    if px.shape[0] == 0:
        out = np.zeros(DIM, np.float32)
        out[0] = 1.0
        return out
    hue, sat, val = _hsv(px)
    hi = np.minimum((hue * HUE_BINS).astype(int), HUE_BINS - 1)
    si = np.minimum((sat * SAT_BINS).astype(int), SAT_BINS - 1)
    vi = np.minimum((val * VAL_BINS).astype(int), VAL_BINS - 1)
    joint = np.bincount(
        (hi * SAT_BINS + si) * VAL_BINS + vi, minlength=HUE_BINS * SAT_BINS * VAL_BINS
    )
    blocks.append(_centred_unit(np.sqrt(joint / joint.sum())))

    grey = img.mean(axis=2)
    gy, gx = np.gradient(grey)
    # only gradients whose 4-neighbourhood is foreground (no edge against the black background)
    inner = fg.copy()
    inner[1:, :] &= fg[:-1, :]
    inner[:-1, :] &= fg[1:, :]
    inner[:, 1:] &= fg[:, :-1]
    inner[:, :-1] &= fg[:, 1:]
    mag = np.hypot(gx, gy)[inner]
    ang = np.mod(np.arctan2(gy, gx)[inner], np.pi)
    orient = np.bincount(
        np.minimum((ang / np.pi * ORIENT_BINS).astype(int), ORIENT_BINS - 1),
        weights=mag,
        minlength=ORIENT_BINS,
    )
    edges = np.concatenate(([0.0], np.geomspace(0.004, 0.25, MAG_BINS - 1), [np.inf]))
    mags = np.histogram(mag, bins=edges)[0].astype(np.float64)
    texture = np.concatenate([orient / max(orient.sum(), 1e-12), mags / max(mags.sum(), 1e-12)])
    blocks.append(_centred_unit(texture))

    moments = np.concatenate([px.mean(axis=0) - 0.5, px.std(axis=0)])
    n = np.linalg.norm(moments)
    blocks.append(moments / n if n > 1e-12 else moments)

    feat = np.concatenate([np.sqrt(w) * b for w, b in zip(WEIGHTS, blocks, strict=True)])
    return normalise_rows(feat)


class PixelStatsEncoder:
    """``encode_images`` half of :class:`~dovsg.perception.base.ImageTextEncoder`."""

    @property
    def dim(self) -> int:
        return DIM

    def encode_images(self, crops: list[Image]) -> NDArray[np.float32]:
        if not crops:
            return np.zeros((0, DIM), np.float32)
        return np.stack([describe(c) for c in crops])
