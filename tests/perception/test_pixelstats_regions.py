"""``describe_regions`` (one pass over the image) must give exactly ``describe`` of each crop.

The reference below is the per-crop implementation as it stood before the one-pass version
(float64 HSV and np.gradient on every crop, np.histogram for the magnitudes); the new code must
match it bit for bit on simulated frames and on the crop shapes at the image's edges.
"""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.config import Config
from dovsg.perception.base import normalise_rows
from dovsg.perception.pixelstats import (
    DIM,
    MAG_BINS,
    ORIENT_BINS,
    PixelStatsEncoder,
    describe,
    describe_regions,
)
from dovsg.perception.postprocess import boxes_from_masks, crops, fuse_visual


def _reference(crop: np.ndarray) -> np.ndarray:
    img = np.asarray(crop, dtype=np.float64) / 255.0
    fg = img.max(axis=2) > 0
    px = img[fg]
    if px.shape[0] == 0:
        out = np.zeros(DIM, np.float32)
        out[0] = 1.0
        return out
    mx, mn = px.max(axis=1), px.min(axis=1)
    delta = mx - mn
    r, g, b = px[:, 0], px[:, 1], px[:, 2]
    safe = np.where(delta > 0, delta, 1.0)
    hue = np.where(
        mx == r, ((g - b) / safe) % 6, np.where(mx == g, (b - r) / safe + 2, (r - g) / safe + 4)
    )
    hue = np.where(delta > 0, hue / 6.0, 0.0)
    sat = np.where(mx > 0, delta / np.where(mx > 0, mx, 1.0), 0.0)
    hi = np.minimum((hue * 8).astype(int), 7)
    si = np.minimum((sat * 3).astype(int), 2)
    vi = np.minimum((mx * 3).astype(int), 2)
    joint = np.bincount((hi * 3 + si) * 3 + vi, minlength=72)

    def unit(v: np.ndarray) -> np.ndarray:
        c = v - v.mean()
        n = np.linalg.norm(c)
        return c / n if n > 1e-12 else np.zeros_like(c)

    blocks = [unit(np.sqrt(joint / joint.sum()))]
    gy, gx = np.gradient(img.mean(axis=2))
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
    blocks.append(
        unit(np.concatenate([orient / max(orient.sum(), 1e-12), mags / max(mags.sum(), 1e-12)]))
    )
    moments = np.concatenate([px.mean(axis=0) - 0.5, px.std(axis=0)])
    n = np.linalg.norm(moments)
    blocks.append(moments / n if n > 1e-12 else moments)
    return normalise_rows(
        np.concatenate([np.sqrt(w) * b for w, b in zip((0.6, 0.3, 0.1), blocks, strict=True)])
    )


def _assert_regions_exact(image: np.ndarray, masks: np.ndarray, padding: int) -> None:
    boxes = boxes_from_masks(masks)
    masked, plain = crops(image, masks, boxes, padding)
    got_m, got_p = describe_regions(image, masks, boxes, padding)
    want_m = np.stack([_reference(c) for c in masked])
    want_p = np.stack([_reference(c) for c in plain])
    assert got_m.dtype == np.float32 and got_m.shape == (len(masks), DIM)
    np.testing.assert_array_equal(got_m, want_m)
    np.testing.assert_array_equal(got_p, want_p)
    np.testing.assert_array_equal(np.stack([describe(c) for c in masked]), want_m)
    np.testing.assert_array_equal(np.stack([describe(c) for c in plain]), want_p)


@pytest.fixture(scope="module")
def sim_views(tmp_path_factory):
    """Two simulated kitchen frames (320x240, rendered colours and ground-truth instances)."""
    pytest.importorskip("pybullet")
    from dovsg.io import open_dataset
    from dovsg.sim.scan import scan_room

    run = scan_room(
        "kitchen", 0, tmp_path_factory.mktemp("px") / "k", Config(), frames=2, width=320
    )
    reader = open_dataset(run)
    return reader, [reader.frame(i) for i in range(len(reader))]


def test_regions_equal_per_crop_reference_on_sim_frames(sim_views) -> None:
    reader, frames = sim_views
    n_regions = 0
    for k, frame in enumerate(frames):
        inst = np.asarray(reader.gt_instance_mask(frame.index))
        ids = [i for i in np.unique(inst) if i > 0]
        masks = np.stack([inst == i for i in ids])
        for padding in (20, 0) if k == 0 else (150,):
            _assert_regions_exact(frame.rgb, masks, padding)
        n_regions += len(ids)
    assert n_regions >= 10  # the test saw real variety: walls, floor, furniture, objects


def test_oracle_features_are_the_fused_reference(sim_views) -> None:
    from dovsg.perception.oracle import OraclePerception
    from dovsg.perception.text import HashingTextEncoder

    reader, frames = sim_views
    cfg = Config()
    perceive = OraclePerception.from_reader(reader, cfg.perception, HashingTextEncoder()).frame
    pad, w = cfg.perception.crop_padding_px, cfg.perception.masked_crop_weight
    seen = 0
    for frame in frames:
        dets = perceive(frame)
        if not dets:
            continue
        masks = np.stack([d.mask for d in dets])
        boxes = np.stack([d.box for d in dets])
        masked, plain = crops(frame.rgb, masks, boxes, pad)
        want = fuse_visual(
            np.stack([_reference(c) for c in masked]), np.stack([_reference(c) for c in plain]), w
        )
        np.testing.assert_array_equal(np.stack([d.visual_feature for d in dets]), want)
        seen += len(dets)
    assert seen > 0


def test_regions_at_image_edges_thin_boxes_and_black_pixels() -> None:
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (30, 40, 3)).astype(np.uint8)
    image[5:9, 10:20] = 0  # pure black inside a region: ignored like background
    masks = np.zeros((7, 30, 40), bool)
    masks[0, 0:6, 0:5] = True  # top-left corner
    masks[1, 25:30, 33:40] = True  # bottom-right corner
    masks[2, 10:12, 15:17] = True  # 2x2
    masks[3, 4:10, 8:22] = True  # covers the black patch
    masks[4, :, :] = True  # the whole image
    masks[5, 14:16, 0:40] = True  # a full-width band two rows high
    masks[6, 5:9, 10:20] = True  # only black pixels: the empty-foreground feature
    for padding in (0, 1, 3):
        _assert_regions_exact(image, masks, padding)
    # a 1-pixel-thin crop has no gradient: both paths refuse it the same way
    thin = np.zeros((1, 30, 40), bool)
    thin[0, 3:20, 7] = True
    with pytest.raises(ValueError):
        describe(crops(image, thin, boxes_from_masks(thin), 0)[0][0])
    with pytest.raises(ValueError):
        describe_regions(image, thin, boxes_from_masks(thin), 0)
    empty_m, empty_p = PixelStatsEncoder().encode_regions(
        image, np.zeros((0, 30, 40), bool), np.zeros((0, 4)), 0
    )
    assert empty_m.shape == empty_p.shape == (0, DIM)
