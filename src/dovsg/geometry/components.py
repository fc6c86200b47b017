"""Connected components of an undirected graph given as an edge list, in pure numpy.

Numbered as :func:`scipy.sparse.csgraph.connected_components` numbers them (by their lowest
node, in that order), so either can stand for the other bit for bit. Ours: DBSCAN calls this
once per detection on a few hundred nodes, where scipy's sparse-matrix checks cost more than
the search; the numpy rounds do not.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def component_roots(n: int, a: NDArray[Any], b: NDArray[Any]) -> NDArray[np.int64]:
    """(n,) the lowest node of each node's component; edges ``a[i] -- b[i]``.

    Each round hooks every root that has an edge to another component onto the lowest root
    across those edges, then points every node at its root; a component with an edge out
    merges in every round, so the rounds are at most log2(n) + 1.
    """
    ea = np.asarray(a, dtype=np.int64).reshape(-1)
    eb = np.asarray(b, dtype=np.int64).reshape(-1)
    if ea.shape != eb.shape:
        raise ValueError(f"edge ends differ in length: {ea.shape[0]} and {eb.shape[0]}")
    if ea.size and (min(ea.min(), eb.min()) < 0 or max(ea.max(), eb.max()) >= n):
        raise ValueError(f"an edge names a node outside 0..{n - 1}")
    parent = np.arange(n, dtype=np.int64)
    while ea.size:
        ra, rb = parent[ea], parent[eb]
        apart = ra != rb
        if not apart.any():
            break
        ea, eb, ra, rb = ea[apart], eb[apart], ra[apart], rb[apart]  # joined edges drop out
        np.minimum.at(parent, np.maximum(ra, rb), np.minimum(ra, rb))
        while True:
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
    return parent


def connected_labels(n: int, a: NDArray[Any], b: NDArray[Any]) -> NDArray[np.int64]:
    """(n,) component label of each node, 0, 1, ... in the order of the components' lowest
    nodes (scipy's numbering); edges ``a[i] -- b[i]``, isolated nodes are components."""
    roots = component_roots(n, a, b)
    is_root = roots == np.arange(n)
    return (np.cumsum(is_root) - 1)[roots]


__all__ = ["component_roots", "connected_labels"]
