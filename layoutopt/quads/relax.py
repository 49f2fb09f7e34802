"""Guarded tangential relaxation of a quad mesh on its surface, the last step of quad extraction.

The integer-grid vertices of :func:`~layoutopt.quads.extract.extract_quads` inherit the
distortion of each patch's harmonic map (not conformal, so a cell is a rectangle of the
patch's own proportions rather than a square), and production quad meshers end with a
relaxation of the quad mesh on the surface for the same reason (QuadWild, Instant Meshes;
``docs/evaluation.md``, "Relaxing the quad mesh"). Here a few rounds move every vertex towards the
mean of its corners of the squares that best fit its quads (:func:`fitted_squares`), the step
made tangential (the surface normal's component removed) and projected back onto the surface by
its closest point, so that every vertex stays on the surface to round-off. Connectivity never
changes.

*Constraints.* A vertex on the surface boundary slides along it: its target is the mean of its
two neighbours along the quad mesh's boundary, projected onto the boundary loop it lies on. On a
mesh with a crease graph (:func:`~layoutopt.surface.creases.creases_of`), a vertex on a crease
slides along its curve the same way, with the mean of its two neighbours on that curve. Fixed:
feature corners, boundary vertices of one quad (corners of the boundary), and constrained
vertices without two neighbours on their curve.

*Guard.* A move is taken only where no incident quad's scaled Jacobian (Verdict's,
:mod:`layoutopt.quads.quality`) drops below ``min(its value before,`` :data:`FLOOR` ``)``, none
turns over (its normal against its normal before the relaxation), none strays from the surface
(:func:`deviations`) beyond ``max(its value before,`` :data:`DEVIATION` ``mean quad edges)``,
and the surface normal at the new place is not against the old one (a projection onto another
sheet); otherwise the step is
halved, up to :data:`BACKTRACKS` times, and the vertex stays where it is when none passes. The
vertices are coloured so that no two of one colour share a quad; a colour moves at once, each of
its vertices checked with its neighbours fixed, so the guard is exact and the result
deterministic (greedy colouring in vertex order, colours in order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.errors import MeshError
from layoutopt.surface.creases import creases_of
from layoutopt.surface.mesh import TriMesh

#: Rounds of ``layoutopt quads`` (``--relax``) when not given.
ROUNDS = 0

#: The guard lets a quad's scaled Jacobian fall to this floor, never below its own value under it.
FLOOR = 0.7

#: The guard lets a quad's deviation from the surface (:func:`deviations`) grow to this fraction
#: of the mean quad edge, never beyond its own value above it (a sharp rim without a crease
#: graph, like the bunny's base, is otherwise cut off).
DEVIATION = 0.15

#: Fraction of the way to the target a vertex tries first.
STEP = 1.0

#: Step halvings before a vertex is left where it is for the round.
BACKTRACKS = 4

#: A quad vertex within this distance (a fraction of the mean quad edge) of a boundary or crease
#: edge lies on it: extraction puts such vertices exactly on the edge.
ON_CURVE = 1e-7

#: Code of :attr:`Relaxation.kind` per vertex.
FREE, FIXED = -1, -2


@dataclass(frozen=True)
class Relaxation:
    """A relaxed quad mesh.

    Attributes
    ----------
    V : (n, 3) float64
        The vertices after the rounds, on the surface.
    kind : (n,) int64
        :data:`FREE` (on the surface), :data:`FIXED`, or the curve (boundary loop or crease
        chain, :func:`constraint_curves`) the vertex slides along.
    moved : (rounds,) int64
        Vertices moved in each round.
    """

    V: np.ndarray
    kind: np.ndarray
    moved: np.ndarray

    def report(self) -> dict:
        """JSON-ready summary for the sidecar: rounds, the guard's bounds, vertices per kind and
        moved per round."""
        return {
            "rounds": len(self.moved),
            "floor": FLOOR,
            "deviation": DEVIATION,
            "fixed": int((self.kind == FIXED).sum()),
            "on_curves": int((self.kind >= 0).sum()),
            "moved": self.moved.tolist(),
        }


def relax_quads(V: np.ndarray, Q: np.ndarray, mesh: TriMesh, rounds: int) -> Relaxation:
    """Relax the quad mesh ``(V, Q)`` on ``mesh`` for ``rounds`` rounds (module docstring).

    Parameters
    ----------
    V : (n, 3) array of float
        Quad vertices on ``mesh``, in its coordinates.
    Q : (m, 4) array of int
        Quads, consistently oriented.
    mesh : TriMesh
        The surface; its crease graph, when attached, constrains the vertices on it.
    rounds : int
        ``>= 0``; 0 returns ``V`` unchanged.

    Returns
    -------
    Relaxation

    Raises
    ------
    MeshError
        ``Q`` is not an ``(m, 4)`` index array into ``V``, or ``rounds < 0``.

    Examples
    --------
    >>> r = relax_quads(quads.V, quads.Q, emb.mesh, rounds=3)
    >>> quality_summary(r.V, quads.Q)["aspect_mean"]
    """
    V = np.array(V, dtype=np.float64)
    Q = np.asarray(Q)
    if V.ndim != 2 or V.shape[1] != 3 or Q.ndim != 2 or Q.shape[1] != 4 or len(Q) == 0:
        raise MeshError(f"quad mesh has shapes {V.shape} and {Q.shape}, expected (n, 3), (m, 4)")
    if Q.dtype.kind not in "iu" or Q.min() < 0 or Q.max() >= len(V):
        raise MeshError(f"quad indices must be integers in 0..{len(V) - 1}")
    if rounds < 0:
        raise MeshError(f"relaxation rounds must be >= 0, got {rounds}")
    Q = Q.astype(np.int64)
    A, B, seg_curve = constraint_curves(mesh)
    kind, ends = _vertex_kinds(V, Q, A, B, seg_curve)
    mean_edge = float(np.linalg.norm(V[Q] - V[np.roll(Q, -1, axis=1)], axis=2).mean())
    ctx = _Context(
        mesh,
        Q,
        kind,
        ends,
        _unit_normals(V[Q]),
        A,
        B,
        seg_curve,
        DEVIATION * mean_edge,
    )
    vq = _vertex_quads(Q, len(V))
    groups = [_Group.of(Q, vq, m[kind[m] != FIXED]) for m in _colours(Q, vq)]
    moved = [sum(_move(V, ctx, g) for g in groups) for _ in range(rounds)]
    return Relaxation(V=V, kind=kind, moved=np.asarray(moved, np.int64))


def constraint_curves(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The curves vertices slide along: the boundary loops, then the crease chains.

    Returns
    -------
    A, B : (s, 3) float64
        End points of their edges.
    curve : (s,) int64
        Curve of each edge: boundary loops ``0 .. b - 1``, crease chains after them.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    E = mesh.E
    bnd = np.flatnonzero(mesh.is_boundary_edge)
    edges, curve = [bnd], [np.zeros(0, np.int64)]
    if len(bnd):
        n = mesh.num_vertices
        g = coo_matrix((np.ones(len(bnd)), (E[bnd, 0], E[bnd, 1])), shape=(n, n))
        _, label = connected_components(g, directed=False)
        _, loop = np.unique(label[E[bnd, 0]], return_inverse=True)
        curve = [loop.astype(np.int64)]
    offset = int(curve[0].max()) + 1 if len(bnd) else 0
    cg = creases_of(mesh)
    if cg is not None:
        for c, ids in enumerate(cg.chain_edges):
            edges.append(ids)
            curve.append(np.full(len(ids), offset + c, np.int64))
    e = np.concatenate(edges).astype(np.int64)
    return mesh.V[E[e, 0]], mesh.V[E[e, 1]], np.concatenate(curve)


def closest_on_segments(
    X: np.ndarray, A: np.ndarray, B: np.ndarray, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Closest point of each point on the segments ``A[j] B[j]``.

    Parameters
    ----------
    X : (k, 3) array of float
    A, B : (s, 3) array of float
    mask : (k, s) array of bool, optional
        Segments each point may use (at least one per point).

    Returns
    -------
    P : (k, 3) float64
    segment : (k,) int64
    distance : (k,) float64
    """
    D = B - A
    DD = np.maximum(np.einsum("sj,sj->s", D, D), np.finfo(float).tiny)
    P = np.zeros((len(X), 3))
    seg = np.zeros(len(X), np.int64)
    dist = np.zeros(len(X))
    for i0 in range(0, len(X), 256):  # chunks bound the (chunk, s, 3) temporaries
        Xi = X[i0 : i0 + 256]
        W = Xi[:, None, :] - A[None]
        t = np.clip(np.einsum("ksj,sj->ks", W, D) / DD, 0.0, 1.0)
        d2 = ((W - t[..., None] * D[None]) ** 2).sum(-1)
        if mask is not None:
            d2 = np.where(mask[i0 : i0 + 256], d2, np.inf)
        best = np.argmin(d2, axis=1)
        r = np.arange(len(Xi))
        seg[i0 : i0 + 256] = best
        P[i0 : i0 + 256] = A[best] + t[r, best, None] * D[best]
        dist[i0 : i0 + 256] = np.sqrt(d2[r, best])
    return P, seg, dist


def scaled_jacobians(P: np.ndarray) -> np.ndarray:
    """Verdict's scaled Jacobian of quads given by their corners (:mod:`layoutopt.quads.quality`
    states the formula), vectorized for the guard.

    Parameters
    ----------
    P : (m, 4, 3) array of float

    Returns
    -------
    (m,) float64
        In ``[-1, 1]``; ``-1`` for a quad with a zero-length edge or no normal.
    """
    e = np.roll(P, -1, axis=1) - P  # e_i = P_{i+1} - P_i
    n = np.cross(e[:, 0] - e[:, 2], e[:, 1] - e[:, 3])
    nn = np.linalg.norm(n, axis=1)
    L = np.linalg.norm(e, axis=2)
    prev = np.roll(e, 1, axis=1)  # e_{i-1}
    Lp = np.roll(L, 1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.einsum("mj,mkj->mk", n, np.cross(prev, e)) / (nn[:, None] * L * Lp)
    s = np.where(np.isfinite(s), s, -1.0)
    return np.clip(s.min(axis=1), -1.0, 1.0)


def deviations(P: np.ndarray, mesh: TriMesh) -> np.ndarray:
    """How far quads stray from the surface: per quad the largest distance from ``mesh`` of its
    centre and its edge midpoints, where a quad whose corners lie on the surface cuts across a
    ridge or a rim (its corners alone are on the surface by construction).

    Parameters
    ----------
    P : (m, 4, 3) array of float
        Quad corners.
    mesh : TriMesh

    Returns
    -------
    (m,) float64
    """
    X = np.concatenate([P.mean(axis=1)[:, None], 0.5 * (P + np.roll(P, -1, axis=1))], axis=1)
    d2, _, _ = mesh.aabb.squared_distance(mesh.V, mesh.F, X.reshape(-1, 3))
    return np.sqrt(np.asarray(d2).reshape(len(P), 5).max(axis=1))


def _unit_normals(P: np.ndarray) -> np.ndarray:
    """(m, 3) unit normals ``(e_0 - e_2) x (e_1 - e_3)`` of quads with corners ``P (m, 4, 3)``."""
    n = np.cross(P[:, 1] - P[:, 0] + P[:, 2] - P[:, 3], P[:, 2] - P[:, 1] + P[:, 3] - P[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), np.finfo(float).tiny)


def _vertex_kinds(
    V: np.ndarray, Q: np.ndarray, A: np.ndarray, B: np.ndarray, seg_curve: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex its kind (:attr:`Relaxation.kind`) and, for one on a curve, its two
    neighbours along it ``(n, 2)`` (``-1`` elsewhere)."""
    n = len(V)
    kind = np.full(n, FREE, np.int64)
    ends = np.full((n, 2), -1, np.int64)
    # Quad-mesh boundary: its edges have one quad; a vertex of one quad is a corner.
    he = np.stack([Q, np.roll(Q, -1, axis=1)], axis=-1).reshape(-1, 2)
    key = np.sort(he, axis=1)
    uniq, count = np.unique(key, axis=0, return_counts=True)
    quads_at = np.bincount(Q.ravel(), minlength=n)
    if not len(A):
        if (count == 1).any():
            raise MeshError("the quad mesh has a boundary and its surface has none")
        return kind, ends
    mean_edge = float(np.linalg.norm(V[he[:, 1]] - V[he[:, 0]], axis=1).mean())
    _, seg, dist = closest_on_segments(V, A, B)
    on = dist <= ON_CURVE * mean_edge
    kind[on] = seg_curve[seg[on]]
    # Neighbours along a curve: edge neighbours on the same curve, the edge's midpoint on it
    # too (a chord across a narrow strip between two points of the curve does not count); a
    # feature corner belongs to several curves, so the test is against the curve of the vertex.
    E = np.concatenate([uniq, uniq[:, ::-1]])
    E = E[kind[E[:, 0]] >= 0]
    if len(E):
        same = seg_curve[None, :] == kind[E[:, 0]][:, None]
        X = np.concatenate([V[E[:, 1]], 0.5 * (V[E[:, 0]] + V[E[:, 1]])])
        _, _, d = closest_on_segments(X, A, B, np.concatenate([same, same]))
        E = E[(d[: len(E)] <= ON_CURVE * mean_edge) & (d[len(E) :] <= ON_CURVE * mean_edge)]
    deg = np.bincount(E[:, 0], minlength=n)
    for a, b in E.tolist():
        if deg[a] == 2:
            ends[a, int(ends[a, 0] >= 0)] = b
    fixed = (kind >= 0) & ((deg != 2) | (quads_at == 1))
    kind[fixed] = FIXED
    ends[kind < 0] = -1
    cg_corner = _feature_corner_vertices(V, A, B, seg_curve, mean_edge)
    kind[cg_corner] = FIXED
    ends[cg_corner] = -1
    return kind, ends


def _feature_corner_vertices(
    V: np.ndarray, A: np.ndarray, B: np.ndarray, seg_curve: np.ndarray, mean_edge: float
) -> np.ndarray:
    """(n,) bool: vertices at an end point shared by two curves or ending one (feature corners,
    where a curve stops)."""
    P = np.concatenate([A, B])
    key, inv = np.unique(np.round(P, 12), axis=0, return_inverse=True)
    inv = inv.ravel()
    curves = np.concatenate([seg_curve, seg_curve])
    ends = np.bincount(inv, minlength=len(key))  # segment ends at each point
    pairs = np.unique(np.stack([inv, curves], axis=1), axis=0)
    n_curves = np.bincount(pairs[:, 0], minlength=len(key))
    corner = key[(ends != 2) | (n_curves > 1)]
    if not len(corner):
        return np.zeros(len(V), bool)
    d = np.linalg.norm(V[:, None, :] - corner[None], axis=2).min(axis=1)
    return d <= ON_CURVE * mean_edge


def _colours(Q: np.ndarray, vq: list[np.ndarray]) -> list[np.ndarray]:
    """Vertex sets no two of which share a quad (greedy, in vertex order; ``vq`` the quads at
    each vertex)."""
    n = len(vq)
    colour = np.full(n, -1, np.int64)
    for v in range(n):
        used = set(colour[Q[vq[v]]].ravel().tolist())
        c = 0
        while c in used:
            c += 1
        colour[v] = c
    return [np.flatnonzero(colour == c) for c in range(int(colour.max()) + 1)]


def _vertex_quads(Q: np.ndarray, n: int) -> list[np.ndarray]:
    """The quads at each vertex."""
    v = Q.ravel()
    order = np.argsort(v, kind="stable")
    ptr = np.concatenate([[0], np.cumsum(np.bincount(v, minlength=n))])
    return [order[a:b] // 4 for a, b in zip(ptr[:-1], ptr[1:])]


@dataclass(frozen=True)
class _Context:
    """What every move reads: the surface, the quads, the vertex kinds and curve neighbours
    (:func:`_vertex_kinds`), the quads' normals before the relaxation, the curves' edges
    (:func:`constraint_curves`) and the deviation every quad may reach (:data:`DEVIATION` mean
    quad edges)."""

    mesh: TriMesh
    Q: np.ndarray
    kind: np.ndarray
    ends: np.ndarray
    ref: np.ndarray
    A: np.ndarray
    B: np.ndarray
    seg_curve: np.ndarray
    deviation: float


@dataclass(frozen=True)
class _Group:
    """Vertices of one colour that may move, their incident quads flat, the member each belongs
    to and the member's corner in it."""

    members: np.ndarray
    quads: np.ndarray
    owner: np.ndarray
    slot: np.ndarray

    @staticmethod
    def of(Q: np.ndarray, vq: list[np.ndarray], members: np.ndarray) -> _Group:
        parts = [vq[v] for v in members.tolist()]
        quads = np.concatenate(parts) if parts else np.zeros(0, np.int64)
        owner = np.repeat(np.arange(len(members)), [len(p) for p in parts])
        slot = np.argmax(Q[quads] == members[owner][:, None], axis=1)
        return _Group(members, quads, owner, slot)


def _targets(V: np.ndarray, ctx: _Context, g: _Group) -> np.ndarray:
    """(k, 3) where the members of ``g`` head: the mean, over their quads, of their corner of the
    quad's best-fitting square (:func:`fitted_squares`)."""
    fit = fitted_squares(V[ctx.Q[g.quads]])[np.arange(len(g.quads)), g.slot]
    out = np.zeros((len(g.members), 3))
    np.add.at(out, g.owner, fit)
    return out / np.bincount(g.owner, minlength=len(g.members))[:, None]


def fitted_squares(P: np.ndarray) -> np.ndarray:
    """The square closest to each quad in its own plane: corners ``(m, 4, 3)``.

    In the quad's plane (normal ``(e_0 - e_2) x (e_1 - e_3)``, origin its centroid) the corners
    are complex numbers ``z_k``; the square ``a s_k`` with ``s_k = (-1, -1), (1, -1), (1, 1),
    (-1, 1)`` (counter-clockwise, like the quad) and ``a`` complex (rotation and scale) nearest
    in least squares has ``a = sum conj(s_k) z_k / sum |s_k|^2``. A vertex heading for the mean of
    its quads' squares makes every quad squarer (aspect, angles) at its own size and on its own
    plane; it pulls vertices off ridges and rims far less than the mean of the edge neighbours
    (``docs/evaluation.md``, "Relaxing the quad mesh").

    Parameters
    ----------
    P : (m, 4, 3) array of float
        Quad corners, counter-clockwise.

    Returns
    -------
    (m, 4, 3) float64
    """
    c = P.mean(axis=1)
    n = _unit_normals(P)
    a = P[:, 1] - P[:, 0] + P[:, 2] - P[:, 3]
    u = a - np.einsum("mj,mj->m", a, n)[:, None] * n
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), np.finfo(float).tiny)
    w = np.cross(n, u)
    D = P - c[:, None]
    z = np.einsum("mkj,mj->mk", D, u) + 1j * np.einsum("mkj,mj->mk", D, w)
    s = _SQUARE[:, 0] + 1j * _SQUARE[:, 1]
    f = ((np.conj(s)[None] * z).sum(axis=1) / 8.0)[:, None] * s[None]  # sum |s_k|^2 = 8
    return c[:, None] + f.real[..., None] * u[:, None] + f.imag[..., None] * w[:, None]


#: The reference square of :func:`fitted_squares`, counter-clockwise.
_SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _move(V: np.ndarray, ctx: _Context, g: _Group) -> int:
    """Move the vertices of ``g`` (no two share a quad) with the guard, ``V`` in place; returns
    how many moved."""
    members, mesh = g.members, ctx.mesh
    if not len(members):
        return 0
    X0 = V[members]
    on_curve = ctx.kind[members] >= 0
    target = _targets(V, ctx, g)
    target[on_curve] = V[ctx.ends[members[on_curve]]].mean(axis=1)
    _, face0, _ = mesh.aabb.squared_distance(mesh.V, mesh.F, X0)
    N0 = mesh.face_normals[face0]
    d = target - X0
    free = ~on_curve
    d[free] -= np.einsum("kj,kj->k", d[free], N0[free])[:, None] * N0[free]
    P = V[ctx.Q[g.quads]]
    bound = np.minimum(scaled_jacobians(P), FLOOR)
    stray = np.maximum(deviations(P, mesh), ctx.deviation)
    ref = ctx.ref[g.quads]
    pending = np.ones(len(members), bool)
    step = STEP
    for _ in range(BACKTRACKS + 1):
        idx = np.flatnonzero(pending)
        if not len(idx):
            break
        X = X0[idx] + step * d[idx]
        _, face, C = mesh.aabb.squared_distance(mesh.V, mesh.F, X)
        curve = on_curve[idx]
        X[~curve] = C[~curve]
        if curve.any():
            mask = ctx.kind[members[idx[curve]]][:, None] == ctx.seg_curve[None, :]
            X[curve] = closest_on_segments(X[curve], ctx.A, ctx.B, mask)[0]
        # A free vertex whose closest point turned the normal over jumped to another sheet.
        bad = np.zeros(len(members), bool)
        bad[idx] = ~curve & (np.einsum("kj,kj->k", mesh.face_normals[face], N0[idx]) <= 0.0)
        cand = np.zeros((len(members), 3))
        cand[idx] = X
        sel = pending[g.owner]
        Pn = P[sel].copy()
        Pn[np.arange(len(Pn)), g.slot[sel]] = cand[g.owner[sel]]
        ok = (
            (scaled_jacobians(Pn) >= bound[sel])
            & (np.einsum("kj,kj->k", _unit_normals(Pn), ref[sel]) > 0.0)
            & (deviations(Pn, mesh) <= stray[sel])
        )
        np.logical_or.at(bad, g.owner[sel], ~ok)
        good = idx[~bad[idx]]
        V[members[good]] = cand[good]
        pending[good] = False
        step *= 0.5
    return int((~pending).sum())
