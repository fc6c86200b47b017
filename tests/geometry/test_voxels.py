"""Property tests of the voxel hash against a naive dict-of-tuples reference."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dovsg.geometry.voxels import (
    INDEX_MAX,
    INDEX_MIN,
    VoxelError,
    VoxelSet,
    neighbour_offsets,
    pack,
    unpack,
)

SIZE = 0.01
indices_strategy = arrays(
    np.int64,
    st.tuples(st.integers(0, 60), st.just(3)),
    elements=st.integers(-6, 6),
)
counts_strategy = st.integers(1, 5)


def naive(ijk: np.ndarray, colours: np.ndarray, counts: np.ndarray) -> dict:
    """{(i, j, k): (colour_sum, count)} built with a Python loop."""
    ref: dict = {}
    for idx, c, n in zip(map(tuple, ijk.tolist()), colours, counts, strict=True):
        s, m = ref.get(idx, (np.zeros(3), 0))
        ref[idx] = (s + np.asarray(c, float) * n, m + n)
    return ref


def as_dict(vs: VoxelSet) -> dict:
    return {
        tuple(i): (c, int(n))
        for i, c, n in zip(vs.indices().tolist(), vs.colours, vs.counts, strict=True)
    }


def make(ijk: np.ndarray, seed: int = 0) -> tuple[VoxelSet, dict]:
    rng = np.random.default_rng(seed)
    colours = rng.random((len(ijk), 3))
    counts = rng.integers(1, 4, len(ijk))
    vs = VoxelSet.from_keys(pack(ijk), colours, counts, SIZE)
    return vs, naive(ijk, colours, counts)


def check_matches(vs: VoxelSet, ref: dict) -> None:
    got = as_dict(vs)
    assert set(got) == set(ref)
    for idx, (c, n) in got.items():
        s, m = ref[idx]
        assert n == m
        np.testing.assert_allclose(c, s / m, atol=1e-5)
    assert np.all(np.diff(vs.keys) > 0), "keys must be sorted and unique"


@given(
    arrays(
        np.int64,
        st.tuples(st.integers(0, 50), st.just(3)),
        elements=st.integers(INDEX_MIN, INDEX_MAX),
    )
)
def test_pack_unpack_roundtrip_and_order(ijk):
    keys = pack(ijk)
    np.testing.assert_array_equal(unpack(keys), ijk.reshape(-1, 3))
    assert np.all(keys >= 0)
    # key order is lexicographic (i, j, k) order
    lex = np.lexsort((ijk[:, 2], ijk[:, 1], ijk[:, 0])) if len(ijk) else np.zeros(0, int)
    np.testing.assert_array_equal(np.sort(keys), keys[lex])


def test_pack_rejects_out_of_range():
    with pytest.raises(VoxelError, match="key range"):
        pack(np.array([[INDEX_MAX + 1, 0, 0]]))


@given(indices_strategy, st.integers(0, 3))
def test_from_keys_matches_reference(ijk, seed):
    vs, ref = make(ijk, seed)
    check_matches(vs, ref)
    assert len(vs) == len({tuple(r) for r in ijk.tolist()})


@settings(max_examples=60)
@given(indices_strategy, indices_strategy)
def test_union_difference_intersection(a_ijk, b_ijk):
    a, ra = make(a_ijk, 1)
    b, rb = make(b_ijk, 2)
    u = a.union(b)
    ref_u = dict(ra)
    for k, (s, m) in rb.items():
        s0, m0 = ref_u.get(k, (np.zeros(3), 0))
        ref_u[k] = (s0 + s, m0 + m)
    check_matches(u, ref_u)
    d = a.difference(b)
    check_matches(d, {k: v for k, v in ra.items() if k not in rb})
    i = a.intersection(b)
    check_matches(i, {k: v for k, v in ra.items() if k in rb})
    # union is commutative, difference + intersection partition a
    assert u.equals(b.union(a))
    assert len(d) + len(i) == len(a)


@settings(max_examples=60)
@given(indices_strategy, indices_strategy, st.integers(0, 2))
def test_neighbours_match_reference(a_ijk, b_ijk, radius):
    a, _ = make(a_ijk)
    b, rb = make(b_ijk)
    expect_any, expect_n = [], []
    for i, j, k in a.indices().tolist():
        n = sum(
            (i + di, j + dj, k + dk) in rb
            for di, dj, dk in itertools.product(range(-radius, radius + 1), repeat=3)
        )
        expect_n.append(n)
        expect_any.append(n > 0)
    np.testing.assert_array_equal(a.neighbour_counts(b, radius), np.array(expect_n, dtype=np.int64))
    np.testing.assert_array_equal(a.has_neighbour(b, radius), np.array(expect_any, dtype=bool))


@given(indices_strategy, indices_strategy)
def test_membership(a_ijk, q_ijk):
    a, ra = make(a_ijk)
    expect = np.array([tuple(q) in ra for q in q_ijk.tolist()], dtype=bool)
    np.testing.assert_array_equal(a.contains_keys(pack(q_ijk)), expect)
    rows = a.lookup(pack(q_ijk))
    assert np.all((rows >= 0) == expect)
    np.testing.assert_array_equal(a.keys[rows[expect]], pack(q_ijk)[expect])
    # points anywhere inside a voxel hit it
    rng = np.random.default_rng(0)
    pts = (q_ijk + rng.uniform(0.01, 0.99, q_ijk.shape)) * SIZE
    np.testing.assert_array_equal(a.contains_points(pts), expect)


@given(
    arrays(np.float64, st.tuples(st.integers(1, 80), st.just(3)), elements=st.floats(-0.2, 0.2)),
)
def test_from_points_mean_colour_and_centres(points):
    colours = (np.abs(points) * 1000 % 255).astype(np.uint8)
    vs = VoxelSet.from_points(points, colours, size=0.05)
    ref = naive(np.floor(points / 0.05).astype(np.int64), colours / 255.0, np.ones(len(points)))
    check_matches(vs, ref)
    # every point lies within half a voxel of its voxel's centre
    rows = vs.lookup(pack(np.floor(points / 0.05).astype(np.int64)))
    assert np.all(rows >= 0)
    assert np.all(np.abs(vs.centres()[rows] - points) <= 0.025 + 1e-9)
    assert int(vs.counts.sum()) == len(points)


def test_centres_not_corners_and_negative_coordinates():
    vs = VoxelSet.from_points(np.array([[-0.004, 0.003, 0.0151]]), size=0.01)
    np.testing.assert_allclose(vs.centres(), [[-0.005, 0.005, 0.015]])
    np.testing.assert_array_equal(vs.indices(), [[-1, 0, 1]])


def test_offsets_are_the_27_neighbourhood():
    offs = neighbour_offsets(1)
    assert offs.shape == (27,)
    base = pack(np.array([[5, -7, 3]]))[0]
    got = {tuple(x) for x in unpack(base + offs).tolist()}
    assert got == {(5 + a, -7 + b, 3 + c) for a, b, c in itertools.product((-1, 0, 1), repeat=3)}


def test_immutable_and_errors():
    vs = VoxelSet.from_points(np.zeros((2, 3)), size=0.01)
    with pytest.raises(ValueError):
        vs.keys[0] = 1
    with pytest.raises(VoxelError, match="sizes differ"):
        vs.union(VoxelSet.empty(0.02))
    with pytest.raises(VoxelError, match="non-finite"):
        VoxelSet.from_points(np.array([[np.nan, 0, 0]]))
    with pytest.raises(VoxelError, match="colours"):
        VoxelSet.from_points(np.zeros((2, 3)), np.zeros((3, 3)))
    with pytest.raises(VoxelError, match="no bounds"):
        VoxelSet.empty(0.01).bounds()


def test_arrays_roundtrip_transform_and_dilate():
    vs, _ = make(np.array([[0, 0, 0], [1, 2, 3], [-4, 0, 9]]))
    assert VoxelSet.from_arrays(vs.to_arrays()).equals(vs)
    shift = np.eye(4)
    shift[:3, 3] = [0.02, 0.0, -0.01]
    moved = vs.transformed(shift)
    np.testing.assert_array_equal(moved.indices(), vs.indices() + np.array([2, 0, -1]))
    np.testing.assert_array_equal(moved.counts, vs.counts)
    grown = VoxelSet.from_keys(pack(np.array([[0, 0, 0]]))).dilate(1)
    assert len(grown) == 27
    assert grown.has_neighbour(vs).sum() > 0
    assert len(VoxelSet.empty(0.01).union(vs)) == len(vs)
    assert not VoxelSet.empty(0.01).has_neighbour(vs).size
