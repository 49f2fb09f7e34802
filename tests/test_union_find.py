"""The shared disjoint sets (layoutopt._kernels.union_find) against scipy's connected components."""

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt._kernels.union_find import find, union


def test_sets_are_the_connected_components_and_roots_their_smallest_element():
    rng = np.random.default_rng(0)
    n = 200
    pairs = rng.integers(0, n, size=(150, 2))
    parent = np.arange(n)
    joined = [union(parent, int(a), int(b)) for a, b in pairs]
    graph = sp.coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    ncomp, label = connected_components(graph, directed=False)
    roots = np.array([find(parent, x) for x in range(n)])
    # same partition as scipy's, each set rooted at its smallest element
    assert len(np.unique(roots)) == ncomp
    for c in range(ncomp):
        members = np.flatnonzero(label == c)
        assert (roots[members] == members.min()).all()
    # a union reports True exactly when it merges two sets: n - ncomp merges in all
    assert sum(joined) == n - ncomp
    assert not union(parent, int(pairs[0, 0]), int(pairs[0, 1]))
