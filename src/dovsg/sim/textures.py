"""Procedural textures (pure numpy): wood, tiles, plaster, fabric, speckle, printed labels.

Flat colours give SIFT nothing to hold on to; these patterns have corners and blobs at several
scales so relocalisation and odometry have features. Every texture is a function of its
:class:`~dovsg.sim.spec.TextureSpec` (kind, seed, colours), so a world rebuilds identically.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from PIL import Image as PILImage

from dovsg.sim.spec import SimError, TextureSpec

Image = NDArray[np.uint8]


def _value_noise(rng: np.random.Generator, size: int, cells: int) -> NDArray[np.float64]:
    """Smooth noise in about [0, 1]: a random grid upsampled bicubically (in C, by Pillow)."""
    grid = rng.random((cells + 1, cells + 1)).astype(np.float32)
    up = PILImage.fromarray(grid, mode="F").resize((size, size), PILImage.Resampling.BICUBIC)
    return np.clip(np.asarray(up, dtype=np.float64), 0.0, 1.0)


def _fractal(rng: np.random.Generator, size: int, octaves: int = 4) -> NDArray[np.float64]:
    out = np.zeros((size, size))
    amp, total = 1.0, 0.0
    for o in range(octaves):
        out += amp * _value_noise(rng, size, 4 * 2**o)
        total += amp
        amp *= 0.5
    return out / total


def _speckles(
    rng: np.random.Generator, size: int, density: float, radius: int
) -> NDArray[np.float64]:
    """Random discs of random tone in [-1, 1] (0 elsewhere): corners and blobs for SIFT."""
    from scipy.ndimage import grey_dilation

    seeds = np.where(rng.random((size, size)) < density, rng.uniform(0.2, 1.0, (size, size)), 0.0)
    sign = np.where(rng.random((size, size)) < 0.5, -1.0, 1.0)
    yy, xx = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    disc = xx**2 + yy**2 <= radius**2
    return np.asarray(grey_dilation(seeds, footprint=disc) * grey_dilation(sign, footprint=disc))


def _mix(colors: NDArray[np.float64], t: NDArray[np.float64]) -> NDArray[np.float64]:
    """Blend colour 0 -> colour 1 by t (H, W) in [0, 1]."""
    return colors[0] * (1 - t[..., None]) + colors[1] * t[..., None]


def _wood(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    noise = _fractal(rng, size)
    y = np.linspace(0, 1, size)[:, None]
    rings = 0.5 + 0.5 * np.sin(2 * np.pi * (y * rng.uniform(10, 18) + 3.0 * noise))
    grain = rng.random((size, 1)) * 0.15  # per-row streaks
    img = _mix(colors, np.clip(0.7 * rings + grain + 0.2 * noise, 0, 1))
    planks = int(rng.integers(3, 7))
    edges = (np.arange(size) % (size // planks)) < 2
    img[edges, :] *= 0.55
    img *= 1.0 + 0.3 * np.minimum(_speckles(rng, size, 0.0003, 3), 0.0)[..., None]  # knots
    return np.clip(img, 0, 255).astype(np.uint8)


def _tiles(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    n = int(rng.integers(6, 11))
    cell = size / n
    idx = (np.arange(size) / cell).astype(int)
    tone = rng.random((n, n))
    t = tone[idx[:, None], idx[None, :]] * 0.7 + 0.3 * _fractal(rng, size, 3)
    img = _mix(colors, t)
    img *= 1.0 + 0.45 * _speckles(rng, size, 0.004, 2)[..., None]  # terrazzo chips
    pos = np.arange(size) % cell
    grout = (pos < 2) | (pos > cell - 2)
    img[grout, :] = 0.35 * colors[0]
    img[:, grout] = 0.35 * colors[0]
    return np.clip(img, 0, 255).astype(np.uint8)


def _plaster(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    img = _mix(colors, _fractal(rng, size, 5) * 0.8)
    img *= 1.0 + 0.45 * _speckles(rng, size, 0.005, 2)[..., None]  # wallpaper motifs
    # a few framed pictures: strong corners at eye height for relocalisation
    for _ in range(int(rng.integers(3, 7))):
        w, h = rng.integers(size // 10, size // 4, size=2)
        x0 = int(rng.integers(0, size - w))
        y0 = int(rng.integers(size // 6, size - h))
        img[y0 : y0 + h, x0 : x0 + w] = rng.integers(20, 90, size=3)
        inner = rng.integers(60, 255, size=3)
        img[y0 + 3 : y0 + h - 3, x0 + 3 : x0 + w - 3] = inner
        bands = (np.arange(h - 6)[:, None] // max(2, int(rng.integers(3, 9)))) % 2 == 0
        patch = img[y0 + 3 : y0 + h - 3, x0 + 3 : x0 + w - 3]
        patch[bands[:, 0]] *= rng.uniform(0.5, 0.9)
    return np.clip(img, 0, 255).astype(np.uint8)


def _fabric(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    x = np.arange(size)
    weave = ((x[:, None] // 4 + x[None, :] // 4) % 2).astype(float)
    t = 0.25 * weave + 0.75 * _fractal(rng, size, 4)
    return np.clip(_mix(colors, t), 0, 255).astype(np.uint8)


def _speckle(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    t = _fractal(rng, size, 3) * 0.6 + 0.4 * (rng.random((size, size)) > 0.93)
    return np.clip(_mix(colors, np.clip(t, 0, 1)), 0, 255).astype(np.uint8)


def _label(rng: np.random.Generator, size: int, colors: NDArray[np.float64]) -> Image:
    """A printed package: stripes and blocks of 'text'."""
    img = np.empty((size, size, 3))
    img[:] = colors[0]
    rows = np.arange(size)
    img[(rows // (size // 8)) % 3 == 0] = colors[1]
    for _ in range(12):
        w, h = rng.integers(size // 12, size // 3), rng.integers(3, size // 12)
        x0, y0 = rng.integers(0, size - w), rng.integers(0, size - h)
        img[y0 : y0 + h, x0 : x0 + w] = rng.integers(0, 255, size=3)
    return np.clip(img, 0, 255).astype(np.uint8)


_KINDS: dict[str, Callable[[np.random.Generator, int, NDArray[np.float64]], Image]] = {
    "wood": _wood,
    "tiles": _tiles,
    "plaster": _plaster,
    "fabric": _fabric,
    "speckle": _speckle,
    "label": _label,
}
TEXTURE_KINDS = tuple(_KINDS)


def render_texture(spec: TextureSpec) -> Image:
    """The (size, size, 3) uint8 image of a texture spec."""
    if spec.kind not in _KINDS:
        raise SimError(f"unknown texture kind {spec.kind!r} (known: {', '.join(_KINDS)})")
    colors = np.asarray(spec.colors, dtype=np.float64)
    if colors.shape != (2, 3):
        raise SimError(f"texture {spec.name!r} needs two RGB colours")
    return _KINDS[spec.kind](np.random.default_rng(spec.seed), spec.size, colors)
