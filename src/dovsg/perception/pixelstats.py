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

from typing import Any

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
    return _hsv_planes(rgb[:, 0], rgb[:, 1], rgb[:, 2])


def _hsv_planes(
    r: NDArray[np.float64], g: NDArray[np.float64], b: NDArray[np.float64]
) -> tuple[NDArray[np.float64], ...]:
    """Hue [0, 1), saturation and value of RGB planes in [0, 1] (any equal shapes).

    Elementwise maxima instead of ``max(axis=-1)``: the same values, and a reduction over a
    3-long axis is several times slower."""
    mx = np.maximum(np.maximum(r, g), b)
    mn = np.minimum(np.minimum(r, g), b)
    delta = mx - mn
    safe = np.where(delta > 0, delta, 1.0)
    hue = np.where(
        mx == r, ((g - b) / safe) % 6, np.where(mx == g, (b - r) / safe + 2, (r - g) / safe + 4)
    )
    hue = np.where(delta > 0, hue / 6.0, 0.0)
    sat = np.where(mx > 0, delta / np.where(mx > 0, mx, 1.0), 0.0)
    return hue, sat, mx


def _joint_bins(hue: NDArray[np.float64], sat: NDArray[np.float64], val: NDArray[np.float64]):
    """Each pixel's joint HSV bin index."""
    hi = np.minimum((hue * HUE_BINS).astype(int), HUE_BINS - 1)
    si = np.minimum((sat * SAT_BINS).astype(int), SAT_BINS - 1)
    vi = np.minimum((val * VAL_BINS).astype(int), VAL_BINS - 1)
    return (hi * SAT_BINS + si) * VAL_BINS + vi


# gradient-magnitude histogram edges: 0, 6 log-spaced, open to infinity
MAG_EDGES = np.concatenate(([0.0], np.geomspace(0.004, 0.25, MAG_BINS - 1), [np.inf]))


def _inner(fg: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Foreground pixels whose 4-neighbourhood (inside the crop) is foreground too."""
    inner = fg.copy()
    inner[1:, :] &= fg[:-1, :]
    inner[:-1, :] &= fg[1:, :]
    inner[:, 1:] &= fg[:, :-1]
    inner[:, :-1] &= fg[:, 1:]
    return inner


def _gradient_bins(
    gx: NDArray[np.float64], gy: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
    """Per pixel: gradient magnitude, orientation bin and magnitude bin."""
    mag = np.hypot(gx, gy)
    ang = np.mod(np.arctan2(gy, gx), np.pi)
    orient = np.minimum((ang / np.pi * ORIENT_BINS).astype(int), ORIENT_BINS - 1)
    # bin i holds MAG_EDGES[i] <= m < MAG_EDGES[i + 1], as np.histogram counts them
    return mag, orient, np.searchsorted(MAG_EDGES, mag, side="right") - 1


def _feature(
    joint: NDArray[np.intp],
    px: NDArray[np.float64],
    mag: NDArray[np.float64],
    orient_bin: NDArray[np.intp],
    mag_bin: NDArray[np.intp],
) -> NDArray[np.float32]:
    """The feature from the foreground pixels' joint HSV bins and RGB (``px``) and the inner
    pixels' gradient magnitudes and bins (all in row-major order)."""
    if px.shape[0] == 0:
        out = np.zeros(DIM, np.float32)
        out[0] = 1.0
        return out
    counts = np.bincount(joint, minlength=HUE_BINS * SAT_BINS * VAL_BINS)
    blocks = [_centred_unit(np.sqrt(counts / counts.sum()))]
    orient = np.bincount(orient_bin, weights=mag, minlength=ORIENT_BINS)
    mags = np.bincount(mag_bin, minlength=MAG_BINS).astype(np.float64)
    texture = np.concatenate([orient / max(orient.sum(), 1e-12), mags / max(mags.sum(), 1e-12)])
    blocks.append(_centred_unit(texture))
    moments = np.concatenate([px.mean(axis=0) - 0.5, px.std(axis=0)])
    n = np.linalg.norm(moments)
    blocks.append(moments / n if n > 1e-12 else moments)
    feat = np.concatenate([np.sqrt(w) * b for w, b in zip(WEIGHTS, blocks, strict=True)])
    return normalise_rows(feat)


def describe(crop: Image) -> NDArray[np.float32]:
    """The (DIM,) unit feature of one crop (black pixels ignored)."""
    img = np.asarray(crop, dtype=np.float64) / 255.0
    if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] * img.shape[1] == 0:
        raise ValueError(f"a crop must be HxWx3, got {img.shape}")
    fg = img.max(axis=2) > 0
    px = img[fg]
    if px.shape[0] == 0:
        return _feature(
            np.zeros(0, np.intp), px, np.zeros(0), np.zeros(0, np.intp), np.zeros(0, np.intp)
        )
    joint = _joint_bins(*_hsv(px))
    gy, gx = np.gradient(img.mean(axis=2))
    inner = _inner(fg)
    mag, orient, mag_bin = _gradient_bins(gx[inner], gy[inner])
    return _feature(joint, px, mag, orient, mag_bin)


class FrameStats:
    """The per-pixel quantities of one image that all its crops share, computed once.

    Every quantity of :func:`describe` is per pixel except the gradient, whose finite
    differences are one-sided at a crop's border rows and columns; :meth:`box_gradient` rebuilds
    exactly those from the image's forward differences, so a crop's feature equals
    ``describe`` of the crop bit for bit (tests/perception/test_pixelstats_regions.py).
    """

    def __init__(self, image: Image) -> None:
        img = np.asarray(image, dtype=np.float64) / 255.0
        if img.ndim != 3 or img.shape[2] != 3 or img.shape[0] * img.shape[1] == 0:
            raise ValueError(f"an image must be HxWx3, got {img.shape}")
        self.img = img
        h, w = img.shape[:2]
        r, g, b = (np.ascontiguousarray(img[:, :, c]) for c in range(3))
        self.nonblack = np.maximum(np.maximum(r, g), b) > 0
        self.joint = _joint_bins(*_hsv_planes(r, g, b))
        grey = (r + g + b) / 3.0  # img.mean(axis=2), summed in the same order
        # central differences (one-sided at the image's own edges), as np.gradient gives
        zero = np.zeros_like(grey)  # an image under 2 px across has no gradient to share
        grads = np.gradient(grey) if min(h, w) >= 2 else [zero, zero]
        self.gy: NDArray[np.float64] = np.asarray(grads[0])
        self.gx: NDArray[np.float64] = np.asarray(grads[1])
        self.dy = grey[1:, :] - grey[:-1, :]  # forward differences, for crop borders
        self.dx = grey[:, 1:] - grey[:, :-1]
        self.mag, self.orient, self.mag_bin = _gradient_bins(self.gx, self.gy)

    def box_gradient_bins(
        self, x0: int, y0: int, x1: int, y1: int
    ) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.intp]]:
        """:func:`_gradient_bins` of the crop ``[y0:y1, x0:x1]``: the image's inside, its own
        one-sided differences on the crop's border ring (the crop is at least 2x2)."""
        box = (slice(y0, y1), slice(x0, x1))
        mag, orient, mag_bin = (
            self.mag[box].copy(),
            self.orient[box].copy(),
            self.mag_bin[box].copy(),
        )
        ring = np.ones(mag.shape, bool)
        ring[1:-1, 1:-1] = False
        gx, gy = self.box_gradient(x0, y0, x1, y1)
        mag[ring], orient[ring], mag_bin[ring] = _gradient_bins(gx[ring], gy[ring])
        return mag, orient, mag_bin

    def box_gradient(
        self, x0: int, y0: int, x1: int, y1: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(gx, gy) of the crop ``[y0:y1, x0:x1]`` as np.gradient computes them on it."""
        gy = self.gy[y0:y1, x0:x1].copy()
        gy[0] = self.dy[y0, x0:x1]
        gy[-1] = self.dy[y1 - 2, x0:x1]
        gx = self.gx[y0:y1, x0:x1].copy()
        gx[:, 0] = self.dx[y0:y1, x0]
        gx[:, -1] = self.dx[y0:y1, x1 - 2]
        return gx, gy


def describe_regions(
    image: Image, masks: NDArray[np.bool_], boxes: NDArray[Any], padding: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Features of each detection's masked and plain padded crop (``postprocess.crops``),
    ``(n, DIM)`` each, equal to :func:`describe` of those crops, from one pass over the image."""
    from dovsg.perception.postprocess import crops, padded_bounds

    n = len(masks)
    masked, plain = np.zeros((n, DIM), np.float32), np.zeros((n, DIM), np.float32)
    if n == 0:
        return masked, plain
    fs = FrameStats(image)
    height, width = fs.img.shape[:2]
    for k, (mask, box) in enumerate(zip(masks, np.asarray(boxes), strict=True)):
        x0, y0, x1, y1 = padded_bounds(box, padding, height, width)
        if y1 - y0 < 2 or x1 - x0 < 2:  # np.gradient's own limits: as describe does
            m_crop, p_crop = crops(image, mask[None], np.asarray([box]), padding)
            masked[k], plain[k] = describe(m_crop[0]), describe(p_crop[0])
            continue
        box_px = fs.img[y0:y1, x0:x1]
        box_joint = fs.joint[y0:y1, x0:x1]
        mag, orient, mag_bin = fs.box_gradient_bins(x0, y0, x1, y1)
        nonblack = fs.nonblack[y0:y1, x0:x1]
        for out, fg in ((masked, nonblack & mask[y0:y1, x0:x1]), (plain, nonblack)):
            inner = _inner(fg)
            out[k] = _feature(box_joint[fg], box_px[fg], mag[inner], orient[inner], mag_bin[inner])
    return masked, plain


class PixelStatsEncoder:
    """``encode_images`` half of :class:`~dovsg.perception.base.ImageTextEncoder`."""

    @property
    def dim(self) -> int:
        return DIM

    def encode_images(self, crops: list[Image]) -> NDArray[np.float32]:
        if not crops:
            return np.zeros((0, DIM), np.float32)
        return np.stack([describe(c) for c in crops])

    def encode_regions(
        self, image: Image, masks: NDArray[np.bool_], boxes: NDArray[Any], padding: int
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """``encode_images`` of each detection's masked and plain crop, from one image pass."""
        return describe_regions(image, masks, boxes, padding)
