"""Chords of a quad layout: the classes of arcs that must carry the same number of quads.

A quad patch meshed as an ``n x m`` grid has ``n`` quads along its sides 0 and 2 and ``m`` along
sides 1 and 3. Opposite sides of every quad patch are therefore tied, and the transitive closure
over the layout groups the arcs into *chords* (the layout's dual loops, paper Section 7.5): one
integer per chord fixes the resolution of an extracted quad mesh.

With T-junctions (paper, Appendix B) a side may consist of several arcs, and its count is their
sum. Only opposite sides of one arc each tie two arcs into a chord; the other pairs of opposite
sides become linear equations between chord integers (:func:`chord_equations`), which the quad
extraction's integer program satisfies (:mod:`layoutopt.quads.sizes`).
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
        A patch without exactly four corners (named, with its corner count; a T-junction is no
        corner of the patch on whose side it lies).

    Examples
    --------
    >>> from layoutopt.layout.init.procedural import cube_cage
    >>> Vc, polygons = cube_cage(1)
    >>> chord, num = arc_chords(Layout(len(Vc), polygons))
    >>> num, np.bincount(chord).tolist()
    (3, [4, 4, 4])
    """
    counts = layout.patch_corner_counts
    if (counts != 4).any():
        p = int(np.flatnonzero(counts != 4)[0])
        raise LayoutError(
            f"patch {p} has {counts[p]} corners: chords are defined on quad patches only"
        )
    A = layout.num_arcs
    rows, cols = _single_arc_pairs(layout)
    graph = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(A, A))
    num, label = connected_components(graph, directed=False)
    # Renumber by first appearance so the ids depend on the layout only.
    _, first = np.unique(label, return_index=True)
    rank = np.empty(num, dtype=np.int64)
    rank[label[np.sort(first)]] = np.arange(num)
    return rank[label], int(num)


def _single_arc_pairs(layout: Layout) -> tuple[np.ndarray, np.ndarray]:
    """The arcs of every pair of opposite sides that are one arc each (sides 0-2, then 1-3)."""
    rows, cols = [], []
    for i, j in ((0, 2), (1, 3)):
        for sides in layout.patch_sides:
            if len(sides[i]) == 1 and len(sides[j]) == 1:
                rows.append(sides[i][0][0])
                cols.append(sides[j][0][0])
    return np.array(rows, dtype=np.int64), np.array(cols, dtype=np.int64)


def chord_equations(layout: Layout, chord_of_arc: np.ndarray, num_chords: int) -> np.ndarray:
    """The equations that opposite sides of several arcs put on the chord integers.

    Parameters
    ----------
    layout : Layout
        A quad layout (:func:`arc_chords`).
    chord_of_arc : (A,) int array
    num_chords : int

    Returns
    -------
    (m, C) int64 array
        One row per pair of opposite sides of which at least one has more than one arc (and
        that the chords do not already tie): ``row @ k == 0`` for the chord integers ``k``, the
        arcs' counts on one side minus those on the other. Empty without T-junctions.

    Examples
    --------
    >>> chord, C = arc_chords(layout)
    >>> A = chord_equations(layout, chord, C)  # (A @ k == 0).all() for consistent integers k
    """
    rows = []
    for sides in layout.patch_sides:
        for i, j in ((0, 2), (1, 3)):
            if len(sides[i]) == 1 and len(sides[j]) == 1:
                continue
            row = np.zeros(num_chords, dtype=np.int64)
            np.add.at(row, chord_of_arc[[a for a, _ in sides[i]]], 1)
            np.add.at(row, chord_of_arc[[a for a, _ in sides[j]]], -1)
            if row.any():
                rows.append(row)
    return np.array(rows, dtype=np.int64).reshape(-1, num_chords)


def patch_side_chords(layout: Layout, chord_of_arc: np.ndarray, num_chords: int) -> sp.csr_matrix:
    """(2 P, C) sparse counts of the arcs of each chord on side 0 (row ``2 p``) and side 1 (row
    ``2 p + 1``) of every patch: ``(S @ k).reshape(P, 2)`` is the ``(n, m)`` grid of every patch
    for the chord integers ``k``."""
    rows, cols = [], []
    for p, sides in enumerate(layout.patch_sides):
        for i in (0, 1):
            for a, _ in sides[i]:
                rows.append(2 * p + i)
                cols.append(chord_of_arc[a])
    data = np.ones(len(rows), dtype=np.int64)
    return sp.csr_matrix((data, (rows, cols)), shape=(2 * layout.num_patches, num_chords))
