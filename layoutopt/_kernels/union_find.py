"""Disjoint sets on an int64 ``parent`` array (numba), shared by the overlay's tessellation and
flood fill and by the patch topology of the energy stage.

Start from ``parent = np.arange(n)``. The root of a set is its smallest element (``union`` hangs
the larger root below the smaller), so "is ``x`` a root" (``find(parent, x) == x``) counts the
sets, and a set's root does not depend on the order of the unions. Both functions also run from
plain Python on a NumPy array.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def find(parent, x):
    """Root of ``x``'s set; halves the path on the way (every node visited then points to its
    grandparent), which keeps later calls short."""
    while parent[x] != x:
        parent[x] = parent[parent[x]]
        x = parent[x]
    return x


@njit(cache=True)
def union(parent, x, y):
    """Join the sets of ``x`` and ``y`` (the smaller root stays root); False if they were one
    set already."""
    rx, ry = find(parent, x), find(parent, y)
    if rx == ry:
        return False
    if rx < ry:
        parent[ry] = rx
    else:
        parent[rx] = ry
    return True
