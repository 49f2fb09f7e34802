"""The working mesh of an open surface: pinched boundary vertices and ear triangles split.

Cut meshes and scans carry boundary configurations the boundary machinery cannot pass (paper,
Appendix B: boundary arcs are boundary polylines, written as vertex passages over the inner
edges at each boundary vertex, ``docs/contracts.md``):

* a *pinched* vertex, where the surface touches itself at a boundary vertex (several fans of
  faces, so several pairs of boundary edges, meet there): the vertex is duplicated, one copy per
  fan, which is what the surface is as a manifold;
* an *ear*, a face with two boundary edges: the boundary vertex between them has a single face
  and no inner edge to pass; the ear's inner edge is split at its midpoint (the ear and the face
  across in two each), so the vertex gets two faces and an inner edge. (A split at the centroid
  would do too, but its angles of about 120 degrees give negative cotangent weights and the
  patches' harmonic maps flip.)

Both keep the surface exactly: the same point set, the same boundary polyline, the same area (up
to the round-off of the midpoints). The split is deterministic (same arrays in, same arrays out,
bit for bit), so a file loaded twice gives the same working mesh and an embedding saved on it
reloads. The working mesh *extends* the user's: its vertices ``0..n-1`` are the user's, in order
and at the same positions, then come the duplicates, then the midpoints; its faces ``0..m-1`` are
the user's faces or a piece of them (a split face keeps its index for one piece), then the other
pieces. A
:class:`BoundarySplit` records it, and translates surface points and fields between the two.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.surface.points import SurfacePoints

#: Bound on the split passes (each splits at least one edge; the ears take one pass, or a few
#: where ears share a face, and a new vertex stranded among boundary vertices one per face it
#: must cross to reach the interior).
MAX_PASSES = 64


@dataclass(frozen=True)
class BoundarySplit:
    """How a working mesh refines the user's mesh (module docstring).

    Attributes
    ----------
    F : (m, 3) int64
        The user's faces.
    num_vertices : int
        The user's vertex count ``n``.
    duplicate_of : (k,) int64
        The user vertex each duplicate (working vertices ``n..n+k-1``) copies.
    ears : (e,) int64
        The user faces that had two boundary edges.
    face_of : (m',) int64
        The user face each working face lies in.
    corner_bary : (m', 3, 3) float64
        Barycentric coordinates, in the user face ``face_of[f]``, of working face ``f``'s
        corners (rows).
    vertex_face, vertex_bary : (j,) int64, (j, 3) float64
        The new vertices (working vertices ``n+k..``, midpoints of ears' inner edges) as points
        of the user's faces.
    """

    F: np.ndarray
    num_vertices: int
    duplicate_of: np.ndarray
    ears: np.ndarray
    face_of: np.ndarray
    corner_bary: np.ndarray
    vertex_face: np.ndarray
    vertex_bary: np.ndarray

    @property
    def num_faces(self) -> int:
        return len(self.F)

    def to_user(self, points: SurfacePoints) -> SurfacePoints:
        """Points of the working mesh as points of the user's (same positions)."""
        M = self.corner_bary[points.face]
        return SurfacePoints(self.face_of[points.face], np.einsum("ki,kij->kj", points.bary, M))

    def from_user(self, points: SurfacePoints) -> SurfacePoints:
        """Points of the user's mesh as points of the working mesh (same positions): in a split
        user face, the piece where the point's coordinates are the least negative."""
        face = np.array(points.face, np.int64)
        bary = np.array(points.bary, np.float64)
        for u in np.unique(self.face_of[self.num_faces :]):  # the user faces split in pieces
            idx = np.flatnonzero(face == u)
            if len(idx) == 0:
                continue
            cand = np.flatnonzero(self.face_of == u)
            # b_user = b_work @ M  ->  b_work = b_user @ inv(M)
            W = np.einsum("kj,cji->cki", bary[idx], np.linalg.inv(self.corner_bary[cand]))
            best = np.argmax(W.min(axis=2), axis=0)
            face[idx] = cand[best]
            bary[idx] = W[best, np.arange(len(idx))]
        return SurfacePoints(face, bary)

    def vertex_field(self, field: np.ndarray) -> np.ndarray:
        """A per-vertex field of the user's mesh on the working mesh's vertices (copies on the
        duplicates, barycentric interpolation on the new vertices)."""
        field = np.asarray(field)
        new = np.einsum("ki,ki...->k...", self.vertex_bary, field[self.F[self.vertex_face]])
        return np.concatenate([field, field[self.duplicate_of], new.astype(field.dtype)])


def split_boundary(
    V: np.ndarray, F: np.ndarray
) -> tuple[np.ndarray, np.ndarray, BoundarySplit | None]:
    """The working mesh of ``(V, F)`` (module docstring), or the input and ``None`` when it has
    no pinched vertex and no ear.

    Parameters
    ----------
    V : (n, 3) float64
    F : (m, 3) int64
        Oriented faces. Non-manifold edges and inconsistent orientations are left as they are
        (the mesh's validation names them).

    Returns
    -------
    V2 : (n', 3) float64
    F2 : (m', 3) int64
    split : BoundarySplit or None
    """
    V = np.asarray(V, np.float64)
    F = np.asarray(F, np.int64)
    twin = _twins(F, len(V))
    if twin is None:
        return V, F, None
    duplicate_of, F2 = _unpinched(F, twin, len(V))
    ears = np.flatnonzero((twin < 0).reshape(-1, 3).sum(axis=1) >= 2)
    if len(duplicate_of) == 0 and len(ears) == 0:
        return V, F, None
    V2 = np.concatenate([V, V[duplicate_of]])
    face_of = np.arange(len(F))
    M = np.broadcast_to(np.eye(3), (len(F), 3, 3)).copy()
    new_face, new_bary = [], []
    first_new = len(V2)
    for _ in range(MAX_PASSES):
        tw = _twins(F2, len(V2))
        todo = _ear_edges(F2, tw)
        if len(todo) == 0:
            todo = _stranded_edges(V2, F2, tw, first_new)
        if len(todo) == 0:
            break
        V2, F2, face_of, M, nf, nb = _split_edges(V2, F2, tw, todo, face_of, M)
        new_face.append(nf)
        new_bary.append(nb)
    cat = np.concatenate
    vertex_face = cat(new_face) if new_face else np.zeros(0, np.int64)
    vertex_bary = cat(new_bary) if new_bary else np.zeros((0, 3))
    split = BoundarySplit(
        F.copy(), len(V), duplicate_of, ears, face_of, M, vertex_face, vertex_bary
    )
    return V2, F2, split


def _ear_edges(F: np.ndarray, twin: np.ndarray) -> np.ndarray:
    """Inner half-edges to split this pass: one per ear (its inner edge), none two of which
    touch a common face (the rest wait for the next pass)."""
    ear = np.flatnonzero((twin < 0).reshape(-1, 3).sum(axis=1) >= 2)
    used = np.zeros(len(F), bool)
    out = []
    for f in ear:
        inner = [3 * f + l for l in range(3) if twin[3 * f + l] >= 0]
        if not inner:
            continue  # a lone triangle: nothing to pass around
        h = inner[0]
        g = twin[h] // 3
        if used[f] or used[g]:
            continue
        used[f] = used[g] = True
        out.append(h)
    return np.asarray(out, np.int64)


def _stranded_edges(V: np.ndarray, F: np.ndarray, twin: np.ndarray, first_new: int) -> np.ndarray:
    """Inner half-edges to split so that every new vertex reaches an interior vertex of the
    user's mesh through interior vertices.

    A midpoint whose neighbours all lie on the boundary (the face across an ear's inner edge has
    its third vertex on the boundary too) has a harmonic image on the segment of a patch side
    they map to, and its faces are flat there (infinite distortion). Each such group of new
    vertices gets one edge opposite one of its vertices split, which links it to the vertex
    across: one whose far vertex is interior if there is one, else the longest (longest-edge
    bisection, which does not halve one sliver over and over).
    """
    n = len(V)
    on_boundary = np.zeros(n, bool)
    on_boundary[F.ravel()[twin < 0]] = True
    if on_boundary[:first_new].all():
        return np.zeros(0, np.int64)  # no interior to reach
    start, end = F.ravel(), np.roll(F, -1, axis=1).ravel()
    inner = ~on_boundary[start] & ~on_boundary[end]
    A = sp.coo_matrix((np.ones(inner.sum()), (start[inner], end[inner])), shape=(n, n))
    _, comp = connected_components(A, directed=False)
    reached = np.zeros(comp.max() + 1, bool)
    reached[comp[:first_new][~on_boundary[:first_new]]] = True
    stranded = ~on_boundary & ~reached[comp]
    stranded[:first_new] = False
    # half-edges opposite a stranded vertex (local edge l + 1 of its corner l), inner ones
    h = np.flatnonzero(stranded[start])
    o = 3 * (h // 3) + (h % 3 + 1) % 3
    keep = twin[o] >= 0
    h, o = h[keep], o[keep]
    t = twin[o]
    far = F.ravel()[3 * (t // 3) + (t % 3 + 2) % 3]
    length = np.linalg.norm(V[end[o]] - V[start[o]], axis=1)
    order = np.lexsort((-length, on_boundary[far], comp[start[h]]))  # per group: best first
    used = np.zeros(len(F), bool)
    done = np.zeros(comp.max() + 1, bool)
    out = []
    for i in order:
        g, fa, fb = comp[start[h[i]]], o[i] // 3, t[i] // 3
        if done[g] or used[fa] or used[fb]:
            continue
        used[fa] = used[fb] = done[g] = True
        out.append(o[i])
    return np.asarray(out, np.int64)


def _split_edges(V, F, twin, halfedges, face_of, M):
    """Split each inner half-edge's edge at its midpoint, and both its faces in two: the face of
    half-edge ``3 f + l`` (corners ``x = l``, ``y = l + 1``, ``z = l + 2``) becomes ``(x, mid, z)``
    (keeping its index) and ``(mid, y, z)`` (appended), and so does its twin's face."""
    h = np.concatenate([halfedges, twin[halfedges]])
    f, l = h // 3, h % 3
    x, y, z = F[f, l], F[f, (l + 1) % 3], F[f, (l + 2) % 3]
    k = len(halfedges)
    mid_id = len(V) + np.tile(np.arange(k), 2)
    Vn = np.concatenate([V, 0.5 * (V[x[:k]] + V[y[:k]])])
    Mx, My, Mz = M[f, l], M[f, (l + 1) % 3], M[f, (l + 2) % 3]
    Mm = 0.5 * (Mx + My)
    Fn = F.copy()
    Fn[f] = np.stack([x, mid_id, z], 1)
    Mn = M.copy()
    Mn[f] = np.stack([Mx, Mm, Mz], 1)
    Fn = np.concatenate([Fn, np.stack([mid_id, y, z], 1)])
    Mn = np.concatenate([Mn, np.stack([Mm, My, Mz], 1)])
    face_of = np.concatenate([face_of, face_of[f]])
    return Vn, Fn, face_of, Mn, face_of[f[:k]], Mm[:k]


def _twins(F: np.ndarray, n: int) -> np.ndarray | None:
    """(3m,) the opposite half-edge of each half-edge ``3 f + l`` (``-1`` on the boundary), or
    ``None`` when an edge is non-manifold or used twice in one direction."""
    start, end = F.ravel(), np.roll(F, -1, axis=1).ravel()
    code = start * n + end
    order = np.argsort(code, kind="stable")
    sorted_code = code[order]
    if (np.diff(sorted_code) == 0).any():
        return None
    rev = end * n + start
    pos = np.minimum(np.searchsorted(sorted_code, rev), len(code) - 1)
    return np.where(sorted_code[pos] == rev, order[pos], -1)


def _unpinched(F: np.ndarray, twin: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Duplicate every vertex with several fans (corners linked across inner edges), one copy per
    fan after the first (the fan of its smallest corner keeps the vertex).

    Returns
    -------
    duplicate_of : (k,) int64
        The vertex each copy duplicates, in the order of the copies.
    F2 : (m, 3) int64
        The faces with each corner on its fan's copy.
    """
    m = len(F)
    corner = np.arange(3 * m)
    inner = np.flatnonzero(twin >= 0)
    # half-edge 3 f + l leaves corner 3 f + l; its twin arrives at that vertex in the twin's face
    # at the corner after the twin's start
    t = twin[inner]
    arrive = 3 * (t // 3) + (t % 3 + 1) % 3
    A = sp.coo_matrix((np.ones(len(inner)), (inner, arrive)), shape=(3 * m, 3 * m))
    _, fan = connected_components(A, directed=False)
    vertex = F.ravel()
    # first corner of each fan, and the fans of each vertex in the order of their first corner
    first = np.full(fan.max() + 1, 3 * m, np.int64)
    np.minimum.at(first, fan, corner)
    fans = np.unique(np.stack([vertex[first], first], 1), axis=0)  # (vertex, first corner) sorted
    new_vertex = np.flatnonzero(np.r_[False, fans[1:, 0] == fans[:-1, 0]])
    duplicate_of = fans[new_vertex, 0]
    label = np.full(3 * m + 1, -1, np.int64)
    label[fans[new_vertex, 1]] = n + np.arange(len(new_vertex))
    copy = label[first[fan]]
    F2 = np.where(copy >= 0, copy, vertex).reshape(-1, 3)
    return duplicate_of, F2
