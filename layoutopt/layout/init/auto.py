"""Automatic coarse quad layouts that keep a surface's features: a fine QuadriFlow mesh simplified.

A coarse QuadriFlow mesh bridges features thinner than its quads (the bunny's ears end up inside
single patches), while a fine one follows the surface but is far too fine for a layout, and its
base complex is degenerate. :func:`auto_layout` starts from a fine QuadriFlow mesh (about 1,500
quads) and simplifies it greedily, in the spirit of Daniels et al. 2008 ("Quadrilateral mesh
simplification") and Tarini et al. 2010 ("Practical quad mesh simplification"), with the local
operations of :mod:`layoutopt.layout.init.quadops`:

* **Collapses.** Polychord collapses (a ring of quads goes, its two sides merge, no valence
  changes) where a ring allows one, diagonal collapses (one quad goes, two opposite corners
  merge, at the centroid of their new neighbours or at the diagonal's midpoint, projected onto
  the surface) everywhere else. A fine field-aligned mesh has few polychords, and nearly all of
  its quads lie on one or two long self-intersecting ones, which cannot collapse (QuadriFlow at
  2,000 quads: 2 to 4 polychords on the bunny, spot, kitten, bob and hand, none of the long ones
  simple): diagonal collapses do most of the work, polychords the short rings around thin parts.
* **Order.** The cheapest candidate goes first. The cost is the length of what disappears (the
  diagonal, or sqrt 2 times the ring's mean width), so the smallest quads go first and sizes stay
  uniform, times factors for the regularity of the result (the change of ``sum |valence - 4|``
  over the vertices involved, the edge-length ratio of the quads around the merged vertices) and
  for the deviation it brings (:class:`CostWeights`); the cost without the deviation factor is a
  lower bound, so candidates are queued by it and completed when they come up (lazy greedy).
* **Deviation bound.** The largest distance from a surface vertex to the cage (quads
  fan-triangulated, as :func:`~layoutopt.layout.cage.cage_deviation` measures it) stays within
  ``max_deviation`` of the bounding-box diagonal. Every surface vertex keeps its distance to one
  *owner* quad, an upper bound of its distance to the cage; a collapse recomputes it only for the
  vertices owned by the quads it changes, against the changed quads and their neighbours, and is
  refused when one passes the bound. All bounds stay within it, so the cage does; owners are
  refreshed exactly after each round. Measured (``benchmarks/bench_init.py --exact``, bunny,
  spot, kitten, bob, bob_small, hand): one exact evaluation costs 4 to 15 ms on the fine meshes
  (33 ms on the 16k-face hand), the local test a fraction of a millisecond; testing every
  candidate exactly made the runs 3 to 10 times slower and gave the same layouts (patches and
  deviations identical), and the tracked bounds were at most 0.008 of the diagonal above the
  exact distances.
* **Shape.** Changed quads must be convex with corners of at most :data:`MAX_CORNER_ANGLE`
  seen along their normal and face the surface at every corner, and every changed edge must
  project onto the surface as one curve: its midpoint near the surface (:data:`MAX_SAG`) and,
  between surface parts facing apart, no jump from one side of a thin feature to the other
  (:data:`JUMP_COS`). Without these, cage edges cut through fingers or across an ear's rims and
  their projected arcs cross.
* **Cleanup and smoothing.** A vertex of valence 2 (an arc sample between two patches that would
  then have three corners each) is dissolved by the operation that creates it, its two quads
  merged. After each round of collapses (20% of the quads), edges are rotated where that lowers
  ``sum (valence - 4)^2`` without lengthening them much, and vertices are relaxed towards their
  neighbours in the tangent plane; moves that break the bound or the shape tests are undone.
* **Validity.** The fine mesh has a few quads that fail these tests (QuadriFlow at 1,500 quads on
  the bunny, spot and hand: 13 to 35 of 1,200 to 1,600); they are collapsed first, since their
  detouring arcs cross the arcs around once those have grown long. Whether the result's initial embedding is valid is decided
  later in the data flow (:func:`layoutopt.overlay.validate.cage_conflicts`); given as
  ``check``, it names the edge to blame where arcs cross, and the simplification resumes from
  the last round before the edges around it grew longer than half its length, with them capped
  there.

The result is a closed pure-quad cage with the surface's genus (collapses keep ``V - E + F``),
each quad a patch and each vertex a corner (valence >= 3), in the coordinates of ``V``.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from layoutopt.errors import LayoutError
from layoutopt.layout.cage import cage_deviation, check_cage
from layoutopt.layout.init._auto_kernels import (
    interpolated_normals,
    misshapen_quads,
    points_to_quads,
)
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.layout.init.quadriflow import quadriflow_quads
from layoutopt.layout.quadmesh import QuadMesh
from layoutopt.surface.mesh import TriMesh

#: Bound on the surface-to-cage distance, relative to the bounding-box diagonal, when the
#: caller gives none.
DEFAULT_MAX_DEVIATION = 0.05

#: Patch count aimed at when the caller gives none. The deviation bound alone would let flat
#: regions grow without limit while features keep small patches.
DEFAULT_PATCHES = 150

#: Fewest patches one may ask for (a cube's six).
MIN_PATCHES = 6

#: Widest corner angle (degrees) a collapse, rotation or smoothing move may leave in a quad it
#: changes; wider ones, and reflex or folded corners, make the projected arcs cross.
MAX_CORNER_ANGLE = 160.0

#: Smallest cosine between a corner's surface normal and its quad's normal in a changed quad.
MIN_NORMAL_COS = -0.3

#: Tests of every edge an operation changes, whose projection onto the surface must be one
#: unambiguous curve: its midpoint at most ``MAX_SAG`` times its length from the surface (a
#: cylinder's chord passes at about 106 degrees of arc: a chord through a finger fails), and,
#: when its ends' normals have a cosine below ``SUSPECT_COS``, no two consecutive of
#: ``EDGE_SAMPLES`` points along it projecting to normals with a cosine below ``JUMP_COS``
#: (an edge across a feature thinner than it, between an ear's two rims).
MAX_SAG = 0.25
SUSPECT_COS = 0.5
EDGE_SAMPLES = 7
JUMP_COS = -0.2

#: Each round of collapses keeps this fraction of the quads; rotations and smoothing follow.
ROUND_KEEP = 0.8

#: Cost factor of collapsing a quad that fails the shape tests (they go first).
DEFECT_PRIORITY = 0.01

#: A candidate refused this many times in a round is not tried again in it.
MAX_TRIES = 2

#: QuadriFlow runs (seeds ``seed, seed + 1, ...``) tried for the fine mesh.
MAX_QUADRIFLOW_RUNS = 4

#: A fine mesh is taken at once when it deviates at most this fraction of the bound.
FINE_DEVIATION = 0.8

#: Reruns with capped edge lengths after a result fails the caller's ``check``.
MAX_REPAIRS = 3

#: A repair caps the edges within ``CAP_REACH`` times the length of a crossing edge from its
#: midpoint to ``CAP_FRACTION`` times that length.
CAP_REACH = 1.0
CAP_FRACTION = 0.5


@dataclass
class CostWeights:
    """Weights of the collapse cost ``length * irregularity * aspect * deviation``.

    Attributes
    ----------
    irregularity : float
        Factor ``max(floor, 1 + irregularity * dI)`` with ``dI`` the change of
        ``sum |valence - 4|`` over the vertices involved.
    floor : float
        Smallest irregularity factor.
    aspect : float
        Factor ``1 + aspect * log(r)`` with ``r`` the largest edge-length ratio (longest over
        shortest edge) of the quads around the merged vertices afterwards.
    deviation : float
        Factor ``1 + deviation * (d / bound)^2`` with ``d`` the largest surface-to-cage
        distance of the vertices whose distance the collapse changes.
    """

    irregularity: float = 0.25
    floor: float = 0.2
    aspect: float = 1.0
    deviation: float = 1.0


@dataclass
class AutoLayout:
    """A coarse quad layout from :func:`auto_layout`.

    Attributes
    ----------
    Vc : (k, 3) float64
        Corners, in the coordinates of the surface given.
    polys : list of list of int
        Quads (patches), counter-clockwise seen from outside like the surface's faces.
    deviation : float
        ``cage_deviation`` of the result: the largest surface-to-cage distance relative to the
        bounding-box diagonal.
    patches : int
        Number of patches.
    irregular_valence : dict
        ``{valence: count}`` of the corners whose valence is not 4.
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
        ``check``).
    """

    Vc: np.ndarray
    polys: list[list[int]]
    deviation: float
    patches: int
    irregular_valence: dict[int, int]
    reached: bool
    counts: dict = field(default_factory=dict)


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
    name: str = "mesh",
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
        ``check(Vc, polys)`` tests a result in a way this stage cannot (whether the initial
        embedding is valid: :func:`layoutopt.overlay.validate.cage_conflicts`); it returns
        ``None`` when the result passes, else the cage vertices where it fails and a reason.
        The simplification is then run again from the same fine mesh with the edges near
        the failing edges capped at :data:`CAP_FRACTION` of their length, up to
        :data:`MAX_REPAIRS` times.
    exact_deviation : bool
        Test every candidate with the exact :func:`~layoutopt.layout.cage.cage_deviation` of
        the whole cage instead of the local bound (tens of times slower; for measurements,
        ``benchmarks/bench_init.py``).
    name : str
        Shown in error messages.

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
    >>> lay.patches <= 150, lay.deviation <= 0.05, all(len(p) == 4 for p in lay.polys)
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
    t0 = time.perf_counter()
    Xq, Q = _fine_mesh(mesh, fine, bound, seed, name)
    t1 = time.perf_counter()
    simp = _Simplifier(mesh, Xq, Q, bound, weights or CostWeights(), exact_deviation, name)
    simp.run(target)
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
    t2 = time.perf_counter()
    polys = Qc.tolist()
    check_cage(Vc, polys, genus=mesh.genus, name=f"{name}: auto layout")
    qm = QuadMesh(Vc, Qc, name=f"{name}: auto layout")
    counts = {
        "fine_quads": len(Q),
        **simp.counts,
        "repairs": repair,
        "caps": len(simp.caps),
        "max_deviation": bound,
        "seconds": {"quadriflow": t1 - t0, "simplify": t2 - t1 - t_check, "check": t_check},
    }
    return AutoLayout(
        Vc=Vc,
        polys=polys,
        deviation=cage_deviation(mesh.V, mesh.F, Vc, polys),
        patches=len(polys),
        irregular_valence=qm.valence_histogram(),
        reached=len(polys) <= target,
        counts=counts,
    )


def _fine_mesh(
    mesh: TriMesh, quads: int, bound: float, seed: int, name: str
) -> tuple[np.ndarray, np.ndarray]:
    """A fine QuadriFlow mesh well within the deviation bound; other seeds when a run fails or
    deviates more than :data:`FINE_DEVIATION` of the bound (QuadriFlow sometimes cuts a thin
    feature even at fine resolutions), the closest run when none does."""
    reason, best = "", None
    for run in range(MAX_QUADRIFLOW_RUNS):
        try:
            Xq, polys = quadriflow_quads(mesh, quads, seed + run, name)
        except LayoutError as exc:
            reason = str(exc)
            continue
        dev = cage_deviation(mesh.V, mesh.F, Xq, polys)
        if best is None or dev < best[0]:
            best = (dev, Xq, np.asarray(polys, dtype=np.int64))
        if dev <= FINE_DEVIATION * bound:
            break
    if best is None:
        raise LayoutError(f"{reason} (after {MAX_QUADRIFLOW_RUNS} QuadriFlow runs)")
    if best[0] > bound:
        raise LayoutError(
            f"{name}: the fine QuadriFlow mesh ({len(best[2])} quads) already deviates "
            f"{best[0]:.4f} of the diagonal from the surface, more than max_deviation {bound:g}; "
            f"ask for a larger bound or more fine quads"
        )
    return best[1], best[2]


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


def _irr(valence: np.ndarray) -> np.ndarray:
    """Irregularity ``|valence - 4|``; a valence-2 vertex is dissolved, so it counts as none."""
    return np.where(valence == 2, 0, np.abs(valence - 4))


class _Simplifier:
    """The greedy simplification of one fine quad mesh (see the module docstring)."""

    def __init__(
        self,
        mesh: TriMesh,
        Xq: np.ndarray,
        Q: np.ndarray,
        bound: float,
        weights: CostWeights,
        exact: bool,
        name: str,
    ):
        import igl

        self.mesh, self.name, self.w, self.exact = mesh, name, weights, exact
        self.P = np.ascontiguousarray(mesh.V)
        self.diag = float(np.linalg.norm(mesh.V.max(axis=0) - mesh.V.min(axis=0)))
        self.bound = bound * self.diag
        self.tree = igl.AABB()
        self.tree.init(mesh.V, mesh.F)
        vn = np.zeros_like(mesh.V)
        for k in range(3):
            np.add.at(vn, mesh.F[:, k], mesh.face_normals_unnormalized)
        self.vertex_normals = vn / np.linalg.norm(vn, axis=1, keepdims=True)
        self.em = EditableQuadMesh(Xq, Q, self.project(Xq)[1])
        self.caps = np.zeros((0, 5))  # rows: centre (3), reach, largest edge length
        self.snapshots: list[tuple] = []
        self.vver = [0] * len(self.em.X)
        self.counts = {
            "polychord_collapses": 0,
            "diagonal_collapses": 0,
            "doublets": 0,
            "rotations": 0,
            "refused": {"topology": 0, "capped": 0, "shape": 0, "deviation": 0},
            "bound_gap": 0.0,
        }
        n_before = self.em.num_quads
        self.em.begin()
        if not self.em.remove_doublets(set(range(len(self.em.X)))):
            raise LayoutError(f"{name}: fine QuadriFlow mesh has a doublet that cannot be removed")
        self.em.commit()
        self.counts["doublets"] += n_before - self.em.num_quads
        # Quads of the fine mesh that fail the shape tests (a few, e.g. an edge whose straight
        # segment passes closer to another part of the surface) are collapsed first: their
        # projected arcs detour, and cross the arcs around once those have grown long. The
        # operations check what they change, so no new ones appear.
        alive = self.em.alive_quads()
        self.defective = set(np.array(alive)[self.misshapen(alive, range(len(self.em.X)))].tolist())
        self.refresh()

    # ------------------------------------------------------------------ geometry
    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points of points ``X`` (k, 3) and the surface normals there,
        interpolated from area-weighted vertex normals: on a sharp rim a face normal would
        belong to either side."""
        mesh = self.mesh
        _, face, C = self.tree.squared_distance(mesh.V, mesh.F, X.reshape(-1, 3))
        return C, interpolated_normals(mesh.V, mesh.F, self.vertex_normals, face, C)

    def misshapen(self, quads, changed) -> np.ndarray:
        """Per quad: a corner that is reflex or wider than :data:`MAX_CORNER_ANGLE`, or whose
        surface normal is against the quad's (:data:`MIN_NORMAL_COS`), or an edge at a
        ``changed`` vertex whose straight segment does not follow the surface (see
        :meth:`_strays`). Corner tests: :func:`~layoutopt.layout.init._auto_kernels.misshapen_quads`."""
        quads = list(quads)
        if not quads:
            return np.zeros(0, bool)
        em = self.em
        Q = np.array([em.quads[g] for g in quads], dtype=np.int64)
        mask = np.zeros(len(em.X), bool)
        mask[list(changed)] = True
        bad = misshapen_quads(em.X, em.N, Q, MAX_CORNER_ANGLE, MIN_NORMAL_COS)
        rows, cols = np.nonzero((mask[Q] | mask[np.roll(Q, -1, axis=1)]) & ~bad[:, None])
        if len(rows):
            A, B = Q[rows, cols], Q[rows, (cols + 1) % 4]
            bad[rows[self._strays(em.X[A], em.X[B], em.N[A], em.N[B])]] = True
        return bad

    def _strays(self, A: np.ndarray, B: np.ndarray, NA: np.ndarray, NB: np.ndarray) -> np.ndarray:
        """Per segment ``A[i] B[i]`` (surface normals ``NA[i]``, ``NB[i]`` at its ends): whether
        the straight segment strays from the surface, so that the arc projected from it would be
        ambiguous. Its midpoint farther from the surface than :data:`MAX_SAG` times its length
        (a chord through a finger, or across a gap), or, where the ends' normals differ by more
        than ``arccos(`` :data:`SUSPECT_COS` ``)``, two consecutive of :data:`EDGE_SAMPLES`
        points along it whose closest surface points have normals with a cosine below
        :data:`JUMP_COS` (a jump between two sides of a thin feature; going around a rounded
        rim turns the normal gradually)."""
        mid = 0.5 * (A + B)
        C, _ = self.project(mid)
        out = np.linalg.norm(C - mid, axis=1) > MAX_SAG * np.linalg.norm(B - A, axis=1)
        check = np.flatnonzero(~out & (np.einsum("ij,ij->i", NA, NB) < SUSPECT_COS))
        if len(check):
            t = np.linspace(0.0, 1.0, EDGE_SAMPLES)[None, :, None]
            S = (1.0 - t) * A[check, None] + t * B[check, None]
            _, N = self.project(S.reshape(-1, 3))
            N = N.reshape(S.shape)
            out[check] = (np.einsum("ksj,ksj->ks", N[:, 1:], N[:, :-1]) < JUMP_COS).any(axis=1)
        return out

    def over_caps(self, quads) -> np.ndarray:
        """Per quad: an edge longer than a repair's cap with its midpoint within that cap's
        reach."""
        quads = list(quads)
        if not len(self.caps) or not quads:
            return np.zeros(len(quads), bool)
        Q = np.array([self.em.quads[g] for g in quads])
        A, B = self.em.X[Q], self.em.X[np.roll(Q, -1, axis=1)]
        mid, length = 0.5 * (A + B), np.linalg.norm(A - B, axis=2)
        d = np.linalg.norm(mid[:, :, None] - self.caps[None, None, :, :3], axis=3)
        return ((d <= self.caps[:, 3]) & (length[..., None] > self.caps[:, 4])).any(axis=(1, 2))

    # ------------------------------------------------------------------ deviation bookkeeping
    def refresh(self) -> None:
        """Exact owners: every surface vertex's closest quad and its distance."""
        import igl

        X, Qc, ids = self.em.arrays()
        T = np.concatenate([Qc[:, [0, 1, 2]], Qc[:, [0, 2, 3]]])
        tree = igl.AABB()
        tree.init(X, T)
        d2, tri, _ = tree.squared_distance(X, T, self.P)
        if hasattr(self, "d2"):
            # How far the tracked bounds had drifted above the exact distances.
            gap = (np.sqrt(self.d2.max()) - np.sqrt(np.max(d2))) / self.diag
            self.counts["bound_gap"] = max(self.counts["bound_gap"], float(gap))
        self.d2 = np.asarray(d2, dtype=np.float64)
        self.owner = ids[np.asarray(tri) % len(Qc)]
        self.points_of: dict[int, list[int]] = {int(f): [] for f in ids}
        for p, f in enumerate(self.owner.tolist()):
            self.points_of[f].append(p)

    def deviation_after(self) -> tuple[float, tuple] | None:
        """Within an open transaction: the largest new distance of the vertices owned by the
        touched quads, against the live touched quads and their neighbours; ``None`` when it
        passes the bound."""
        em = self.em
        touched = em.touched
        pts = [p for g in touched for p in self.points_of.get(g, ())]
        if not pts:
            return 0.0, (np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.int64))
        cand = {g for g in touched if em.quads[g] is not None}
        for g in list(cand):
            for v in em.quads[g]:
                cand |= em.vf[v]
        cand = list(cand)
        C = em.X[np.array([em.quads[g] for g in cand])]
        pts = np.array(pts, dtype=np.int64)
        d2, arg = points_to_quads(self.P[pts], C)
        worst = float(d2.max())
        # The exact test replaces the bound's only in measurements (``exact_deviation``); the
        # cost keeps the local value either way.
        tested = self._exact_deviation() ** 2 if self.exact else worst
        if tested > self.bound**2:
            return None
        return np.sqrt(worst), (pts, d2, np.array(cand, dtype=np.int64)[arg])

    def _exact_deviation(self) -> float:
        """The current cage's :func:`~layoutopt.layout.cage.cage_deviation`, absolute."""
        X, Qc, _ = self.em.arrays()
        return cage_deviation(self.P, self.mesh.F, X, Qc.tolist()) * self.diag

    def adopt(self, update: tuple) -> None:
        """Commit new owners of the affected vertices (after a committed transaction)."""
        pts, d2, owners = update
        self.defective -= self.em.touched
        for g in self.em.touched:
            if g in self.points_of:
                self.points_of[g] = []
        for g in self.em.touched:
            if self.em.quads[g] is not None and g not in self.points_of:
                self.points_of[g] = []
        self.d2[pts] = d2
        self.owner[pts] = owners
        for p, g in zip(pts.tolist(), owners.tolist()):
            self.points_of[g].append(p)
        for g in self.em.touched:
            if self.em.quads[g] is None:
                self.points_of.pop(g, None)
        verts = set(self.em.touched_vertices)
        for g in self.em.touched:
            if self.em.quads[g] is not None:
                verts.update(self.em.quads[g])
        for v in verts:
            self.vver[v] += 1

    # ------------------------------------------------------------------ operations
    def _placements(self, op: tuple) -> list[dict[int, np.ndarray]]:
        """Candidate positions of the vertices an operation merges, best first: for a diagonal
        collapse the centroid of the merged vertex's new neighbours, then the diagonal's
        midpoint; for a polychord the midpoints of its edges. Projected onto the surface."""
        em = self.em
        if op[0] == "diag":
            _, f, k = op
            q = em.quads[f]
            a, c = q[k], q[(k + 2) % 4]
            ring = sorted((em.neighbours(a) | em.neighbours(c)) - {a, c})
            C, N = self.project(np.stack([em.X[ring].mean(axis=0), 0.5 * (em.X[a] + em.X[c])]))
            return [{a: (C[0], N[0])}, {a: (C[1], N[1])}]
        ends = em.chord_positions(op[1])
        C, N = self.project(np.array(list(ends.values())))
        return [{v: (x, n) for v, x, n in zip(ends, C, N)}]

    def _apply(self, op: tuple, place: dict[int, np.ndarray]) -> bool:
        if op[0] == "diag":
            _, f, k = op
            return self.em.collapse_diagonal(f, k, *next(iter(place.values())))
        return self.em.collapse_chord(op[1], place)

    def attempt(self, op: tuple) -> tuple[float, tuple] | None:
        """Apply ``op`` at the first of its placements that is valid, well shaped and within
        the bound, and leave its transaction open: returns its deviation (absolute) and the
        owner update for :meth:`keep`, or ``None`` (nothing changed) when no placement passes.
        The cheap tests go first, the edge projections (:meth:`misshapen`) last."""
        em = self.em
        why = "topology"
        for place in self._placements(op):
            em.begin()
            if not self._apply(op, place):
                em.rollback()
                continue
            live = [g for g in em.touched if em.quads[g] is not None]
            if self.over_caps(live).any():
                em.rollback()
                why = "capped"
                break
            res = self.deviation_after()
            if res is None:
                em.rollback()
                why = "deviation" if why != "shape" else why
                continue
            if self.misshapen(live, em.moved).any():
                em.rollback()
                why = "shape"
                continue
            return res
        self.counts["refused"][why] += 1
        return None

    def keep(self, op: tuple, update: tuple, before: int) -> None:
        """Commit the open transaction of :meth:`attempt` (``before``: the quad count then)."""
        em = self.em
        em.commit()
        self.adopt(update)
        key = "diagonal_collapses" if op[0] == "diag" else "polychord_collapses"
        self.counts[key] += 1
        removed = before - em.num_quads
        self.counts["doublets"] += removed - (1 if op[0] == "diag" else len(op[1]))

    # ------------------------------------------------------------------ costs
    def diag_costs(self, ops: list[tuple]) -> np.ndarray:
        """Costs of diagonal collapses without their deviation factor (lower bounds of the
        full costs): diagonal length x irregularity factor x aspect factor, vectorized."""
        em, w = self.em, self.w
        n = len(ops)
        abcd = np.empty((n, 4), np.int64)
        around: list[list[int]] = []
        for i, (_, f, k) in enumerate(ops):
            q = em.quads[f]
            abcd[i] = q[k:] + q[:k]
            around.append(sorted((em.vf[q[k]] | em.vf[q[(k + 2) % 4]]) - {f}))
        val = np.array([len(em.vf[v]) for v in abcd.ravel().tolist()]).reshape(n, 4)
        va, vb, vc, vd = val.T
        dI = _irr(va + vc - 2) + _irr(vb - 1) + _irr(vd - 1) - _irr(val).sum(axis=1)
        X = em.X
        length = np.linalg.norm(X[abcd[:, 0]] - X[abcd[:, 2]], axis=1)
        width = max(len(g) for g in around)
        G = np.array([g + [g[0]] * (width - len(g)) for g in around])  # (n, width)
        V4 = np.array([em.quads[g] for g in G.ravel().tolist()]).reshape(n, width, 4)
        merged = (V4 == abcd[:, 0, None, None]) | (V4 == abcd[:, 2, None, None])
        mid = 0.5 * (X[abcd[:, 0]] + X[abcd[:, 2]])
        C = np.where(merged[..., None], mid[:, None, None, :], X[V4])
        e = np.linalg.norm(C - np.roll(C, 1, axis=2), axis=3)
        ratio = e.max(axis=2) / np.maximum(e.min(axis=2), 1e-300)
        aspect = np.log(ratio.max(axis=1))
        return length * np.maximum(w.floor, 1.0 + w.irregularity * dI) * (1.0 + w.aspect * aspect)

    def chord_cost(self, op: tuple) -> float:
        """The same for a polychord: sqrt 2 times its mean width stands for the length."""
        em, w = self.em, self.w
        ring = op[1]
        pairs = [(em.quads[g][e], em.quads[g][(e + 1) % 4]) for g, e in ring]
        vu = np.array([len(em.vf[u]) for u, _ in pairs])
        vv = np.array([len(em.vf[v]) for _, v in pairs])
        dI = int((_irr(vu + vv - 4) - _irr(vu) - _irr(vv)).sum())
        U, W = em.X[[u for u, _ in pairs]], em.X[[v for _, v in pairs]]
        length = np.sqrt(2.0) * float(np.linalg.norm(U - W, axis=1).mean())
        gone = {g for g, _ in ring}
        mids = {}
        around = set()
        for (u, v), m in zip(pairs, 0.5 * (U + W)):
            mids[u] = mids[v] = m
            around |= em.vf[u] | em.vf[v]
        worst = 1.0
        for g in around - gone:
            C = np.array([mids.get(x, em.X[x]) for x in em.quads[g]])
            e = np.linalg.norm(C - np.roll(C, 1, axis=0), axis=1)
            worst = max(worst, e.max() / max(e.min(), 1e-300))
        return length * max(w.floor, 1.0 + w.irregularity * dI) * (1.0 + w.aspect * np.log(worst))

    def stamp(self, op: tuple) -> tuple:
        if op[0] == "diag":
            _, f, k = op
            q = self.em.quads[f]
            return (self.vver[q[k]], self.vver[q[(k + 2) % 4]])
        return tuple(self.vver[self.em.quads[g][e]] for g, e in op[1])

    def alive(self, op: tuple) -> bool:
        if op[0] == "diag":
            return self.em.quads[op[1]] is not None
        return all(self.em.quads[g] is not None for g, _ in op[1])

    # ------------------------------------------------------------------ the greedy loop
    def _chords(self) -> list[tuple]:
        """Polychord collapse candidates: rings that neither cross nor touch themselves."""
        em = self.em
        seen = set()
        out = []
        for f in em.alive_quads():
            for k in (0, 1):
                if (f, k) in seen:
                    continue
                ring = em.chord(f, k)
                for g, e in ring:
                    seen.add((g, e % 2))
                fs = [g for g, _ in ring]
                if len(set(fs)) != len(fs):
                    continue
                ends = [v for g, e in ring for v in (em.quads[g][e], em.quads[g][(e + 1) % 4])]
                if len(set(ends)) == len(ends):
                    out.append(("chord", tuple(ring)))
        return out

    def _candidates(self, quads) -> list[tuple]:
        return [("diag", f, k) for f in quads if self.em.quads[f] is not None for k in (0, 1)]

    def run(self, goal: int) -> None:
        """Rounds of collapses, each removing a fraction of the quads, then rotations and
        smoothing (which ends with an exact refresh of the owners); a snapshot before each."""
        em = self.em
        self.counts.setdefault("start_quads", em.num_quads)
        while em.num_quads > goal:
            self.snapshots.append((em.state(), list(self.vver)))
            done = self._collapse_round(max(goal, int(em.num_quads * ROUND_KEEP)))
            self._rotate()
            self._smooth()
            if not done:
                break
        for _ in range(2):
            self._rotate()
            self._smooth()

    def repair(self, caps: np.ndarray, goal: int) -> None:
        """Add edge-length caps and run again from the last snapshot none of whose quads break
        them (rounds before it would have run the same way, caps or not)."""
        self.caps = np.concatenate([self.caps, caps])
        keep = 0
        for i, (state, _) in enumerate(self.snapshots):
            self.em.restore(state)
            if self.over_caps(self.em.alive_quads()).any():
                break
            keep = i
        state, vver = self.snapshots[keep]
        del self.snapshots[keep:]
        self.em.restore(state)
        self.vver = list(vver)
        del self.d2  # the tracked bounds belonged to the state left
        self.refresh()
        self.run(goal)

    def _collapse_round(self, stop_at: int) -> bool:
        """Collapse the cheapest candidates until ``stop_at`` quads; ``False`` when none is left."""
        em = self.em
        heap: list = []
        latest: dict = {}
        tick = 0

        def push(op, cost, full=False):
            nonlocal tick
            st = self.stamp(op)
            latest[op] = (st, full)
            heapq.heappush(heap, (cost, tick, st, full, op))
            tick += 1

        def push_all(ops):
            diag = [op for op in ops if op[0] == "diag"]
            for op, c in zip(diag, self.diag_costs(diag) if diag else ()):
                push(op, float(c) * (DEFECT_PRIORITY if op[1] in self.defective else 1.0))
            for op in ops:
                if op[0] == "chord":
                    push(op, self.chord_cost(op))

        push_all(self._candidates(em.alive_quads()) + self._chords())
        refused: dict[int, set] = {}  # quad -> refused diagonal collapses of it
        tries: dict[tuple, int] = {}
        while heap and em.num_quads > stop_at:
            cost, _, st, full, op = heapq.heappop(heap)
            if latest.get(op) != (st, full) or not self.alive(op):
                continue
            if st != self.stamp(op):
                if op[0] == "diag":
                    push_all([op])
                continue
            before = em.num_quads
            res = self.attempt(op)
            if res is None:
                tries[op] = tries.get(op, 0) + 1
                if op[0] == "diag" and tries[op] < MAX_TRIES:
                    refused.setdefault(op[1], set()).add(op)
                latest.pop(op, None)
                continue
            if not full:
                # The deviation factor raised the cost: keep the collapse only if it still
                # beats the next candidate, else queue it again at its full cost.
                cost *= 1.0 + self.w.deviation * (res[0] / self.bound) ** 2
                if heap and cost > heap[0][0]:
                    em.rollback()
                    push(op, cost, full=True)
                    continue
            self.keep(op, res[1], before)
            latest.pop(op, None)
            changed = [g for g in em.touched if em.quads[g] is not None]
            # Refused candidates next to the change get another chance.
            verts = {v for g in changed for v in em.quads[g]}
            near = {g for v in verts for g in em.vf[v]}
            again = [r for g in near & refused.keys() for r in refused.pop(g)]
            push_all(self._candidates(changed) + [r for r in again if self.alive(r)])
        return em.num_quads <= stop_at

    # ------------------------------------------------------------------ rotations, smoothing
    def _rotate(self) -> None:
        """Rotate edges where that lowers ``sum (valence - 4)^2`` and keeps the edge short."""
        em = self.em
        for _ in range(2):
            changed = 0
            edges = {
                (min(q[i], q[(i + 1) % 4]), max(q[i], q[(i + 1) % 4]))
                for q in em.quads
                if q is not None
                for i in range(4)
            }
            for u, v in sorted(edges):
                if not em.vf[u] or not em.vf[v] or v not in em.neighbours(u):
                    continue
                best = self._best_rotation(u, v)
                if best is None:
                    continue
                turn, new_edge = best
                em.begin()
                ok = em.rotate_edge(u, v, turn)
                live = [g for g in em.touched if em.quads[g] is not None]
                if (
                    ok
                    and not self.over_caps(live).any()
                    and not self.misshapen(live, new_edge).any()
                ):
                    res = self.deviation_after()
                    if res is not None:
                        em.commit()
                        self.adopt(res[1])
                        self.counts["rotations"] += 1
                        changed += 1
                        continue
                em.rollback()
            if not changed:
                break

    def _best_rotation(self, u: int, v: int) -> tuple[int, tuple[int, int]] | None:
        em = self.em
        fl, i = em.quad_with_edge(u, v)
        fr, j = em.quad_with_edge(v, u)
        L, R = em.quads[fl], em.quads[fr]
        a, b = L[(i + 2) % 4], L[(i + 3) % 4]
        c, d = R[(j + 2) % 4], R[(j + 3) % 4]
        val = {w: len(em.vf[w]) for w in (u, v, a, b, c, d)}
        if len(val) != 6 or val[u] < 4 or val[v] < 4:
            return None
        old = float(np.linalg.norm(em.X[u] - em.X[v]))

        def energy(p, s):
            e = sum((val[w] - 4) ** 2 for w in (u, v, p, s))
            e2 = (val[u] - 5) ** 2 + (val[v] - 5) ** 2 + (val[p] - 3) ** 2 + (val[s] - 3) ** 2
            return e2 - e

        best, gain = None, 0
        for turn, (p, s) in ((1, (a, c)), (-1, (b, d))):
            g = energy(p, s)
            if g < gain and np.linalg.norm(em.X[p] - em.X[s]) <= 1.25 * old:
                best, gain = (turn, (p, s)), g
        return best

    def _smooth(self, step: float = 0.5) -> None:
        """Tangential Laplacian relaxation on the surface; moves breaking the bound or folding a
        quad are undone."""
        em = self.em
        X, Qc, ids = em.arrays()
        used = np.unique(np.array([em.quads[g] for g in ids]))
        E = np.concatenate([Qc[:, [0, 1]], Qc[:, [1, 2]], Qc[:, [2, 3]], Qc[:, [3, 0]]])
        n = len(X)
        S = np.zeros((n, 3))
        np.add.at(S, E[:, 0], X[E[:, 1]])
        np.add.at(S, E[:, 1], X[E[:, 0]])
        deg = np.bincount(E.ravel(), minlength=n)[:, None]
        delta = S / deg - X
        N = em.N[used]
        delta -= np.einsum("ij,ij->i", delta, N)[:, None] * N
        Y, NY = self.project(X + step * delta)
        old, old_n = em.X[used].copy(), em.N[used].copy()
        shape_before, caps_before = self.misshapen(ids, used), self.over_caps(ids)
        em.X[used], em.N[used] = Y, NY
        for v in used.tolist():
            self.vver[v] += 1
        for _ in range(4):
            self.refresh()
            bad_pts = np.flatnonzero(self.d2 > self.bound**2)
            bad = (self.misshapen(ids, used) & ~shape_before) | (self.over_caps(ids) & ~caps_before)
            bad_quads = set(self.owner[bad_pts].tolist()) | set(ids[bad].tolist())
            if not bad_quads:
                return
            verts = {v for g in bad_quads for v in em.quads[g]}
            # Undo the moves of the offending quads' corners and of their neighbours.
            verts |= {w for v in verts for w in em.neighbours(v)}
            idx = np.searchsorted(used, np.array(sorted(verts)))
            em.X[used[idx]], em.N[used[idx]] = old[idx], old_n[idx]
        em.X[used], em.N[used] = old, old_n
        self.refresh()

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        X, Qc, _ = self.em.arrays()
        return X, Qc
