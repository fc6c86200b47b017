"""DBSCAN's largest cluster: the numpy components and scipy's give the same cluster."""

from __future__ import annotations

import numpy as np
import pytest

from dovsg.mapping import lifting
from dovsg.mapping.lifting import _Grid, _largest_from_pairs


def _pairs(ijk: np.ndarray, radius: float) -> tuple[np.ndarray, int]:
    return _Grid(ijk, int(np.ceil(radius))).split_pairs(radius)


@pytest.mark.parametrize("seed", range(4))
def test_numpy_and_scipy_components_pick_the_same_cluster(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(25):
        # a few blobs on the grid, two of them the same shape (a tie on "largest")
        blob = np.unique(rng.integers(0, 6, size=(int(rng.integers(20, 80)), 3)), axis=0)
        parts = [blob, blob + np.array([40, 0, 0])]
        parts += [
            np.unique(rng.integers(0, 8, (int(rng.integers(5, 120)), 3)), axis=0)
            + np.array([0, 30 * k, 0])
            for k in range(1, 4)
        ]
        ijk = np.unique(np.concatenate(parts), axis=0)
        ijk = ijk[rng.permutation(ijk.shape[0])]
        radius = float(rng.choice([1.0, 1.75, 2.5]))
        pairs, near = _pairs(ijk, radius)
        min_samples = int(rng.integers(2, 12))
        monkeypatch.setattr(lifting, "NUMPY_COMPONENTS_MAX_PAIRS", -1)
        by_scipy = _largest_from_pairs(ijk.shape[0], pairs, min_samples, near)
        monkeypatch.setattr(lifting, "NUMPY_COMPONENTS_MAX_PAIRS", 10**9)
        by_numpy = _largest_from_pairs(ijk.shape[0], pairs, min_samples, near)
        np.testing.assert_array_equal(by_numpy, by_scipy)


def test_ties_go_to_the_cluster_with_the_lowest_point() -> None:
    blob = np.array([[0, 0, 0], [0, 0, 1], [0, 1, 0], [1, 0, 0]])
    ijk = np.concatenate([blob + np.array([10, 0, 0]), blob])  # the far copy comes first
    pairs, near = _pairs(ijk, 1.0)
    keep = _largest_from_pairs(ijk.shape[0], pairs, 2, near)
    np.testing.assert_array_equal(keep, [True] * 4 + [False] * 4)
