"""Connected components in numpy, numbered as scipy numbers them."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from dovsg.geometry.components import component_roots, connected_labels


def _scipy(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(a.shape[0], np.int8), (a, b)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


@pytest.mark.parametrize("seed", range(6))
def test_labels_equal_scipy_on_random_and_chain_graphs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(60):
        n = int(rng.integers(1, 400))
        m = int(rng.integers(0, 2 * n))
        a, b = rng.integers(0, n, m), rng.integers(0, n, m)
        np.testing.assert_array_equal(connected_labels(n, a, b), _scipy(n, a, b))
        # long chains in shuffled order (many rounds of hooking)
        perm = rng.permutation(n)
        keep = rng.random(max(0, n - 1)) < 0.95
        ca, cb = perm[:-1][keep], perm[1:][keep]
        np.testing.assert_array_equal(connected_labels(n, ca, cb), _scipy(n, ca, cb))


def test_roots_are_lowest_nodes_and_isolated_nodes_stand_alone() -> None:
    a = np.array([5, 3, 7])
    b = np.array([3, 9, 8])
    roots = component_roots(10, a, b)
    np.testing.assert_array_equal(roots, [0, 1, 2, 3, 4, 3, 6, 7, 7, 3])
    np.testing.assert_array_equal(connected_labels(10, a, b), [0, 1, 2, 3, 4, 3, 5, 6, 6, 3])
    np.testing.assert_array_equal(connected_labels(3, np.zeros(0), np.zeros(0)), [0, 1, 2])


def test_bad_edges_raise() -> None:
    with pytest.raises(ValueError, match="outside"):
        connected_labels(3, np.array([0]), np.array([3]))
    with pytest.raises(ValueError, match="differ in length"):
        connected_labels(3, np.array([0, 1]), np.array([2]))
