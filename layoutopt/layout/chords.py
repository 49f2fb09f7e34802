"""Chords of a quad layout: the classes of arcs that must carry the same number of quads.

A quad patch meshed as an ``n x m`` grid has ``n`` quads along its sides 0 and 2 and ``m`` along
sides 1 and 3. Opposite sides of every quad patch are therefore tied, and the transitive closure
over the layout groups the arcs into *chords* (the layout's dual loops, paper Section 7.5): one
integer per chord fixes the resolution of an extracted quad mesh.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import LayoutError
from layoutopt.layout.layout import Layout


def arc_chords(layout: Layout) -> tuple[np.ndarray, int]:
    """Union of opposite sides over the quad patches: the chord of each arc.

    Parameters
    ----------
    layout : Layout
        A layout whose patches all have four corners.

    Returns
    -------
    chord_of_arc : (A,) int64
        Chord id of each arc (``layout.arcs`` order), numbered by first appearance in arc order.
    num_chords : int

    Raises
    ------
    LayoutError
        A patch without exactly four corners (named, with its corner count).

    Examples
    --------
    >>> from layoutopt.layout.init.procedural import cube_cage
    >>> Vc, polys = cube_cage(1)
    >>> chord, num = arc_chords(Layout(len(Vc), polys))
    >>> num, np.bincount(chord).tolist()
    (3, [4, 4, 4])
    """
    counts = layout.patch_corner_counts
    if (counts != 4).any():
        p = int(np.flatnonzero(counts != 4)[0])
        raise LayoutError(
            f"patch {p} has {counts[p]} corners: chords are defined on quad patches only"
        )
    sides = np.array([[arc for arc, _ in cyc] for cyc in layout.patches], dtype=np.int64)
    A = layout.num_arcs
    rows = np.concatenate([sides[:, 0], sides[:, 1]])
    cols = np.concatenate([sides[:, 2], sides[:, 3]])
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(A, A))
    num, label = connected_components(graph, directed=False)
    # Renumber by first appearance so the ids depend on the layout only.
    _, first = np.unique(label, return_index=True)
    rank = np.empty(num, dtype=np.int64)
    rank[label[np.sort(first)]] = np.arange(num)
    return rank[label], int(num)
