"""Feature curves in the automatic layout's simplification (issue 22, item 2).

With feature curves given, :func:`~layoutopt.layout.init.auto.auto_layout` asks QuadriFlow to
preserve sharp edges, so the fine mesh's edges follow the creases, and :class:`CreaseRules`
keeps them there while the mesh is simplified:

* **Tags.** A fine vertex within :data:`CREASE_REACH` mean fine edges of a crease edge lies on
  that edge's curve: it moves onto the edge (at least :data:`EDGE_MARGIN` of its length from its
  ends, so that its projection is a point of a face of that edge, which the embedding's crease
  constraints recognize, ``docs/contracts.md``). The fine vertex closest to a feature corner
  (within :data:`CORNER_REACH` mean fine edges) moves onto the corner. The tags ride with the
  vertices (:attr:`~layoutopt.layout.init.quadops.EditableQuadMesh.T`: curve, corner).
* **Chains.** A crease edge joins two vertices of one curve, so no tagged vertex but a corner
  may have more than two crease neighbours (else an edge skips a vertex of its curve, and the
  embedding's crease paths of the two arcs overlap): where QuadriFlow's edges zigzag across a
  crease, the fine vertex hanging off the chain there is untagged (and put back), and no
  operation may break it. A chain may stop short of a gap; the arc across is no feature arc.
* **Merges.** Vertices that merge (a diagonal collapse, a polychord's edge) take the position
  and tag of their tagged member; two tagged ones merge only along a crease edge (the curve
  loses a vertex) and never two corners; a tagged vertex never disappears otherwise (a doublet
  on a curve would leave the crease on a quad's diagonal), so feature corners stay layout
  corners.
* **Removal along a curve.** Diagonal collapses cannot remove a curve vertex, and polychords
  that would are mostly self-intersecting, so two consecutive curve vertices ``v1 v2`` between
  ``p`` and ``n`` go at once (:meth:`CreaseRules.removal_tilings`): the quads around them give
  way, on either side, to a tiling of the outline between ``p`` and ``n`` with the new crease
  edge ``p n`` (one quad for a quadrilateral, two for a hexagon, and so on).
* **Corners on the surface.** A quad corner at a feature corner is at most
  :data:`~layoutopt.layout.init.auto_shape.MAX_CORNER_ANGLE` wide measured in the surface's
  triangles around it (:mod:`~layoutopt.layout.init.auto_fans`,
  :meth:`CreaseRules.wide_corners`): the 3D angle misses a corner spanning more than half of a
  saddle's 440 degrees. (The same test at curve vertices, against the two faces of the crease
  edge, gave fandisk 261 patches instead of 238 and a start that no longer snapped at the fine
  level, ``docs/measurements.md``.)
* **Rotations and smoothing.** Crease edges are not rotated; tagged vertices do not move
  (sliding them along their curves was tried: 161 instead of 185 patches on fandisk, the same
  coverage, and neither cage embeds validly there yet, ``docs/measurements.md``).
"""

from __future__ import annotations

import itertools

import numpy as np

from layoutopt.layout.init.auto_fans import Fan, vertex_fan
from layoutopt.layout.init.auto_shape import MAX_CORNER_ANGLE
from layoutopt.layout.init.quadops import EditableQuadMesh
from layoutopt.surface.features import FeatureCurves
from layoutopt.surface.mesh import TriMesh

#: A fine vertex within this many mean fine edge lengths of a crease edge lies on its curve.
CREASE_REACH = 0.25

#: The fine vertex closest to a feature corner becomes it when within this many mean fine edges.
CORNER_REACH = 1.0

#: A vertex moved onto a crease edge stays this fraction of the edge's length from its ends.
EDGE_MARGIN = 0.05

#: Largest side polygon a removal along a curve retiles (five quads around the two vertices on
#: that side).
MAX_OUTLINE = 10

#: Fine vertices tagged per block (the block's distances to every crease edge are held at once).
CHUNK = 256

#: Tilings tried per removal along a curve (the lowest valence energy first).
MAX_TILINGS = 3


class CreaseRules:
    """The feature-curve rules of one simplification (see the module docstring).

    Parameters
    ----------
    mesh : TriMesh
        The surface.
    curves : FeatureCurves
        Its feature curves (at least one edge).
    X : (n, 3) array of float
        Vertices of the fine quad mesh.
    Q : (m, 4) array of int
        Its quads.

    Attributes
    ----------
    X : (n, 3) float64
        The fine vertices, tagged ones moved onto their curve or corner.
    T : (n, 2) float64
        Per fine vertex its curve (``-1`` for none) and its feature corner (a surface vertex,
        ``-1`` for none); a corner's curve is ``-1``, its curves those ending there.
    corners_found : int
        Feature corners that got a fine vertex.
    """

    def __init__(self, mesh: TriMesh, curves: FeatureCurves, X: np.ndarray, Q: np.ndarray):
        X0, X = X, np.array(X, dtype=np.float64)
        edge_curve = {}
        for c, ch in enumerate(curves.chains):
            for a, b in zip(ch[:-1].tolist(), ch[1:].tolist()):
                edge_curve[(min(a, b), max(a, b))] = c
        E = curves.edges
        ecurve = np.array([edge_curve[(int(a), int(b))] for a, b in E], np.int64)
        self.corner_curves: dict[int, frozenset] = {}
        self.mesh = mesh
        self._fans: dict[int, Fan] = {}
        for c, ch in enumerate(curves.chains):
            if not curves.closed[c]:
                for k in (int(ch[0]), int(ch[-1])):
                    self.corner_curves[k] = self.corner_curves.get(k, frozenset()) | {c}
        T = -np.ones((len(X), 2))
        Q = np.asarray(Q, dtype=np.int64)
        reach = float(np.linalg.norm(X[Q] - X[np.roll(Q, -1, axis=1)], axis=2).mean())
        for lo in range(0, len(X), CHUNK):
            rows = np.arange(lo, min(lo + CHUNK, len(X)))
            P, e = _closest_on_edges(mesh.V[E[:, 0]], mesh.V[E[:, 1]], X[rows])
            on = np.linalg.norm(P - X[rows], axis=1) <= CREASE_REACH * reach
            X[rows[on]] = P[on]
            T[rows[on], 0] = ecurve[e[on]]
        self.corners_found = 0
        corners = []
        for k in curves.corners.tolist():
            dist = np.linalg.norm(X - mesh.V[k], axis=1)
            dist[T[:, 1] >= 0] = np.inf
            j = int(np.argmin(dist))
            if dist[j] <= CORNER_REACH * reach:
                X[j], T[j] = mesh.V[k], (-1.0, float(k))
                corners.append(j)
        self.corners_found = len(corners)
        self.T = _chained(self, EditableQuadMesh(X, Q, T=T))
        # a vertex untagged again goes back where QuadriFlow put it: on a crease, its edges
        # would run along the curve beside the crease edges
        off = (self.T < 0).all(axis=1)
        X[off] = np.asarray(X0, dtype=np.float64)[off]
        self.X = X

    # ------------------------------------------------------------------ tags
    def tagged(self, em: EditableQuadMesh, v: int) -> bool:
        return bool(em.T[v, 0] >= 0 or em.T[v, 1] >= 0)

    def is_corner(self, em: EditableQuadMesh, v: int) -> bool:
        return bool(em.T[v, 1] >= 0)

    def fixed(self, em: EditableQuadMesh) -> np.ndarray:
        """(n,) bool: the tagged vertices (smoothing leaves them where they are)."""
        return (em.T >= 0).any(axis=1)

    def curves_of(self, em: EditableQuadMesh, v: int) -> frozenset:
        """The curves vertex ``v`` lies on: its own, or those ending at its corner."""
        if em.T[v, 1] >= 0:
            return self.corner_curves.get(int(em.T[v, 1]), frozenset())
        if em.T[v, 0] >= 0:
            return frozenset({int(em.T[v, 0])})
        return frozenset()

    def crease_edge(self, em: EditableQuadMesh, u: int, v: int) -> bool:
        """Whether the edge ``u - v`` lies on a curve (its ends on a common curve)."""
        return bool(self.curves_of(em, u) & self.curves_of(em, v))

    def crease_neighbours(self, em: EditableQuadMesh, v: int) -> set[int]:
        return {w for w in em.neighbours(v) if self.crease_edge(em, v, w)}

    def corners_kept(self, em: EditableQuadMesh) -> int:
        """Live vertices at a feature corner."""
        return sum(1 for v in np.flatnonzero(em.T[:, 1] >= 0).tolist() if em.vf[v])

    def wide_corners(self, em: EditableQuadMesh, Q: np.ndarray) -> np.ndarray:
        """Per quad of ``Q`` (q, 4): a corner at a feature corner wider than
        :data:`~layoutopt.layout.init.auto_shape.MAX_CORNER_ANGLE` in the surface's triangles
        around it (a folded corner counts as nearly all of them)."""
        at = em.T[Q, 1]
        out = np.zeros(len(Q), bool)
        limit = np.radians(MAX_CORNER_ANGLE)
        for r, i in zip(*np.nonzero(at >= 0)):
            q = Q[r]
            fan = self._fan(int(at[r, i]))
            out[r] |= fan.corner_angle(em.X[q[i - 1]], em.X[q[(i + 1) % 4]]) > limit
        return out

    def _fan(self, k: int) -> Fan:
        """The surface's triangles around feature corner ``k`` (cached)."""
        if k not in self._fans:
            mesh = self.mesh
            self._fans[k] = vertex_fan(mesh, k, np.flatnonzero((mesh.F == k).any(axis=1)))
        return self._fans[k]

    # ------------------------------------------------------------------ merges
    def merge(self, em: EditableQuadMesh, keep: int, gone: int) -> tuple | None | bool:
        """Where ``gone`` merging into ``keep`` puts them: ``None`` when neither is tagged (the
        caller's placements apply), ``False`` when refused (two tagged vertices not joined by
        a crease edge, or two corners), else ``(x, n, t)`` of the tagged one (the corner)."""
        tk, tg = self.tagged(em, keep), self.tagged(em, gone)
        if not (tk or tg):
            return None
        if tk and tg:
            if self.is_corner(em, keep) and self.is_corner(em, gone):
                return False
            if gone not in em.neighbours(keep) or not self.crease_edge(em, keep, gone):
                return False
            src = gone if self.is_corner(em, gone) else keep
        else:
            src = keep if tk else gone
        return em.X[src].copy(), em.N[src].copy(), em.T[src].copy()

    def chained(self, em: EditableQuadMesh, v: int) -> bool:
        """A live vertex off the curves, at a corner, or with at most two crease neighbours."""
        if not self.tagged(em, v) or self.is_corner(em, v):
            return True
        return len(self.crease_neighbours(em, v)) <= 2

    def intact(self, em: EditableQuadMesh, gone: set[int]) -> bool:
        """After an operation (open transaction) whose merges removed ``gone``: no other tagged
        vertex disappeared (a doublet dissolved on a curve), and the tagged vertices around
        the change are :meth:`chained`."""
        if any(not em.vf[v] and self.tagged(em, v) and v not in gone for v in em.touched_vertices):
            return False
        around = set(em.touched_vertices)
        for g in em.touched:
            if em.quads[g] is not None:
                around.update(em.quads[g])
        return all(self.chained(em, v) for v in around if em.vf[v])

    # ------------------------------------------------------------------ removal along a curve
    def removals(self, em: EditableQuadMesh, verts) -> list[tuple]:
        """Candidates ``("crease", v1, v2)``: consecutive curve vertices (no corner) among and
        next to ``verts``."""
        out = set()
        for v in verts:
            if not em.vf[v] or not self.tagged(em, v) or self.is_corner(em, v):
                continue
            for w in self.crease_neighbours(em, v):
                if not self.is_corner(em, w):
                    out.add(("crease", min(v, w), max(v, w)))
        return sorted(out)

    def removal_cost(self, em: EditableQuadMesh, op: tuple) -> float:
        """sqrt 2 times the mean length of the edges at the two vertices (a quad's diagonal,
        like the other collapses' costs)."""
        _, v1, v2 = op
        L = [np.linalg.norm(em.X[v] - em.X[w]) for v in (v1, v2) for w in em.neighbours(v)]
        return float(np.sqrt(2.0) * np.mean(L))

    def removal_tilings(self, em: EditableQuadMesh, op: tuple) -> list[tuple[list, list]]:
        """Retilings ``(old quads, new quads)`` that remove the curve vertices ``v1 v2`` of
        ``op`` between their other crease neighbours ``p`` and ``n`` (module docstring), the
        lowest ``sum (valence - 4)^2`` over the outline first, none with a quad the curve
        passes straight through (:meth:`_straight`); none when the quads around them
        do not form a disk whose outline splits at ``p`` and ``n`` into polygons that
        :func:`_tilings` tiles."""
        _, v1, v2 = op
        nb1, nb2 = self.crease_neighbours(em, v1), self.crease_neighbours(em, v2)
        if len(nb1) != 2 or len(nb2) != 2 or v2 not in nb1 or v1 not in nb2:
            return []
        p, n = (nb1 - {v2}).pop(), (nb2 - {v1}).pop()
        if p == n or n in em.neighbours(p):
            return []
        R = sorted(em.vf[v1] | em.vf[v2])
        half = {(q[i], q[(i + 1) % 4]) for q in (em.quads[g] for g in R) for i in range(4)}
        nxt = {}
        for a, b in half:
            if (b, a) not in half:
                if a in nxt:
                    return []
                nxt[a] = b
        if p not in nxt:
            return []
        cycle = [p]
        while nxt[cycle[-1]] != p and len(cycle) <= len(nxt):
            cycle.append(nxt[cycle[-1]])
        if len(cycle) != len(nxt) or n not in cycle or {v1, v2} & set(cycle):
            return []
        i = cycle.index(n)
        sides = [_tilings(cycle[i:] + [p]), _tilings(cycle[: i + 1])]
        if not all(sides):
            return []
        outline = set(cycle)
        base = {w: len(em.vf[w] - set(R)) for w in outline}
        options = []
        for a, b in itertools.product(*sides):
            new = a + b
            if any(self._straight(em, q, p, n) for q in new):
                continue
            val = dict(base)
            for q in new:
                for w in q:
                    val[w] += 1
            options.append((sum((x - 4) ** 2 for x in val.values()), new))
        options.sort(key=lambda o: o[0])
        return [(R, new) for _, new in options[:MAX_TILINGS]]

    def _straight(self, em: EditableQuadMesh, q: list[int], p: int, n: int) -> bool:
        """Whether quad ``q`` of a retiling has two crease edges in a row at a vertex that is
        not a feature corner (the curve would pass straight through a patch corner); the new
        edge ``p n`` counts as a crease edge."""
        for i in range(4):
            a, b, c = q[i - 1], q[i], q[(i + 1) % 4]
            if self.is_corner(em, b):
                continue
            if all({x, y} == {p, n} or self.crease_edge(em, x, y) for x, y in ((a, b), (b, c))):
                return True
        return False


def _chained(rules: CreaseRules, em: EditableQuadMesh) -> np.ndarray:
    """The tags of ``em`` with every vertex :meth:`~CreaseRules.chained`: at a vertex with too
    many crease neighbours the one with the fewest of its own (the vertex hanging off the
    chain) is untagged, or the vertex itself when they are all corners."""
    for v in range(len(em.X)):
        while em.vf[v] and not rules.chained(em, v):
            nb = [w for w in rules.crease_neighbours(em, v) if not rules.is_corner(em, w)]
            count = {w: len(rules.crease_neighbours(em, w)) for w in nb}
            em.T[min(sorted(nb), key=count.get) if nb else v, 0] = -1.0
    return em.T


def _tilings(poly: list[int]) -> list[list[list[int]]]:
    """Every tiling by quads, without inner vertices, of a counter-clockwise polygon of at most
    :data:`MAX_OUTLINE` vertices (none for an odd count or a larger polygon): the quad on the
    edge ``poly[0] poly[1]`` is ``poly[0] poly[1] poly[a] poly[b]``, and the three polygons it
    leaves are tiled in turn."""
    n = len(poly)
    if n == 2:
        return [[]]
    if n == 4:
        return [[list(poly)]]
    if n < 4 or n % 2 or n > MAX_OUTLINE:
        return []
    out = []
    for a in range(2, n - 1):
        for b in range(a + 1, n):
            subs = [poly[1 : a + 1], poly[a : b + 1], poly[b:] + poly[:1]]
            parts = [_tilings(sub) for sub in subs]
            quad = [poly[0], poly[1], poly[a], poly[b]]
            out += [[quad, *x, *y, *z] for x, y, z in itertools.product(*parts)]
    return out


def _closest_on_edges(A: np.ndarray, B: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point of ``X`` (k, 3) its closest point on the segments ``A[j] B[j]`` (e, 3), kept
    :data:`EDGE_MARGIN` from their ends, and that segment's index: ``(k, 3), (k,)``."""
    D = B - A
    t = np.einsum("nkj,kj->nk", X[:, None, :] - A[None], D) / np.einsum("kj,kj->k", D, D)
    t = np.clip(t, EDGE_MARGIN, 1.0 - EDGE_MARGIN)
    P = A[None] + t[..., None] * D[None]
    best = np.argmin(np.linalg.norm(P - X[:, None, :], axis=2), axis=1)
    return P[np.arange(len(X)), best], best
