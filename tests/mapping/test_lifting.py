from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from dovsg.config import MappingConfig
from dovsg.fixtures import SOLIDS
from dovsg.geometry.voxels import VoxelSet
from dovsg.mapping.lifting import (
    GRID_MAX_RADIUS,
    adaptive_eps,
    denoise_voxels,
    grid_pairs,
    largest_dbscan_cluster,
    mask_voxels,
    pixel_stride,
    stencil,
)


def _blob(rng: np.random.Generator, centre: tuple[float, ...], n: int, sd: float) -> np.ndarray:
    return rng.normal(centre, sd, size=(n, 3))


def test_largest_cluster_is_the_big_blob() -> None:
    rng = np.random.default_rng(0)
    big = _blob(rng, (0, 0, 0), 300, 0.02)
    small = _blob(rng, (1, 0, 0), 60, 0.02)
    noise = rng.uniform(-3, 3, size=(5, 3)) + np.array([0, 5, 0])
    pts = np.concatenate([big, small, noise])
    keep = largest_dbscan_cluster(pts, eps=0.03, min_samples=10)
    assert keep[:300].mean() > 0.95
    assert not keep[300:].any()


def test_no_cluster_when_too_few_points() -> None:
    pts = np.zeros((5, 3))
    assert not largest_dbscan_cluster(pts, eps=1.0, min_samples=10).any()
    assert adaptive_eps(np.zeros((1, 3)), 10, 95) == 0.0


def test_adaptive_eps_on_a_grid_is_the_tenth_neighbour_distance() -> None:
    g = np.stack(np.meshgrid(np.arange(30), np.arange(30), indexing="ij"), -1).reshape(-1, 2)
    pts = np.concatenate([g, np.zeros((g.shape[0], 1))], axis=1).astype(float)
    # interior points: 4 at 1, 4 at sqrt(2), then 4 at 2 -> the 10th neighbour is at 2
    eps = adaptive_eps(pts, 10, 50)
    assert eps == np.float64(2.0)
    assert 2.0 <= adaptive_eps(pts, 10, 95) <= 2.3


def test_denoise_drops_a_detached_speck() -> None:
    rng = np.random.default_rng(1)
    sheet = np.stack(np.meshgrid(np.arange(40), np.arange(40), indexing="ij"), -1).reshape(-1, 2)
    pts = np.concatenate([sheet * 0.01 + 0.005, np.full((sheet.shape[0], 1), 0.005)], axis=1)
    speck = rng.uniform(0.5, 0.52, size=(6, 3))
    vs = VoxelSet.from_points(np.concatenate([pts, speck]), size=0.01)
    out = denoise_voxels(vs, MappingConfig())
    assert len(out) == 1600
    assert np.all(out.centres()[:, 0] < 0.4)
    assert len(denoise_voxels(vs.select(np.arange(5)), MappingConfig())) == 0


def test_pixel_stride() -> None:
    assert pixel_stride(np.full(100, 1.0), 600.0, 0.01, 2.0) == 3
    assert pixel_stride(np.full(100, 4.0), 600.0, 0.01, 2.0) == 1
    assert pixel_stride(np.array([]), 600.0, 0.01, 2.0) == 1
    assert pixel_stride(np.full(10, 0.1), 6000.0, 0.01, 2.0) == 8


def test_mask_voxels_lie_on_the_object(synthetic) -> None:
    frames, masks = synthetic
    box = next(s for s in SOLIDS if s.name == "box")
    frame, inst = frames[0], masks[0]
    vs = mask_voxels(frame, inst == box.instance, 0.01, 0.1, 10.0)
    assert len(vs) > 10
    c = vs.centres()
    assert np.all(c >= np.array(box.lo) - 0.02) and np.all(c <= np.array(box.hi) + 0.02)
    # the voxel colour is the mean pixel colour, in [0, 1]
    assert np.all((vs.colours >= 0) & (vs.colours <= 1))
    empty = mask_voxels(frame, np.zeros_like(inst, bool), 0.01, 0.1, 10.0)
    assert len(empty) == 0


def _pair_set(pairs: np.ndarray) -> set[tuple[int, int]]:
    lo, hi = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    return set(zip(lo.tolist(), hi.tolist(), strict=True))


def test_grid_pairs_equal_the_kd_tree_pairs() -> None:
    rng = np.random.default_rng(3)
    ijk = np.unique(rng.integers(0, 25, size=(1500, 3)), axis=0)
    for eps in (1.0, np.sqrt(2), np.sqrt(3) * (1 + 1e-6), 2.2, 3.5):
        tree = cKDTree(ijk.astype(float)).query_pairs(eps, output_type="ndarray")
        grid = grid_pairs(ijk, eps)
        assert grid is not None
        assert _pair_set(grid) == _pair_set(tree)
    assert len(stencil(1.0)) == 3 and len(stencil(np.sqrt(3) * (1 + 1e-6))) == 13


def test_grid_pairs_fall_back_when_the_grid_does_not_pay() -> None:
    ijk = np.array([[0, 0, 0], [1, 0, 0], [5000, 5000, 0]])
    assert grid_pairs(ijk, 1.0) is None  # a 5000 x 5000 box
    assert grid_pairs(ijk[:2], GRID_MAX_RADIUS + 0.5) is None
    # the fallback (a sheet and a far speck: a huge box) still denoises
    sheet = np.stack(np.meshgrid(np.arange(20), np.arange(20), indexing="ij"), -1).reshape(-1, 2)
    ijk = np.concatenate([np.concatenate([sheet, np.zeros((400, 1), int)], axis=1), ijk[2:]])
    vs = VoxelSet.from_points((ijk + 0.5) * 0.01, size=0.01)
    assert len(denoise_voxels(vs, MappingConfig())) == 400


def test_adaptive_eps_sample_is_close_to_the_full_estimate() -> None:
    rng = np.random.default_rng(4)
    pts = rng.uniform(0, 1, size=(20000, 3))
    full = adaptive_eps(pts, 10, 95, sample=0)
    sampled = adaptive_eps(pts, 10, 95)
    assert abs(sampled - full) / full < 0.03


def test_mask_voxels_equal_the_whole_image_back_projection(synthetic) -> None:
    from dovsg.geometry.camera import frame_points

    frames, masks = synthetic
    frame = frames[2]
    for iid in np.unique(masks[2])[:4]:
        mask = masks[2] == iid
        for stride in (1, 2):
            pts, flat = frame_points(
                frame.depth, frame.intrinsics, frame.pose, 0.1, 5.0, stride=stride, mask=mask
            )
            ref = VoxelSet.from_points(pts, frame.rgb.reshape(-1, 3)[flat], size=0.01)
            # pixels_per_voxel chosen so that pixel_stride gives this stride
            d = frame.depth[mask]
            far = float(np.percentile(d[(d >= 0.1) & (d <= 5.0)], 90))
            ppv = 0.0 if stride == 1 else 0.01 * frame.intrinsics.fx / (far * 2.5)
            got = mask_voxels(frame, mask, 0.01, 0.1, 5.0, ppv)
            assert got.equals(ref)


def test_grid_dbscan_equals_the_kd_tree_dbscan() -> None:
    from dovsg.mapping.lifting import _grid_cluster, _tree_cluster

    rng = np.random.default_rng(5)
    cfg = MappingConfig()
    compared = 0
    for side in (8, 12, 20, 30):
        ijk = np.unique(rng.integers(0, side, size=(1200, 3)), axis=0)
        grid = _grid_cluster(ijk, cfg)
        if grid is None:  # eps beyond the grid's radius: the caller goes coarser
            continue
        assert np.array_equal(grid, _tree_cluster(ijk, cfg))
        compared += 1
    assert compared >= 2


def _sheet(n: int, z: int = 0) -> np.ndarray:
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2)
    return np.concatenate([g, np.full((g.shape[0], 1), z)], axis=1)


def test_large_sets_denoise_on_coarse_cells() -> None:
    # a 100 x 100 sheet (10^4 voxels, over dbscan_coarse_above) and a speck 2 m away
    speck = np.array([[200, 200, 50], [201, 200, 50], [200, 201, 50]])
    ijk = np.concatenate([_sheet(100), speck])
    vs = VoxelSet.from_points((ijk + 0.5) * 0.01, size=0.01)
    cfg = MappingConfig()
    assert len(vs) > cfg.dbscan_coarse_above
    out = denoise_voxels(vs, cfg)
    assert len(out) == 10_000 and np.all(out.centres()[:, 2] < 0.01)
    fine = denoise_voxels(vs, MappingConfig(dbscan_coarse_above=0))
    assert fine.equals(out)


def test_sparse_bleed_is_denoised_on_coarse_cells() -> None:
    # a sheet plus a thin line of bleed far behind it: the line's 10th neighbour is 5 voxels
    # away, beyond the 1 cm grid's radius, and the box is mostly empty
    line = np.stack([np.arange(0, 400, 1), np.full(400, 150), np.full(400, 120)], axis=1)
    ijk = np.concatenate([_sheet(40), line])
    vs = VoxelSet.from_points((ijk + 0.5) * 0.01, size=0.01)
    out = denoise_voxels(vs, MappingConfig())
    assert len(out) == 1600 and np.all(out.centres()[:, 2] < 0.01)


def test_one_pixel_per_voxel_keeps_the_voxel_set(synthetic) -> None:
    frames, masks = synthetic
    for k in (0, 3):
        frame = frames[k]
        for iid in np.unique(masks[k]):
            mask = masks[k] == iid
            for ppv in (0.0, 2.0):
                full = mask_voxels(frame, mask, 0.01, 0.1, 5.0, ppv)
                one = mask_voxels(frame, mask, 0.01, 0.1, 5.0, ppv, one_per_view=True)
                # the same voxels (up to points within rounding of a face), one count each
                same = np.isin(one.keys, full.keys).mean()
                assert same > 0.999 and abs(len(one) - len(full)) <= max(2, len(full) // 1000)
                assert np.all(one.counts == 1)
                assert np.all((one.colours >= 0) & (one.colours <= 1))


def test_first_pixels_keep_one_pixel_of_every_voxel() -> None:
    from dovsg.mapping.lifting import first_pixels

    rng = np.random.default_rng(6)
    h, w = 12, 16
    for stride in (1, 2):
        flat = np.flatnonzero(rng.uniform(size=h * w) < 0.8)
        v, u = np.divmod(flat, w)
        flat = flat[(u % stride == 0) & (v % stride == 0)]
        keys = rng.integers(0, 6, size=flat.shape[0])  # few voxels, many pixels each
        keep = first_pixels(keys, flat, w, h, stride)
        assert set(keys[keep].tolist()) == set(keys.tolist())
        assert keep.sum() < keep.size


def test_voxel_extent_and_coarse_cells_match_their_plain_forms() -> None:
    from dovsg.geometry.voxels import pack, unpack
    from dovsg.mapping.lifting import coarse_cells, coarse_level, voxel_extent

    rng = np.random.default_rng(10)
    for spread in (0.3, 30.0):  # a dense cell box and a sparse one (sorted fallback)
        vs = VoxelSet.from_points(rng.uniform(-spread, spread, (3000, 3)), size=0.01)
        lo, hi = vs.bounds()
        got = voxel_extent(vs)
        assert np.allclose(got[0], lo - 0.005) and np.allclose(got[1], hi + 0.005)
        for level in (1, 2):
            cells, inverse = coarse_cells(vs.keys, level)
            keys, want = np.unique(pack(vs.indices() >> level), return_inverse=True)
            assert np.array_equal(cells, unpack(keys))
            assert np.array_equal(inverse, want.reshape(-1))
    assert [coarse_level(n, 8000) for n in (10, 8000, 8001, 32000, 32001)] == [0, 0, 1, 1, 2]
    assert coarse_level(10**6, 0) == 0
