"""One integer per chord of a quad layout: the resolution of an extracted quad mesh (Section 7.5).

The arcs of a quad layout fall into chords (dual loops, :func:`~layoutopt.layout.chords.arc_chords`):
opposite sides of a patch carry the same number of quads, so one integer ``k_c >= 1`` per chord
fixes every patch's grid. Patch ``p`` becomes an ``n x m`` grid, ``n`` the integer of the chord of
its sides 0 and 2 (``Layout.patches[p][0]``, ``[2]``), ``m`` that of sides 1 and 3, the
convention of :class:`~layoutopt.layout.init.from_quads.QuadLayout`.

The integers come

* from a target edge length ``h``: ``k_c = max(1, round(mean embedded arc length of c / h))``
  (:func:`sizes_from_edge_length`);
* from a target quad count, by a search over ``h`` (:func:`sizes_for_quad_count`);
* given explicitly (:func:`chord_sizes`), in particular from the grid sizes of a layout read from a
  quad mesh, which reproduce that mesh's resolution (:func:`sizes_from_quad_layout`).

:meth:`ChordSizes.report` lists the chords, their arcs and integers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import LayoutError
from layoutopt.layout.chords import arc_chords
from layoutopt.layout.init.from_quads import QuadLayout
from layoutopt.layout.layout import Layout


@dataclass(frozen=True)
class ChordSizes:
    """Chord integers of a quad layout and the grid they give each patch.

    Attributes
    ----------
    chord_of_arc : (A,) int64
        Chord of each arc (:func:`~layoutopt.layout.chords.arc_chords`).
    sizes : (C,) int64
        Quads across each chord, ``>= 1``.
    patch_size : (P, 2) int64
        ``(n, m)`` per patch: ``n`` quads along sides 0 and 2, ``m`` along sides 1 and 3.
    mean_length : (C,) float64
        Mean embedded length of each chord's arcs; NaN when no lengths were given.
    edge_length : float or None
        The target edge length the integers were rounded from (``None`` when given explicitly).
    source : str
        ``"edge length"``, ``"quad count"``, ``"explicit"`` or ``"quad mesh"``.
    """

    chord_of_arc: np.ndarray
    sizes: np.ndarray
    patch_size: np.ndarray
    mean_length: np.ndarray
    edge_length: float | None
    source: str

    @property
    def num_chords(self) -> int:
        return len(self.sizes)

    @property
    def num_quads(self) -> int:
        """Quads of the extracted mesh: ``sum_p n_p m_p``."""
        return int((self.patch_size[:, 0] * self.patch_size[:, 1]).sum())

    @property
    def arc_size(self) -> np.ndarray:
        """(A,) quads along each arc (its chord's integer)."""
        return self.sizes[self.chord_of_arc]

    def report(self) -> dict:
        """The chords and their integers, JSON-ready.

        Returns
        -------
        dict
            ``source``, ``edge_length``, ``num_chords``, ``num_quads``, ``chords`` (one entry
            per chord with its ``size``, ``arcs`` (ids) and ``mean_length``) and ``patch_size``
            (each patch's ``n x m``, which :func:`sizes_from_patch_grids` reads back).
        """
        chords = [
            {
                "chord": c,
                "size": int(self.sizes[c]),
                "arcs": np.flatnonzero(self.chord_of_arc == c).tolist(),
                "mean_length": None if np.isnan(x) else float(x),
            }
            for c, x in enumerate(self.mean_length)
        ]
        return {
            "source": self.source,
            "edge_length": self.edge_length,
            "num_chords": self.num_chords,
            "num_quads": self.num_quads,
            "chords": chords,
            "patch_size": self.patch_size.tolist(),
        }

    def summary(self) -> str:
        """One line: chord count, range of the integers, quad count, and where they came from."""
        h = f", h = {self.edge_length:.4g}" if self.edge_length is not None else ""
        return (
            f"{self.num_chords} chords, {int(self.sizes.min())} to {int(self.sizes.max())} quads "
            f"across, {self.num_quads} quads ({self.source}{h})"
        )


def embedded_arc_lengths(emb: Embedding) -> np.ndarray:
    """(A,) length of every embedded arc: the sum of its geodesic segments' lengths."""
    lay = emb.layout
    return np.bincount(lay.segment_arc, weights=emb.paths.lengths, minlength=lay.num_arcs)


def chord_sizes(
    layout: Layout,
    sizes: np.ndarray,
    arc_length: np.ndarray | None = None,
    edge_length: float | None = None,
    source: str = "explicit",
) -> ChordSizes:
    """Check explicit chord integers and build the patch grids.

    Parameters
    ----------
    layout : Layout
        A quad layout (every patch has four corners).
    sizes : (C,) array of int
        One integer ``>= 1`` per chord, in :func:`~layoutopt.layout.chords.arc_chords` order.
    arc_length : (A,) array of float, optional
        Embedded arc lengths, for the chords' mean lengths in the report.
    edge_length : float, optional
        Recorded as :attr:`ChordSizes.edge_length`.
    source : str
        Recorded as :attr:`ChordSizes.source`.

    Returns
    -------
    ChordSizes

    Raises
    ------
    LayoutError
        A non-quad patch, a wrong number of integers, or one that is not an integer ``>= 1``.

    Examples
    --------
    >>> from layoutopt.layout.init import cube_cage
    >>> Vc, polys = cube_cage(1)
    >>> chord_sizes(Layout(len(Vc), polys), [4, 4, 4]).num_quads
    96
    """
    chord, C = arc_chords(layout)
    k = np.asarray(sizes)
    if k.shape != (C,):
        raise LayoutError(f"the layout has {C} chords, got {k.size} chord sizes")
    if k.dtype.kind not in "iu" and not (
        k.dtype.kind == "f" and np.isfinite(k).all() and (k == np.round(k)).all()
    ):
        raise LayoutError(f"chord sizes must be integers, got {k.dtype} values")
    k = k.astype(np.int64)
    if (k < 1).any():
        c = int(np.flatnonzero(k < 1)[0])
        raise LayoutError(f"chord {c} has size {k[c]}; every chord needs at least 1 quad")
    sides = np.array([[arc for arc, _ in cyc] for cyc in layout.patches], dtype=np.int64)
    patch_size = k[chord[sides[:, :2]]]
    mean = np.full(C, np.nan)
    if arc_length is not None:
        L = _check_lengths(layout, arc_length)
        mean = np.bincount(chord, weights=L, minlength=C) / np.bincount(chord, minlength=C)
    return ChordSizes(chord, k, patch_size, mean, edge_length, source)


def sizes_from_edge_length(layout: Layout, arc_length: np.ndarray, h: float) -> ChordSizes:
    """Chord integers ``max(1, round(mean arc length / h))``.

    Parameters
    ----------
    layout : Layout
    arc_length : (A,) array of float
        Embedded arc lengths (:func:`embedded_arc_lengths`).
    h : float
        Target edge length, in the units of ``arc_length``.

    Examples
    --------
    >>> cs = sizes_from_edge_length(emb.layout, embedded_arc_lengths(emb), 0.02)
    >>> print(cs.summary())
    """
    if not (np.isfinite(h) and h > 0):
        raise LayoutError(f"target edge length must be a positive number, got {h}")
    mean = _chord_means(layout, arc_length)
    return chord_sizes(layout, _rounded(mean, h), arc_length, float(h), "edge length")


def sizes_for_quad_count(layout: Layout, arc_length: np.ndarray, quads: int) -> ChordSizes:
    """Chord integers from the edge length whose quad count is closest to ``quads``.

    The count ``sum_p n_p m_p`` is a non-increasing step function of ``h``; a bisection on
    ``log h`` brackets the step where it crosses ``quads``, and the closer side wins (the larger
    count on a tie). Fewer quads than patches is not possible: every patch has at least one.

    Parameters
    ----------
    layout : Layout
    arc_length : (A,) array of float
        Embedded arc lengths.
    quads : int
        Target quad count.

    Examples
    --------
    >>> cs = sizes_for_quad_count(emb.layout, embedded_arc_lengths(emb), 4000)
    >>> cs.num_quads
    """
    if not (isinstance(quads, (int, np.integer)) and quads >= 1):
        raise LayoutError(f"target quad count must be a positive integer, got {quads}")
    chord, _ = arc_chords(layout)
    mean = _chord_means(layout, arc_length)
    sides = np.array([[arc for arc, _ in cyc] for cyc in layout.patches], dtype=np.int64)
    c0, c1 = chord[sides[:, 0]], chord[sides[:, 1]]

    def count(h: float) -> int:
        k = _rounded(mean, h)
        return int((k[c0] * k[c1]).sum())

    # Above 3 x the longest mean length every chord has one quad (the fewest possible); below
    # the shortest / (2 sqrt(quads) + 1) every single patch has more than ``quads``.
    hi = 3.0 * float(mean.max())
    lo = float(mean.min()) / (2.0 * np.sqrt(quads) + 1.0)
    if count(hi) >= quads:
        return chord_sizes(layout, _rounded(mean, hi), arc_length, hi, "quad count")
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        if count(mid) >= quads:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + 1e-12:
            break
    h = lo if abs(count(lo) - quads) <= abs(count(hi) - quads) else hi
    return chord_sizes(layout, _rounded(mean, h), arc_length, float(h), "quad count")


def sizes_from_quad_layout(
    layout: Layout, quad_layout: QuadLayout, arc_length: np.ndarray | None = None
) -> ChordSizes:
    """The chord integers that reproduce a quad mesh's resolution on its own layout.

    ``layout`` must be the layout of ``quad_layout`` (e.g. the layout of an embedding made from its
    cage): the same patches in the same order, over the same corner nodes, each possibly
    traversed from another corner or the other way round (a cage reversed to match the surface's
    orientation). Each arc gets the grid size of the quad-mesh patch side with the same two corners.

    Parameters
    ----------
    layout : Layout
    quad_layout : QuadLayout
        :func:`~layoutopt.layout.init.from_quads.layout_from_quad_mesh` of the quad mesh.
    arc_length : (A,) array of float, optional
        Embedded arc lengths, for the report.

    Raises
    ------
    LayoutError
        The patches or their corners differ, or the quad mesh's sizes disagree along a chord.

    Examples
    --------
    >>> ql = layout_from_quad_mesh(V0, Q0)
    >>> cs = sizes_from_quad_layout(emb.layout, ql)
    >>> cs.num_quads == len(Q0)
    True
    """
    P = layout.num_patches
    if len(quad_layout.patch_corners) != P:
        raise LayoutError(
            f"the quad mesh's layout has {len(quad_layout.patch_corners)} patches, the "
            f"embedding's {P}: not the same layout"
        )
    chord, C = arc_chords(layout)
    arc_size = np.zeros(layout.num_arcs, dtype=np.int64)
    for p, cyc in enumerate(layout.patches):
        qc = quad_layout.patch_corners[p].tolist()
        size = {}
        for i in range(4):
            size[frozenset((qc[i], qc[(i + 1) % 4]))] = int(quad_layout.patch_size[p][i % 2])
        for arc, _ in cyc:
            ends = frozenset(layout.arcs[arc][[0, -1]].tolist())
            if ends not in size:
                raise LayoutError(
                    f"patch {p}: arc {arc} between corners {sorted(ends)} is no side of the "
                    f"quad mesh's patch {p} (corners {qc}): not the same layout"
                )
            k = size[ends]
            if arc_size[arc] and arc_size[arc] != k:
                raise LayoutError(
                    f"arc {arc} has {arc_size[arc]} quads along it in one patch and {k} in the "
                    f"other"
                )
            arc_size[arc] = k
    sizes = np.zeros(C, dtype=np.int64)
    sizes[chord] = arc_size
    bad = sizes[chord] != arc_size
    if bad.any():
        a = int(np.flatnonzero(bad)[0])
        raise LayoutError(
            f"chord {chord[a]}: the quad mesh gives its arcs different sizes (arc {a}: "
            f"{arc_size[a]}, chord {sizes[chord[a]]})"
        )
    return chord_sizes(layout, sizes, arc_length, None, "quad mesh")


def _check_lengths(layout: Layout, arc_length: np.ndarray) -> np.ndarray:
    L = np.asarray(arc_length, dtype=np.float64)
    if L.shape != (layout.num_arcs,):
        raise LayoutError(f"got {L.size} arc lengths for {layout.num_arcs} arcs")
    if not (np.isfinite(L).all() and (L > 0).all()):
        raise LayoutError("arc lengths must be finite and positive")
    return L


def _chord_means(layout: Layout, arc_length: np.ndarray) -> np.ndarray:
    """(C,) mean length of each chord's arcs."""
    chord, C = arc_chords(layout)
    L = _check_lengths(layout, arc_length)
    return np.bincount(chord, weights=L, minlength=C) / np.bincount(chord, minlength=C)


def _rounded(mean: np.ndarray, h: float) -> np.ndarray:
    """``max(1, round(mean / h))``, halves rounded up."""
    return np.maximum(1, np.floor(mean / h + 0.5)).astype(np.int64)


def sizes_from_patch_grids(
    layout: Layout,
    patch_size: np.ndarray,
    edge_length: float | None = None,
    source: str = "patch grids",
) -> ChordSizes:
    """Chord integers that give every patch the grid ``patch_size[p] = (n, m)``.

    What carries one extraction's integers to another embedding of the same layout: embeddings
    of one layout may number their nodes and arcs differently (resampling adds and removes
    samples), but keep its patches and each patch's first side
    (:func:`~layoutopt.embedding.resample.resample`).

    Parameters
    ----------
    layout : Layout
    patch_size : (P, 2) int array
        Quads along sides 0/2 and 1/3 of each patch (:attr:`ChordSizes.patch_size`, also in the
        sidecar JSON of a saved extraction).
    edge_length : float, optional
    source : str

    Raises
    ------
    LayoutError
        The patch count differs, or the grids disagree along a chord of ``layout`` (not the same
        layout).
    """
    chord, C = arc_chords(layout)
    nm = np.asarray(patch_size, dtype=np.int64)
    P = layout.num_patches
    if nm.shape != (P, 2):
        raise LayoutError(
            f"patch grids are for {len(nm)} patches, the layout has {P}: not the same layout"
        )
    sides = np.array([[arc for arc, _ in cyc] for cyc in layout.patches], dtype=np.int64)
    arc = sides.ravel()
    k = np.stack([nm[:, 0], nm[:, 1], nm[:, 0], nm[:, 1]], axis=1).ravel()
    per_chord = np.zeros(C, dtype=np.int64)
    per_chord[chord[arc]] = k
    if (per_chord[chord[arc]] != k).any():
        i = int(np.flatnonzero(per_chord[chord[arc]] != k)[0])
        raise LayoutError(
            f"patch {i // 4} side {i % 4}: its grid size differs along chord {chord[arc[i]]} of "
            f"the layout: not the same layout"
        )
    return chord_sizes(layout, per_chord, edge_length=edge_length, source=source)
