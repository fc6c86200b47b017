from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dovsg.errors import DovsgError
from dovsg.geometry.filters import (
    depth_edge_mask,
    depth_range_mask,
    filter_depth,
    radius_outlier_mask,
    statistical_outlier_mask,
)
from dovsg.geometry.transforms import (
    compose,
    invert,
    is_rigid,
    make_pose,
    orthonormalize,
    relative,
    rigid_align,
    rotation_angle_deg,
    rotation_between,
    transform_points,
)


def random_pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return make_pose(Rotation.random(random_state=seed).as_matrix(), rng.normal(size=3))


def test_depth_range_and_filter():
    d = np.array([[0.0, 0.05, 0.5], [1.9, 2.5, np.nan]], dtype=np.float32)
    m = depth_range_mask(d, 0.1, 2.0)
    np.testing.assert_array_equal(m, [[False, False, True], [True, False, False]])
    f = filter_depth(d, 0.1, 2.0)
    np.testing.assert_allclose(f, [[0, 0, 0.5], [1.9, 0, 0]], rtol=1e-6)
    with pytest.raises(DovsgError, match="depth range"):
        depth_range_mask(d, 2.0, 1.0)


def test_depth_edges_flag_both_sides_of_a_jump():
    d = np.ones((4, 6), np.float32)
    d[:, 3:] = 2.0
    e = depth_edge_mask(d, 0.1)
    np.testing.assert_array_equal(e.any(axis=0), [False, False, True, True, False, False])


def test_statistical_outliers_removed():
    rng = np.random.default_rng(0)
    cloud = rng.normal(scale=0.05, size=(2000, 3))
    far = np.array([[3.0, 3.0, 3.0], [-4.0, 2.0, 0.0], [0.0, 5.0, -2.0]])
    keep = statistical_outlier_mask(np.vstack([cloud, far]), k=10, std_ratio=2.0)
    assert not keep[-3:].any()
    assert keep[:-3].mean() > 0.95
    assert statistical_outlier_mask(np.zeros((1, 3))).tolist() == [True]
    r = radius_outlier_mask(np.vstack([cloud, far]), radius=0.1, min_neighbours=3)
    assert not r[-3:].any() and r[:-3].mean() > 0.9


@settings(max_examples=30)
@given(st.integers(0, 10_000), st.integers(0, 10_000))
def test_pose_algebra(s1, s2):
    a, b = random_pose(s1), random_pose(s2)
    assert is_rigid(a) and is_rigid(invert(a))
    np.testing.assert_allclose(compose(a, invert(a)), np.eye(4), atol=1e-9)
    np.testing.assert_allclose(compose(a, relative(a, b)), b, atol=1e-9)
    assert rotation_angle_deg(a, a) == pytest.approx(0.0, abs=1e-4)


@settings(max_examples=30)
@given(st.integers(0, 10_000))
def test_rigid_align_recovers_transform(seed):
    rng = np.random.default_rng(seed)
    t = random_pose(seed)
    src = rng.normal(size=(50, 3))
    got, scale = rigid_align(src, transform_points(t, src))
    np.testing.assert_allclose(got, t, atol=1e-8)
    assert scale == 1.0
    got_s, s = rigid_align(src, 2.5 * transform_points(t, src), with_scale=True)
    assert s == pytest.approx(2.5)
    np.testing.assert_allclose(
        transform_points(got_s, src), 2.5 * transform_points(t, src), atol=1e-8
    )


def test_rotation_between_and_orthonormalize():
    for a, b in [([0, 0, 1], [0, 1, 0]), ([1, 2, 3], [-1, 0, 2]), ([0, 0, 1], [0, 0, -1])]:
        r = rotation_between(np.array(a, float), np.array(b, float))
        assert is_rigid(make_pose(r, np.zeros(3)))
        np.testing.assert_allclose(
            r @ a / np.linalg.norm(a), np.array(b) / np.linalg.norm(b), atol=1e-9
        )
    noisy = Rotation.random(random_state=1).as_matrix() + 1e-4
    r = orthonormalize(noisy)
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert not is_rigid(np.diag([1.0, 1.0, -1.0, 1.0]))
