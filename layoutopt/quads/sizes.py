"""One integer per chord of a quad layout: the resolution of an extracted quad mesh (Section 7.5).

The arcs of a quad layout fall into chords (dual loops, :func:`~layoutopt.layout.chords.arc_chords`):
opposite sides of a patch carry the same number of quads, so one integer ``k_c >= 1`` per chord
fixes every patch's grid. Patch ``p`` becomes an ``n x m`` grid, ``n`` the integer of the chord of
its sides 0 and 2 (``Layout.patches[p][0]``, ``[2]``), ``m`` that of sides 1 and 3, the
convention of :class:`~layoutopt.layout.init.base_complex.QuadLayout`.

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

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import LayoutError
from layoutopt.layout.chords import arc_chords, chord_equations, patch_side_chords
from layoutopt.layout.init.base_complex import QuadLayout
from layoutopt.layout.layout import Layout

#: Time limit (seconds) of one integer program.
MILP_TIME_LIMIT = 60.0

#: Relative bracket of ``h`` at which :func:`sizes_for_quad_count` stops when every count is an
#: integer program (16 bisection steps instead of about 43).
MILP_BRACKET = 1e-4


#: Relative distance from the requested count within which :func:`sizes_fitted_to_quad_count`
#: accepts a quad count.
QUAD_COUNT_TOLERANCE = 0.02

#: Weights of the two parts of the misfit of :func:`sizes_fitted_to_quad_count`: cells far from
#: square, and cells far from the target size (the count fixes the mean size; this part spreads
#: it evenly over the patches).
ASPECT_WEIGHT = 1.0
SIZE_WEIGHT = 1.0

#: Largest change of one chord integer in one move of the local search of
#: :func:`sizes_fitted_to_quad_count`.
MAX_STEP = 2

#: Largest factor by which the local search may move a chord integer away from the best fit: on
#: the pipeline's bunny (chords of 288, 8 and 4 arcs) 3,000 quads were reached without it by
#: giving the 4-arc chord 34 quads across instead of 8, which raised the aspect mean from 1.46
#: to 1.64.
MAX_CHORD_FACTOR = 1.5

#: Most moves of that local search (each lowers the count's distance to its band, or the misfit).
MAX_MOVES = 500

#: Most refits at other target edge lengths when the local search of a layout with T-junctions
#: stops outside the band (:func:`_edge_length_search`).
EDGE_LENGTH_STEPS = 16


class QuadCountError(LayoutError):
    """No chord integers near the best fit give a quad count within the tolerance.

    Attributes
    ----------
    below, above : int or None
        The nearest counts found under and over the band (``None`` where there is none).
    nearest : ChordSizes
        The integers of the nearer of the two (the larger on a tie).
    """

    def __init__(self, message: str, below: int | None, above: int | None, nearest: ChordSizes):
        super().__init__(message)
        self.below, self.above, self.nearest = below, above, nearest


@dataclass(frozen=True)
class ChordSizes:
    """Chord integers of a quad layout and the grid they give each patch.

    Attributes
    ----------
    layout : Layout
        The layout the integers are for (extraction checks it is the embedding's).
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

    layout: Layout = field(repr=False, compare=False)
    chord_of_arc: np.ndarray
    sizes: np.ndarray
    patch_size: np.ndarray
    mean_length: np.ndarray
    edge_length: float | None
    source: str

    def is_for(self, layout: Layout) -> bool:
        """Whether these integers fit ``layout``: it is :attr:`layout`, or one built from the same
        patches, corners and T-junctions (so it has the same arcs and chords)."""
        mine = self.layout
        return layout is mine or (
            layout.num_nodes == mine.num_nodes
            and layout.polygons == mine.polygons
            and layout.tjunctions == mine.tjunctions
            and np.array_equal(layout.is_corner, mine.is_corner)
        )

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
            (each patch's ``n x m``, which :func:`sizes_from_patch_grids` reads back); with
            T-junctions also ``side_counts`` (:func:`side_arc_counts`, which
            :func:`sizes_from_side_counts` reads back).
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
        out = {
            "source": self.source,
            "edge_length": self.edge_length,
            "num_chords": self.num_chords,
            "num_quads": self.num_quads,
            "chords": chords,
            "patch_size": self.patch_size.tolist(),
        }
        if self.layout.tjunctions:
            out["side_counts"] = side_arc_counts(self)
        return out

    def summary(self) -> str:
        """One line: chord count, range of the integers, quad count, and where they came from."""
        h = f", h = {self.edge_length:.4g}" if self.edge_length is not None else ""
        return (
            f"{self.num_chords} chords, {int(self.sizes.min())} to {int(self.sizes.max())} quads "
            f"across, {self.num_quads} quads ({self.source}{h})"
        )


def patch_side_lengths(layout: Layout, arc_length: np.ndarray) -> np.ndarray:
    """(P, 2) mean length of sides 0 and 2, and of sides 1 and 3, of every patch of a quad layout
    (the free rectangle of Section 5.1), from the arcs' lengths (:func:`embedded_arc_lengths`)."""
    L = _check_lengths(layout, arc_length)
    side = np.array([[sum(L[a] for a, _ in sd) for sd in sides] for sides in layout.patch_sides])
    return 0.5 * (side[:, :2] + side[:, 2:])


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
    return _Chords(layout).sizes(sizes, arc_length, edge_length, source)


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
    chords = _Chords(layout)
    k = chords.integers(chords.mean_length(arc_length), h)
    return chords.sizes(k, arc_length, float(h), "edge length")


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
    chords = _Chords(layout)
    mean = chords.mean_length(arc_length)

    solved: dict[float, np.ndarray] = {}

    def integers(h: float) -> np.ndarray:
        if h not in solved:
            solved[h] = chords.integers(mean, h)
        return solved[h]

    def count(h: float) -> int:
        return chords.quads(integers(h))

    # Above 3 x the longest mean length every chord has one quad (the fewest possible); below
    # the shortest / (2 sqrt(quads) + 1) every single patch has more than ``quads``.
    hi = 3.0 * float(mean.max())
    lo = float(mean.min()) / (2.0 * np.sqrt(quads) + 1.0)
    if count(hi) >= quads:
        return chords.sizes(integers(hi), arc_length, hi, "quad count")
    bracket = MILP_BRACKET if len(chords.A) else 1e-12
    for _ in range(200):
        mid = np.sqrt(lo * hi)
        if count(mid) >= quads:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + bracket:
            break
    h = lo if abs(count(lo) - quads) <= abs(count(hi) - quads) else hi
    return chords.sizes(integers(h), arc_length, float(h), "quad count")


def sizes_fitted_to_quad_count(
    layout: Layout,
    arc_length: np.ndarray,
    quads: int,
    tolerance: float = QUAD_COUNT_TOLERANCE,
) -> ChordSizes:
    """Chord integers that fit the patches' embedded sides, with a quad count near ``quads``.

    Patch ``p`` has sides of mean embedded lengths ``W_p`` (sides 0, 2) and ``H_p`` (1, 3), and
    ``n_p x m_p`` quads, both linear in the chord integers (``S k``,
    :func:`~layoutopt.layout.chords.patch_side_chords`). At the edge length
    ``h = sqrt(sum_p W_p H_p / quads)`` of ``quads`` square quads, the misfit

        ``f(k) = sum_p a |(H_p / h) n_p - (W_p / h) m_p|
        + s ((H_p / h) |n_p - W_p / h| + (W_p / h) |m_p - H_p / h|)``

    (``a``, ``s``: :data:`ASPECT_WEIGHT`, :data:`SIZE_WEIGHT`) counts, over the quads of every
    patch, how far its cells are from square (the first part: 0 when ``n_p / W_p = m_p / H_p``)
    and their sides from ``h`` (relative): square cells of the target size make it 0. It is
    linear in ``k``, so the integer program of the module docstring minimizes it (with the
    T-junctions' side equations). The count
    ``sum_p n_p m_p`` is quadratic in ``k``; a local search from that optimum then moves one or
    two chord integers at a time by up to :data:`MAX_STEP` (keeping the side equations), first
    towards the band ``|count - quads| <= tolerance * quads``, then, inside it, to lower ``f``.

    Parameters
    ----------
    layout : Layout
    arc_length : (A,) array of float
        Embedded arc lengths (:func:`embedded_arc_lengths`).
    quads : int
        Target quad count.
    tolerance : float
        Relative band around ``quads``.

    Returns
    -------
    ChordSizes
        ``edge_length`` is ``h``.

    Raises
    ------
    QuadCountError
        No integers the search reaches (within :data:`MAX_CHORD_FACTOR` of the best fit) give a
        count in the band (a chord whose step moves the count by more than the band): the
        message names the nearest counts under and over it, ``nearest`` holds the nearer one's
        integers.

    Examples
    --------
    >>> cs = sizes_fitted_to_quad_count(emb.layout, embedded_arc_lengths(emb), 3000)
    >>> abs(cs.num_quads - 3000) <= 60
    True
    """
    if not (isinstance(quads, (int, np.integer)) and quads >= 1):
        raise LayoutError(f"target quad count must be a positive integer, got {quads}")
    chords = _Chords(layout)
    WH = patch_side_lengths(layout, arc_length)
    h = float(np.sqrt((WH[:, 0] * WH[:, 1]).sum() / quads))
    k, below, above = _fitted(chords, WH, h, quads, tolerance * quads)
    n = chords.quads(k)
    if abs(n - quads) > tolerance * quads and len(chords.A):
        h, k, below, above = _edge_length_search(
            chords, WH, h, quads, tolerance * quads, (k, below, above)
        )
        n = chords.quads(k)
    if abs(n - quads) > tolerance * quads:
        near = [c for c in (below, above) if c is not None]
        nearest = min(near, key=lambda c: (abs(c[0] - quads), -c[0]))
        raise QuadCountError(
            f"no chord integers within a factor {MAX_CHORD_FACTOR:g} of the best fit give "
            f"{quads} quads within {tolerance:.0%}: the layout's {chords.num} chords move the "
            f"count in coarse steps; nearest counts " + " and ".join(str(c[0]) for c in near),
            *(None if c is None else c[0] for c in (below, above)),
            chords.sizes(nearest[1], arc_length, h, f"nearest to {quads} quads"),
        )
    return chords.sizes(k, arc_length, h, f"fitted to {quads} quads")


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
        :func:`~layoutopt.layout.init.base_complex.layout_from_quad_mesh` of the quad mesh.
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
    chords = _Chords(layout)
    chord, C = chords.chord, chords.num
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
    return chords.sizes(sizes, arc_length, None, "quad mesh")


class _Chords:
    """The chord structure of a quad layout, derived once: each arc's chord, the patches' grids
    as a linear map of the chord integers, and (with T-junctions) the side equations."""

    def __init__(self, layout: Layout):
        self.layout = layout
        self.chord, self.num = arc_chords(layout)
        self.arcs = np.bincount(self.chord, minlength=self.num)
        self.S = patch_side_chords(layout, self.chord, self.num)
        self.A = chord_equations(layout, self.chord, self.num)

    def mean_length(self, arc_length: np.ndarray) -> np.ndarray:
        """(C,) mean embedded length of each chord's arcs."""
        L = _check_lengths(self.layout, arc_length)
        return np.bincount(self.chord, weights=L, minlength=self.num) / self.arcs

    def sizes(
        self,
        sizes: np.ndarray,
        arc_length: np.ndarray | None = None,
        edge_length: float | None = None,
        source: str = "explicit",
    ) -> ChordSizes:
        """Check the chord integers ``sizes`` and build the patch grids (:func:`chord_sizes`)."""
        C = self.num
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
        if self.layout.tjunctions:
            _check_opposite_sides(self.layout, k[self.chord])
        mean = np.full(C, np.nan) if arc_length is None else self.mean_length(arc_length)
        return ChordSizes(self.layout, self.chord, k, self.grids(k), mean, edge_length, source)

    def grids(self, k: np.ndarray) -> np.ndarray:
        """(P, 2) ``(n, m)`` of every patch for the chord integers ``k``."""
        return (self.S @ k).reshape(-1, 2)

    def quads(self, k: np.ndarray) -> int:
        """Quads of the mesh of the chord integers ``k``: ``sum_p n_p m_p``."""
        nm = self.grids(k)
        return int((nm[:, 0] * nm[:, 1]).sum())

    def integers(self, mean: np.ndarray, h: float) -> np.ndarray:
        """(C,) chord integers for the target edge length ``h``: rounding, or with T-junctions
        the integer program of the module docstring."""
        if not len(self.A):
            return _rounded(mean, h)
        identity = sp.identity(self.num, format="csr")
        return _solve(self.A, identity, mean / h, self.arcs.astype(np.float64))


def _fit_rows(S: sp.csr_matrix, wh: np.ndarray) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """The misfit of :func:`sizes_fitted_to_quad_count` as ``sum weight |R k - x|``.

    Parameters
    ----------
    S : (2 P, C) sparse
        :func:`~layoutopt.layout.chords.patch_side_chords`.
    wh : (P, 2) float64
        ``(W_p / h, H_p / h)``: the sides in target edge lengths.

    Returns
    -------
    R : (3 P, C) sparse
        ``P`` aspect rows ``(H_p / h) n_p - (W_p / h) m_p``, then the ``2 P`` rows ``n_p, m_p``.
    x : (3 P,) float64
        ``0`` for the aspect rows, ``W_p / h, H_p / h`` for the others.
    weight : (3 P,) float64
        :data:`ASPECT_WEIGHT` and :data:`SIZE_WEIGHT` times ``H_p / h, W_p / h``.
    """
    P = len(wh)
    n, m = S[0::2], S[1::2]
    aspect = sp.diags(wh[:, 1]) @ n - sp.diags(wh[:, 0]) @ m
    R = sp.vstack([aspect, S]).tocsr()
    x = np.concatenate([np.zeros(P), wh.ravel()])
    weight = np.concatenate([np.full(P, ASPECT_WEIGHT), SIZE_WEIGHT * wh[:, ::-1].ravel()])
    return R, x, weight


def _fitted(
    chords: _Chords, WH: np.ndarray, h: float, quads: int, band: float
) -> tuple[np.ndarray, tuple | None, tuple | None]:
    """The integer program of :func:`sizes_fitted_to_quad_count` at the edge length ``h`` for
    the patch sides ``WH`` ((P, 2) float64), then its local search (:func:`_count_search`)."""
    R, x, weight = _fit_rows(chords.S, WH / h)
    k = _solve(chords.A, R, x, weight)
    return _count_search(chords, k, R, x, weight, quads, band)


def _edge_length_search(
    chords: _Chords,
    WH: np.ndarray,
    h: float,
    quads: int,
    band: float,
    first: tuple[np.ndarray, tuple | None, tuple | None],
) -> tuple[float, np.ndarray, tuple | None, tuple | None]:
    """:func:`_fitted` at other edge lengths, for layouts with T-junctions whose local search
    stopped outside the band.

    A move of the local search must keep every side equation, and each ties four chords, so
    few of the one- and two-chord moves qualify (8 of about 2,700 on a 26-chord layout of the
    generated finger cube, whose search then stopped at 320 quads for 400). The fit is redone at
    target edge lengths ``h'`` bisected on ``log h'`` within ``[h / 2, 2 h]`` (the misfit's
    size part pulls every cell towards ``h'``, so the count falls as ``h'`` grows), until a
    count lands in the band or :data:`EDGE_LENGTH_STEPS` fits are done.

    Parameters
    ----------
    first : tuple
        :func:`_fitted` at ``h``.

    Returns
    -------
    h : float
        The edge length of the integers returned.
    k : (C,) int64
        The integers of the count in the band, or else of the first fit.
    below, above : (int, (C,) int64) or None
        The nearest counts seen under and over the band, over all fits.
    """
    k0, below, above = first
    lo, hi = (h, 2.0 * h) if chords.quads(k0) > quads else (0.5 * h, h)
    for _ in range(EDGE_LENGTH_STEPS):
        mid = float(np.sqrt(lo * hi))
        k, b, a = _fitted(chords, WH, mid, quads, band)
        if b is not None and (below is None or b[0] > below[0]):
            below = b
        if a is not None and (above is None or a[0] < above[0]):
            above = a
        n = chords.quads(k)
        if abs(n - quads) <= band:
            return mid, k, below, above
        lo, hi = (mid, hi) if n > quads else (lo, mid)
    return h, k0, below, above


def _count_search(
    chords: _Chords,
    k: np.ndarray,
    R: sp.csr_matrix,
    x: np.ndarray,
    weight: np.ndarray,
    quads: int,
    band: float,
) -> tuple[np.ndarray, tuple | None, tuple | None]:
    """Local search of :func:`sizes_fitted_to_quad_count` from the chord integers ``k``.

    Every move changes one or two chord integers by ``+-1 .. +-MAX_STEP`` and keeps the side
    equations; its effect on the count and on the misfit ``sum weight |R k - x|`` is evaluated
    for all moves at once from ``S D`` (``D`` the moves), which does not depend on ``k``. A move
    is taken when it lowers ``(count's distance beyond the band, misfit)`` lexicographically.

    No chord leaves ``[k_c / MAX_CHORD_FACTOR, k_c MAX_CHORD_FACTOR]`` (``k`` the start, at
    least one step either way).

    Returns
    -------
    k : (C,) int64
    below, above : (int, (C,) int64) or None
        The nearest counts seen under and over the band and their integers.
    """
    D = _moves(chords.num, chords.A)
    SD = (chords.S @ D.T).tocsr().astype(np.float64)
    dn, dm = SD[0::2], SD[1::2]
    ddnm = np.asarray(dn.multiply(dm).sum(axis=0)).ravel()
    coo = (R @ D.T).tocoo()
    Dc = D.tocoo()
    # Every chord stays within a factor MAX_CHORD_FACTOR of its best fit (at least one step
    # either way): a small chord pumped up to reach the count makes long thin quads.
    lo = np.maximum(1, np.minimum(k - 1, np.floor(k / MAX_CHORD_FACTOR))).astype(np.int64)
    hi = np.maximum(k + 1, np.ceil(k * MAX_CHORD_FACTOR)).astype(np.int64)
    below = above = None
    for _ in range(MAX_MOVES):
        G = (chords.S @ k).astype(np.float64)
        n, m = G[0::2], G[1::2]
        count = float(n @ m)
        counts = count + dn.T @ m + dm.T @ n + ddnm
        r = R @ k - x
        i, j, v = coo.row, coo.col, coo.data
        dmis = np.bincount(
            j, weights=weight[i] * (np.abs(r[i] + v) - np.abs(r[i])), minlength=D.shape[0]
        )
        ok = np.ones(D.shape[0], bool)
        moved = k[Dc.col] + Dc.data
        ok[Dc.row[(moved < lo[Dc.col]) | (moved > hi[Dc.col])]] = False
        for c, move in [(count, None)] + list(zip(counts[ok], np.flatnonzero(ok))):
            step = k if move is None else k + D.getrow(move).toarray().ravel().astype(np.int64)
            if c < quads - band and (below is None or c > below[0]):
                below = (int(round(c)), step)
            if c > quads + band and (above is None or c < above[0]):
                above = (int(round(c)), step)
        excess = np.maximum(np.abs(counts - quads) - band, 0.0)
        excess[~ok] = np.inf
        now = max(abs(count - quads) - band, 0.0)
        best = int(np.lexsort((dmis, excess))[0])
        if excess[best] < now or (excess[best] == now and dmis[best] < -1e-12):
            k = k + D.getrow(best).toarray().ravel().astype(np.int64)
        else:
            break
    return k, below, above


def _moves(C: int, A: np.ndarray) -> sp.csr_matrix:
    """(M, C) the moves of :func:`_count_search`: one or two chord integers changed by ``+-1 ..
    +-MAX_STEP``, those that keep ``A k = 0``."""
    steps = np.array([s for s in range(-MAX_STEP, MAX_STEP + 1) if s], dtype=np.int64)
    r = C * len(steps)
    rows, cols, vals = np.arange(r), np.repeat(np.arange(C), len(steps)), np.tile(steps, C)
    ii, jj = np.triu_indices(C, 1)
    sa, sb = np.meshgrid(steps, steps, indexing="ij")
    sa, sb = sa.ravel(), sb.ravel()
    npair = len(ii) * len(sa)
    pr = r + np.arange(npair)
    pi = np.repeat(ii, len(sa))
    pj = np.repeat(jj, len(sa))
    rows = np.concatenate([rows, pr, pr])
    cols = np.concatenate([cols, pi, pj])
    vals = np.concatenate([vals, np.tile(sa, len(ii)), np.tile(sb, len(ii))])
    D = sp.csr_matrix((vals, (rows, cols)), shape=(r + npair, C), dtype=np.int64)
    if len(A):
        D = D[np.flatnonzero(~np.abs(sp.csr_matrix(A) @ D.T).toarray().any(axis=0))]
    return D


def _solve(A: np.ndarray, R: sp.spmatrix, x: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``argmin sum_r weight_r |(R k)_r - x_r|`` over integers ``k >= 1`` with ``A k = 0``.

    Parameters
    ----------
    A : (e, C) int array
        Side equations (:func:`~layoutopt.layout.chords.chord_equations`), possibly empty.
    R : (r, C) sparse matrix
        The fitted quantities as linear maps of the chord integers: the identity (each chord's
        integer) or :func:`~layoutopt.layout.chords.patch_side_chords` (each patch's grid).
    x : (r,) float64
        Their targets.
    weight : (r,) float64

    Variables ``(k, d)``, ``d_r >= |(R k)_r - x_r|`` by the two inequalities ``R k - d <= x`` and
    ``R k + d >= x``.
    """
    C, r = R.shape[1], R.shape[0]
    R = sp.csr_matrix(R, dtype=np.float64)
    I = sp.identity(r, format="csr")
    constraints = [
        LinearConstraint(sp.hstack([R, -I]), -np.inf, x),
        LinearConstraint(sp.hstack([R, I]), x, np.inf),
    ]
    if len(A):
        constraints.append(
            LinearConstraint(sp.hstack([sp.csr_matrix(A), sp.csr_matrix((len(A), r))]), 0, 0)
        )
    res = milp(
        np.concatenate([np.zeros(C), weight]),
        integrality=np.concatenate([np.ones(C), np.zeros(r)]),
        bounds=Bounds(np.concatenate([np.ones(C), np.zeros(r)]), np.inf),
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


def side_arc_counts(sizes: ChordSizes) -> list[list[list[int]]]:
    """Per patch and side (:attr:`Layout.patch_sides` order) the quads of each arc along it.

    What carries chord integers to another embedding of the same layout with T-junctions
    (:func:`sizes_from_side_counts`), where the patch grids alone do not fix the arcs of a side.
    """
    k = sizes.arc_size
    return [[[int(k[a]) for a, _ in side] for side in sides] for sides in sizes.layout.patch_sides]


def sizes_from_side_counts(
    layout: Layout,
    side_counts: list[list[list[int]]],
    edge_length: float | None = None,
    source: str = "side counts",
) -> ChordSizes:
    """Chord integers that give the arcs of every patch side the quads of ``side_counts``.

    Embeddings of one layout may number their nodes and arcs differently (resampling adds and
    removes samples), but keep its patches, each patch's first side and the corners and
    T-junctions along each side (:func:`~layoutopt.embedding.resample.resample`), so the
    counts per side, arc by arc, name the same arcs in both.

    Parameters
    ----------
    layout : Layout
    side_counts : list of list of list of int
        Per patch and side the quads of each of its arcs, in order (:func:`side_arc_counts`).
    edge_length : float, optional
    source : str

    Raises
    ------
    LayoutError
        The patches, the sides or their arcs differ in number, or two counts of one chord of
        ``layout`` disagree (not the same layout).
    """
    try:
        side_counts = [[[int(k) for k in side] for side in sides] for sides in side_counts]
    except (TypeError, ValueError):
        raise LayoutError("side counts must be integers per arc, per side, per patch") from None
    chords = _Chords(layout)
    sides = layout.patch_sides
    if len(side_counts) != len(sides):
        raise LayoutError(
            f"patch grids are for {len(side_counts)} patches, the layout has {len(sides)}: "
            "not the same layout"
        )
    arcs, counts = [], []
    for p, (mine, theirs) in enumerate(zip(sides, side_counts)):
        if [len(s) for s in mine] != [len(s) for s in theirs]:
            raise LayoutError(
                f"patch {p}: its sides have other numbers of arcs: not the same layout"
            )
        for side, k in zip(mine, theirs):
            arcs += [a for a, _ in side]
            counts += list(k)
    arc, k = np.array(arcs, dtype=np.int64), np.array(counts, dtype=np.int64)
    per_chord = np.zeros(chords.num, dtype=np.int64)
    per_chord[chords.chord[arc]] = k
    if (per_chord[chords.chord[arc]] != k).any():
        a = int(arc[np.flatnonzero(per_chord[chords.chord[arc]] != k)[0]])
        raise LayoutError(
            f"arc {a}: its grid size differs along chord {chords.chord[a]} of the layout: "
            "not the same layout"
        )
    return chords.sizes(per_chord, edge_length=edge_length, source=source)


def sizes_from_patch_grids(
    layout: Layout,
    patch_size: np.ndarray,
    edge_length: float | None = None,
    source: str = "patch grids",
) -> ChordSizes:
    """Chord integers that give every patch the grid ``patch_size[p] = (n, m)``.

    What carries one extraction's integers to another embedding of the same layout
    (:func:`sizes_from_side_counts`, every side one arc).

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
    nm = np.asarray(patch_size, dtype=np.int64)
    if nm.shape != (layout.num_patches, 2):
        raise LayoutError(
            f"patch grids are for {len(nm)} patches, the layout has {layout.num_patches}: "
            "not the same layout"
        )
    counts = [[[int(n)], [int(m)], [int(n)], [int(m)]] for n, m in nm]
    return sizes_from_side_counts(layout, counts, edge_length, source)
