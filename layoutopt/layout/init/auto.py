"""Automatic coarse quad layouts that keep a surface's features: a fine QuadriFlow mesh simplified.

A coarse QuadriFlow mesh bridges features thinner than its quads (the bunny's ears end up inside
single patches), while a fine one follows the surface but is far too fine for a layout, and its
base complex is degenerate. :func:`auto_layout` starts from a fine QuadriFlow mesh (about 1,500
quads) and simplifies it greedily (:class:`~layoutopt.layout.init.auto_simplify.Simplifier`), in
the spirit of Daniels et al. 2008 ("Quadrilateral mesh simplification") and Tarini et al. 2010
("Practical quad mesh simplification"), with the local operations of
:mod:`layoutopt.layout.init.quadops`:

* **Collapses.** Polychord collapses (a ring of quads goes, its two sides merge, no valence
  changes) where a ring allows one, diagonal collapses (one quad goes, two opposite corners
  merge, at the centroid of their new neighbours or at the diagonal's midpoint, projected onto
  the surface) everywhere else. A fine field-aligned mesh has few polychords, and nearly all of
  its quads lie on one or two long self-intersecting ones, which cannot collapse
  (``docs/measurements.md``): diagonal collapses do most of the work, polychords the
  short rings around thin parts.
* **Order.** The cheapest candidate goes first, the cost being the length of what disappears
  times factors for regularity and deviation (:mod:`~layoutopt.layout.init.auto_costs`).
* **Deviation bound.** The largest distance from a surface vertex to the cage stays within
  ``max_deviation`` of the bounding-box diagonal, tracked per surface vertex as an upper bound
  (:mod:`~layoutopt.layout.init.auto_deviation`): the exact deviation of the whole cage costs
  milliseconds per evaluation, the local test a fraction of that, and testing every candidate
  exactly gives the same layouts several times slower (``docs/measurements.md``).
* **Shape.** Changed quads must be convex, face the surface, and their edges must project onto
  the surface as one curve (:mod:`~layoutopt.layout.init.auto_shape`). Without these, cage edges
  cut through fingers or across an ear's rims and their projected arcs cross.
* **Cleanup and smoothing.** A vertex of valence 2 (an arc sample between two patches that would
  then have three corners each) is dissolved by the operation that creates it, its two quads
  merged. After each round of collapses (20% of the quads), edges are rotated where that lowers
  ``sum (valence - 4)^2`` without lengthening them much, and vertices are relaxed towards their
  neighbours in the tangent plane; moves that break the bound or the shape tests are undone.
* **Validity.** The fine mesh has a few quads that fail these tests (a few percent at most,
  ``docs/measurements.md``); they are collapsed first, since their detouring arcs cross
  the arcs around once those have grown long. Whether the result's initial
  embedding is valid is decided later in the data flow
  (:func:`layoutopt.start.validate.cage_conflicts`); given as ``check``, it names the edge to
  blame where arcs cross, and the simplification resumes from the last round before the edges
  around it grew longer than half its length, with them capped there.

With feature curves (``features``, issue 22) QuadriFlow preserves sharp edges and the
simplification keeps the cage's edges on the curves and a corner at each feature corner
(:mod:`~layoutopt.layout.init.auto_creases`), so the layout's arcs there are crease polylines
for the embedding's crease constraints. Without them, or on a surface without creases, nothing
changes.

The result is a closed pure-quad cage with the surface's genus (collapses keep ``V - E + F``),
each quad a patch and each vertex a corner (valence >= 3), in the coordinates of ``V``. With
``local_chords``, pairs of its quads are then merged into 2 x 1 patches with T-junctions where
that splits its global chords into local ones
(:func:`~layoutopt.layout.init.auto_tjunctions.localize_chords`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.cage import cage_deviation, check_cage
from layoutopt.layout.init.auto_costs import CostWeights
from layoutopt.layout.init.auto_creases import CreaseRules
from layoutopt.layout.init.auto_simplify import Simplifier
from layoutopt.layout.init.auto_tjunctions import localize_chords
from layoutopt.layout.init.quadriflow import quadriflow_quads
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.surface.features import FeatureCurves
from layoutopt.surface.mesh import TriMesh

#: Bound on the surface-to-cage distance, relative to the bounding-box diagonal, when the
#: caller gives none.
DEFAULT_MAX_DEVIATION = 0.05

#: Patch count aimed at when the caller gives none. The deviation bound alone would let flat
#: regions grow without limit while features keep small patches.
DEFAULT_PATCHES = 150

#: Fewest patches one may ask for (a cube's six).
MIN_PATCHES = 6

#: QuadriFlow runs (seeds ``seed, seed + 1, ...``) tried for the fine mesh.
MAX_QUADRIFLOW_RUNS = 4

#: Doublings of the fine quad count tried when no fine mesh keeps within the bound.
MAX_FINE_DOUBLINGS = 2

#: A fine mesh is taken at once when it deviates at most this fraction of the bound.
FINE_DEVIATION = 0.8

#: Reruns with capped edge lengths after a result fails the caller's ``check``.
MAX_REPAIRS = 3

#: A repair caps the edges within ``CAP_REACH`` times the length of a crossing edge from its
#: midpoint to ``CAP_FRACTION`` times that length.
CAP_REACH = 1.0
CAP_FRACTION = 0.5


@dataclass
class AutoLayout:
    """A coarse quad layout from :func:`auto_layout`.

    Attributes
    ----------
    Vc : (k, 3) float64
        Corners (and T-junctions), in the coordinates of the surface given.
    polygons : list of list of int
        Quads (patches), counter-clockwise seen from outside like the surface's faces; with
        ``local_chords`` also hexagons, pairs of quads merged.
    deviation : float
        ``cage_deviation`` of the quads: the largest surface-to-cage distance relative to the
        bounding-box diagonal (a merged patch covers its two quads).
    num_patches : int
        Number of patches.
    irregular_valence : dict
        ``{valence: count}`` of the quads' vertices whose valence is not 4 (before merging).
    reached : bool
        Whether the patch count aimed at was reached.
    counts : dict
        ``fine_quads``, ``start_quads`` (after removing QuadriFlow's doublets), and the
        operations done (repairs' reruns included): ``polychord_collapses``,
        ``diagonal_collapses``, ``doublets``, ``rotations``, ``refused`` (per reason);
        ``repairs`` (reruns after a failed ``check``),
        ``caps`` (edge-length caps they set), ``bound_gap`` (the most the tracked
        per-vertex bounds exceeded the exact deviation at a refresh, relative to the diagonal),
        ``max_deviation`` (the bound used), ``seconds`` (``quadriflow``, ``simplify``,
        ``check``); with ``local_chords`` also ``merged`` (pairs merged), ``chords`` and
        ``largest_chord`` (arcs of the largest), each as ``[before, after]``; with feature
        curves also ``crease_removals``, ``refused["crease"]``, ``feature_corners`` (of the
        surface), ``corners_found`` (by the fine mesh) and ``corners_kept`` (by the result).
    tjunctions : dict of int to int
        ``{node: patch}``: the T-junctions of the merged patches (empty without
        ``local_chords``).
    """

    Vc: np.ndarray
    polygons: list[list[int]]
    deviation: float
    num_patches: int
    irregular_valence: dict[int, int]
    reached: bool
    counts: dict = field(default_factory=dict)
    tjunctions: dict[int, int] = field(default_factory=dict)


def auto_layout(
    V: np.ndarray,
    F: np.ndarray,
    patches: int | None = None,
    max_deviation: float | None = None,
    seed: int = 0,
    fine_quads: int | None = None,
    weights: CostWeights | None = None,
    check: Callable[[np.ndarray, list[list[int]]], tuple[np.ndarray, str] | None] | None = None,
    exact_deviation: bool = False,
    local_chords: bool = False,
    name: str = "mesh",
    features: FeatureCurves | None = None,
) -> AutoLayout:
    """A coarse pure-quad layout that keeps the surface's features (see the module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
        Surface vertices (a closed surface).
    F : (m, 3) array of int
        Surface triangles, oriented outward.
    patches : int, optional
        Approximate patch count wanted (default :data:`DEFAULT_PATCHES`): the simplification
        stops there, or above it when no collapse keeps the deviation within the bound (then
        ``reached`` is false).
    max_deviation : float, optional
        Bound on the largest surface-to-cage distance relative to the bounding-box diagonal;
        :data:`DEFAULT_MAX_DEVIATION` when not given.
    seed : int
        QuadriFlow seed of the fine mesh.
    fine_quads : int, optional
        Quad count asked of QuadriFlow; by default the larger of 1,500 and six times
        ``patches``.
    weights : CostWeights, optional
        Collapse-cost weights.
    check : callable, optional
        ``check(Vc, polygons)`` tests a result in a way this stage cannot (whether the initial
        embedding is valid: :func:`layoutopt.start.validate.cage_conflicts`); it returns
        ``None`` when the result passes, else the cage vertices where it fails and a reason.
        The simplification is then run again from the same fine mesh with the edges near
        the failing edges capped at :data:`CAP_FRACTION` of their length, up to
        :data:`MAX_REPAIRS` times.
    exact_deviation : bool
        Test every candidate with the exact :func:`~layoutopt.layout.cage.cage_deviation` of
        the whole cage instead of the local bound (several times slower; for measurements,
        ``benchmarks/bench_init.py``, ``docs/measurements.md``).
    local_chords : bool
        Merge pairs of quads into 2 x 1 patches with T-junctions where that makes the chords
        local (:func:`~layoutopt.layout.init.auto_tjunctions.localize_chords`): the quad
        extraction can then give a long and a short patch different resolutions. Each merge
        leaves one patch fewer than the simplification's.
    name : str
        Shown in error messages.
    features : FeatureCurves, optional
        Feature curves of the surface (:func:`~layoutopt.surface.features.detect_features`)
        for the cage to follow (module docstring); ``None`` or none found: the plain layout.

    Returns
    -------
    AutoLayout

    Raises
    ------
    LayoutError
        ``patches`` below :data:`MIN_PATCHES`, a non-positive ``max_deviation``, a surface with
        boundary, QuadriFlow failing, a fine mesh already farther from the surface than the
        bound, or a result that ``check`` still refuses after the repairs.

    Examples
    --------
    >>> from layoutopt.surface.shapes import builtin
    >>> V, F = builtin("bunny", faces=6000)
    >>> lay = auto_layout(V, F, patches=150)
    >>> lay.num_patches <= 150, lay.deviation <= 0.05, all(len(p) == 4 for p in lay.polygons)
    (True, True, True)
    """
    if patches is not None and patches < MIN_PATCHES:
        raise LayoutError(f"{name}: patches must be at least {MIN_PATCHES}, got {patches}")
    bound = DEFAULT_MAX_DEVIATION if max_deviation is None else float(max_deviation)
    if not np.isfinite(bound) or bound <= 0:
        raise LayoutError(f"{name}: max_deviation must be positive, got {max_deviation}")
    mesh = TriMesh(V, F, name=name)
    if mesh.boundary_loops:
        raise LayoutError(f"{name}: auto_layout needs a closed surface, this one has boundary")
    target = DEFAULT_PATCHES if patches is None else int(patches)
    fine = fine_quads if fine_quads is not None else max(1500, 6 * target)
    sharp = features is not None and features.num_edges > 0
    t0 = time.perf_counter()
    Xq, Q = _fine_mesh(mesh, fine, bound, seed, name, sharp)
    t1 = time.perf_counter()
    rules = CreaseRules(mesh, features, Xq, Q) if sharp else None
    simp = Simplifier(mesh, Xq, Q, bound, weights or CostWeights(), exact_deviation, name, rules)
    simp.run(target)
    Vc, Qc, repair, t_check = _repair_until_checked(simp, check, target, name)
    t2 = time.perf_counter()
    polygons = Qc.tolist()
    deviation = cage_deviation(mesh.V, mesh.F, Vc, polygons)
    qm = QuadMesh(Vc, Qc, name=f"{name}: auto layout")
    tjunctions: dict[int, int] = {}
    local = {}
    if local_chords:
        merge = localize_chords(Vc, polygons)
        polygons, tjunctions = merge.polygons, merge.tjunctions
        local = {
            "merged": len(merge.merged),
            "chords": list(merge.chords),
            "largest_chord": list(merge.largest),
        }
    check_cage(Vc, polygons, genus=mesh.genus, name=f"{name}: auto layout")
    counts = {
        "fine_quads": len(Q),
        **simp.counts,
        "repairs": repair,
        "caps": len(simp.caps),
        "max_deviation": bound,
        "seconds": {"quadriflow": t1 - t0, "simplify": t2 - t1 - t_check, "check": t_check},
        **local,
    }
    if rules is not None:
        counts["feature_corners"] = len(features.corners)
        counts["corners_found"] = rules.corners_found
        counts["corners_kept"] = rules.corners_kept(simp.em)
    return AutoLayout(
        Vc=Vc,
        polygons=polygons,
        deviation=deviation,
        num_patches=len(polygons),
        irregular_valence=qm.valence_histogram(),
        reached=len(Qc) <= target,
        counts=counts,
        tjunctions=tjunctions,
    )


def _fine_mesh(
    mesh: TriMesh, quads: int, bound: float, seed: int, name: str, sharp: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """A fine QuadriFlow mesh within the deviation bound (with ``sharp``, its preserve-sharp
    flag on).

    Other seeds are tried when a run fails or deviates more than :data:`FINE_DEVIATION` of the
    bound (QuadriFlow sometimes cuts a thin feature even at fine resolutions); the closest run
    is taken when it is within the bound. When no run at ``quads`` is, the quad count doubles
    (up to :data:`MAX_FINE_DOUBLINGS` times): a thin feature a few edges around can be lost at
    one resolution and kept at the next, and which one depends on the input triangulation's
    small differences (two installations of pymeshlab remesh the same input to 1,880 and 1,896
    faces, see ``docs/measurements.md``), so the layout must not hinge on that resolution.
    """
    reason, best = "", None
    for doubling in range(MAX_FINE_DOUBLINGS + 1):
        count = quads * 2**doubling
        for run in range(MAX_QUADRIFLOW_RUNS):
            try:
                Xq, polygons = quadriflow_quads(mesh, count, seed + run, name, sharp)
            except LayoutError as exc:
                reason = str(exc)
                continue
            dev = cage_deviation(mesh.V, mesh.F, Xq, polygons)
            if best is None or dev < best[0]:
                best = (dev, Xq, np.asarray(polygons, dtype=np.int64))
            if dev <= FINE_DEVIATION * bound:
                break
        if best is not None and best[0] <= bound:
            return best[1], best[2]
    if best is None:
        raise LayoutError(f"{reason} (after {MAX_QUADRIFLOW_RUNS} QuadriFlow runs per resolution)")
    raise LayoutError(
        f"{name}: the fine QuadriFlow mesh ({len(best[2])} quads, the closest of up to "
        f"{quads * 2**MAX_FINE_DOUBLINGS} asked for) already deviates {best[0]:.4f} of the "
        f"diagonal from the surface, more than max_deviation {bound:g}; ask for a larger bound "
        f"or more fine quads"
    )


def _repair_until_checked(
    simp: Simplifier, check: Callable | None, target: int, name: str
) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Rerun ``simp`` with edge-length caps (:func:`_caps`) until its result passes ``check``.

    Returns
    -------
    Vc : (k, 3) float64
        Cage vertices.
    Qc : (q, 4) int64
        Its quads.
    repairs : int
        Reruns done.
    seconds : float
        Time spent in ``check``.

    Raises
    ------
    LayoutError
        ``check`` still refuses after :data:`MAX_REPAIRS` reruns, or names no vertex to cap.
    """
    t_check = 0.0
    for repair in range(MAX_REPAIRS + 1):
        Vc, Qc = simp.result()
        t = time.perf_counter()
        failure = None if check is None else check(Vc, Qc.tolist())
        t_check += time.perf_counter() - t
        if failure is None:
            break
        where, reason = failure
        if repair == MAX_REPAIRS or not len(where):
            raise LayoutError(f"{name}: auto layout refused after {repair} repair(s): {reason}")
        simp.repair(_caps(Vc, Qc, where), target)
    return Vc, Qc, repair, t_check


def _caps(Vc: np.ndarray, Qc: np.ndarray, where: np.ndarray) -> np.ndarray:
    """Edge-length caps around the cage edges between the vertices ``where`` (those of the
    segments that crossed; every edge at them when none joins two): per edge its midpoint,
    the reach ``CAP_REACH`` times its length and the cap ``CAP_FRACTION`` times it."""
    E = np.concatenate([Qc[:, [0, 1]], Qc[:, [1, 2]], Qc[:, [2, 3]], Qc[:, [3, 0]]])
    E = np.unique(np.sort(E, axis=1), axis=0)
    inside = np.isin(E, np.asarray(where, dtype=np.int64))
    pick = inside.all(axis=1) if inside.all(axis=1).any() else inside.any(axis=1)
    A, B = Vc[E[pick, 0]], Vc[E[pick, 1]]
    L = np.linalg.norm(A - B, axis=1)
    return np.column_stack([0.5 * (A + B), CAP_REACH * L, CAP_FRACTION * L])
