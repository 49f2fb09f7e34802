"""One integer per chord of a quad layout: the resolution of an extracted quad mesh (Section 7.5).

The arcs of a quad layout fall into chords (dual loops, :func:`~layoutopt.layout.chords.arc_chords`):
opposite sides of a patch carry the same number of quads, so one integer ``k_c >= 1`` per chord
fixes every patch's grid. Patch ``p`` becomes an ``n x m`` grid, ``n`` the integer of the chord of
its sides 0 and 2 (``Layout.patches[p][0]``, ``[2]``), ``m`` that of sides 1 and 3, the
convention of :class:`~layoutopt.layout.init.from_quads.QuadLayout`.

With T-junctions (paper, Appendix B) a side may consist of several arcs and carries their sum;
opposite sides must still carry equal counts, which ties chord integers by linear equations
(:func:`~layoutopt.layout.chords.chord_equations`). The integers are then the solution of the
integer program

    ``minimize sum_c n_c |k_c - mean_c / h|``  subject to  ``A k = 0``, ``k_c >= 1`` integer,

(``n_c`` arcs in chord ``c``, ``A`` the equations): as close to the target length as the
equations allow, solved with HiGHS (``scipy.optimize.milp``). Without T-junctions there are no
equations and its solution is the rounding below.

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
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import LayoutError
from layoutopt.layout.chords import arc_chords, chord_equations, patch_side_chords
from layoutopt.layout.init.from_quads import QuadLayout
from layoutopt.layout.layout import Layout

#: Time limit (seconds) of one integer program.
MILP_TIME_LIMIT = 60.0

#: Relative bracket of ``h`` at which :func:`sizes_for_quad_count` stops when every count is an
#: integer program (16 bisection steps instead of about 43).
MILP_BRACKET = 1e-4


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
        ``(n, m)`` per patch: ``n`` quads along sides 0 and 2, ``m`` along sides 1 and 3 (sums
        over the arcs of a side with T-junctions).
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
        A non-quad patch, a wrong number of integers, one that is not an integer ``>= 1``, or
        (with T-junctions) integers that give two opposite sides of a patch different counts.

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
    if layout.tjunctions:
        _check_opposite_sides(layout, k[chord])
    patch_size = (patch_side_chords(layout, chord, C) @ k).reshape(-1, 2)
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
    program = _ChordProgram(layout, arc_length)
    return chord_sizes(layout, program.integers(h), arc_length, float(h), "edge length")


def sizes_for_quad_count(layout: Layout, arc_length: np.ndarray, quads: int) -> ChordSizes:
    """Chord integers from the edge length whose quad count is closest to ``quads``.

    The count ``sum_p n_p m_p`` is a non-increasing step function of ``h``; a bisection on
    ``log h`` brackets the step where it crosses ``quads``, and the closer side wins (the larger
    count on a tie). Fewer quads than patches is not possible: every patch has at least one.
    With T-junctions every count is an integer program (0.01 to 0.3 s on the bunny's
    motorcycle layouts), so the bisection stops at a bracket of :data:`MILP_BRACKET` (relative)
    instead of the float resolution; the count is then monotone only nearly.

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
    program = _ChordProgram(layout, arc_length)
    mean = program.mean

    solved: dict[float, np.ndarray] = {}

    def integers(h: float) -> np.ndarray:
        if h not in solved:
            solved[h] = program.integers(h)
        return solved[h]

    def count(h: float) -> int:
        return program.quads(integers(h))

    # Above 3 x the longest mean length every chord has one quad (the fewest possible); below
    # the shortest / (2 sqrt(quads) + 1) every single patch has more than ``quads``.
    hi = 3.0 * float(mean.max())
    lo = float(mean.min()) / (2.0 * np.sqrt(quads) + 1.0)
    if count(hi) >= quads:
        return chord_sizes(layout, integers(hi), arc_length, hi, "quad count")
    bracket = MILP_BRACKET if len(program.A) else 1e-12
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        if count(mid) >= quads:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + bracket:
            break
    h = lo if abs(count(lo) - quads) <= abs(count(hi) - quads) else hi
    return chord_sizes(layout, integers(h), arc_length, float(h), "quad count")


def sizes_from_quad_layout(
    layout: Layout, quad_layout: QuadLayout, arc_length: np.ndarray | None = None
) -> ChordSizes:
    """The chord integers that reproduce a quad mesh's resolution on its own layout.

    ``layout`` must be the layout of ``quad_layout`` (e.g. the layout of an embedding made from its
    cage): the same patches in the same order, over the same corner nodes, each possibly
    traversed from another corner or the other way round (a cage reversed to match the surface's
    orientation). Each arc gets the quad count of the piece of its patch's boundary with the
    same two end nodes (a whole side, or with T-junctions the part between two of them).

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
        size = {frozenset((u, v)): k for u, v, k in quad_layout.patch_pieces[p]}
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


class _ChordProgram:
    """Chord integers for target edge lengths: rounding, or with T-junctions the integer program
    of the module docstring."""

    def __init__(self, layout: Layout, arc_length: np.ndarray):
        self.chord, C = arc_chords(layout)
        L = _check_lengths(layout, arc_length)
        self.arcs = np.bincount(self.chord, minlength=C)
        self.mean = np.bincount(self.chord, weights=L, minlength=C) / self.arcs
        self.A = chord_equations(layout, self.chord, C)
        self.S = patch_side_chords(layout, self.chord, C)

    def integers(self, h: float) -> np.ndarray:
        """(C,) chord integers for the target edge length ``h``."""
        if not len(self.A):
            return _rounded(self.mean, h)
        return _solve(self.A, self.mean / h, self.arcs.astype(np.float64))

    def quads(self, k: np.ndarray) -> int:
        """Quads of the mesh of the chord integers ``k``: ``sum_p n_p m_p``."""
        nm = (self.S @ k).reshape(-1, 2)
        return int((nm[:, 0] * nm[:, 1]).sum())


def _solve(A: np.ndarray, x: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``argmin sum_c weight_c |k_c - x_c|`` over integers ``k >= 1`` with ``A k = 0``.

    Variables ``(k, d)``, ``d_c >= |k_c - x_c|`` by the two inequalities ``k - d <= x`` and
    ``k + d >= x``.
    """
    C = len(x)
    I = sp.identity(C, format="csr")
    constraints = [
        LinearConstraint(sp.hstack([sp.csr_matrix(A), sp.csr_matrix((len(A), C))]), 0, 0),
        LinearConstraint(sp.hstack([I, -I]), -np.inf, x),
        LinearConstraint(sp.hstack([I, I]), x, np.inf),
    ]
    res = milp(
        np.concatenate([np.zeros(C), weight]),
        integrality=np.concatenate([np.ones(C), np.zeros(C)]),
        bounds=Bounds(np.concatenate([np.ones(C), np.zeros(C)]), np.inf),
        constraints=constraints,
        options={"time_limit": MILP_TIME_LIMIT},
    )
    if res.status == 2:
        raise LayoutError(
            "no chord integers >= 1 give opposite sides of every patch equal quad counts: the "
            f"integer program of the T-junctions' {len(A)} side equations is infeasible"
        )
    if res.x is None:
        raise LayoutError(f"the chord integer program found no solution ({res.message})")
    return np.rint(res.x[:C]).astype(np.int64)


def _check_opposite_sides(layout: Layout, arc_size: np.ndarray) -> None:
    """Opposite sides of every patch carry equal counts (sums over their arcs)."""
    for p, sides in enumerate(layout.patch_sides):
        n = [int(sum(arc_size[a] for a, _ in side)) for side in sides]
        for i, j in ((0, 2), (1, 3)):
            if n[i] != n[j]:
                raise LayoutError(
                    f"patch {p}: its opposite sides {i} and {j} carry {n[i]} and {n[j]} quads; "
                    "they must carry the same number"
                )


def _check_lengths(layout: Layout, arc_length: np.ndarray) -> np.ndarray:
    L = np.asarray(arc_length, dtype=np.float64)
    if L.shape != (layout.num_arcs,):
        raise LayoutError(f"got {L.size} arc lengths for {layout.num_arcs} arcs")
    if not (np.isfinite(L).all() and (L > 0).all()):
        raise LayoutError("arc lengths must be finite and positive")
    return L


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
        layout), or ``layout`` has T-junctions (its grids do not fix the arcs of a side).
    """
    if layout.tjunctions:
        raise LayoutError(
            "patch grids cannot be carried to a layout with T-junctions: they do not fix the "
            "integer of every arc on a side"
        )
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
