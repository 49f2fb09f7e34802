"""Layout nodes and arcs on the surface boundary (paper, Appendix B, "Target surface with boundary").

Nodes on the layout's boundary loops are *boundary points* (``docs/contracts.md``): they sit on
boundary edges of the surface and move only along the boundary, by the component of their update
along their boundary edge, walked over successive boundary edges
(:meth:`~layoutopt.surface.boundary.Boundary.walk`); the walk's faces extend the sleeves of their
inner segments like a trace does. A segment of a boundary arc is not a geodesic: its path is the
boundary polyline between its two nodes, which in the :class:`~layoutopt.embedding.geodesic.PathSet`
form is a run of vertex passages, one per boundary vertex passed (its crossings of the inner
edges at that vertex, flagged with it and ``T_EPS`` off it, constant), so the overlay snaps them
onto the boundary vertices and the arc's overlay edges are the boundary edges themselves.
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding._geodesic_common import WF_LX, WF_LY, WF_RX, WF_RY, WI_RV
from layoutopt.embedding._shorten_kernels import new_ws, portals, unfold
from layoutopt.embedding.geodesic import T_EPS, GeodesicSolver, PathSet, _as_csr, _ranges
from layoutopt.embedding.trace import TraceSet
from layoutopt.errors import EmbeddingError
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.points import INSIDE_EPS, NODE_MARGIN, SurfacePoints

#: Smallest parameter of a walked boundary node along its boundary edge, from either end: like
#: a traced node's inside margin, it keeps every node off the mesh vertices.
WALK_MARGIN = INSIDE_EPS


def boundary_locations(
    mesh, nodes: SurfacePoints, ids: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Boundary half-edge and parameter of the nodes ``ids``, which must be boundary points.

    Raises
    ------
    EmbeddingError
        A node that is not on a boundary edge of the surface.
    """
    h, s = boundary_of(mesh).locate(nodes[ids])
    if (h < 0).any():
        i = int(ids[np.flatnonzero(h < 0)[0]])
        raise EmbeddingError(
            f"node {i} is on the layout boundary but not on a boundary edge of the surface "
            "(a barycentric coordinate must be exactly 0 there)"
        )
    return h, s


def boundary_tangents(mesh, nodes: SurfacePoints, ids: np.ndarray) -> np.ndarray:
    """(k, 2) unit direction of the boundary (forward along its loop) at the nodes ``ids``, in
    their faces' frames."""
    return boundary_of(mesh).tangents(boundary_locations(mesh, nodes, ids)[0])


def boundary_paths(
    solver: GeodesicSolver, a: SurfacePoints, b: SurfacePoints, forward: np.ndarray
) -> PathSet:
    """Paths along the surface boundary from ``a[i]`` to ``b[i]`` (module docstring).

    Parameters
    ----------
    solver : GeodesicSolver
        The mesh's engine (its packed arrays unfold the sleeves).
    a, b : SurfacePoints
        ``S`` boundary points, pairwise on one loop.
    forward : (S,) bool
        Walk from ``a`` to ``b`` along the loop's direction, else against it.

    Returns
    -------
    PathSet
        Every crossing a flagged vertex passage; ``lengths`` the arc lengths along the boundary.
    """
    mesh = solver.mesh
    bd = boundary_of(mesh)
    ha, sa = bd.locate(a)
    hb, sb = bd.locate(b)
    if (ha < 0).any() or (hb < 0).any():
        raise EmbeddingError("a segment of a boundary arc ends off the surface boundary")
    S = len(a)
    faces_l, edges_l, verts_l, lengths = [], [], [], np.zeros(S)
    for i in range(S):
        if forward[i]:
            f, e, v, lengths[i] = bd.path(ha[i], sa[i], hb[i], sb[i])
        else:
            f, e, v, lengths[i] = bd.path(hb[i], sb[i], ha[i], sa[i])
            f, e, v = f[::-1], e[::-1], v[::-1]
        faces_l.append(np.ascontiguousarray(f))
        edges_l.append(e)
        verts_l.append(v)
    return passage_paths(solver, a, b, faces_l, edges_l, verts_l, lengths)


def passage_paths(
    solver: GeodesicSolver,
    a: SurfacePoints,
    b: SurfacePoints,
    faces_l: list[np.ndarray],
    edges_l: list[np.ndarray],
    verts_l: list[np.ndarray],
    lengths: np.ndarray,
) -> PathSet:
    """The :class:`PathSet` of paths made of vertex passages only: segment ``i`` runs from
    ``a[i]`` (in ``faces_l[i][0]``) to ``b[i]`` (in ``faces_l[i][-1]``) through the sleeve
    ``faces_l[i]``, crossing ``edges_l[i]``, each flagged with its vertex ``verts_l[i]``
    (``T_EPS`` off it, constant); ``lengths`` the paths' lengths. Boundary paths (above) and
    crease paths (:mod:`layoutopt.embedding.creases`) are of this kind."""
    mesh = solver.mesh
    MI, MF, _ = solver.packed
    E = mesh.E
    S = len(a)
    cap = max([len(f) for f in faces_l] + [1])
    WF, WI, _ = new_ws(cap)
    k_all = sum(len(e) for e in edges_l)
    E2 = np.empty((k_all, 2, 2))
    A2 = np.empty((S, 3, 2))
    B2 = np.empty((S, 3, 2))
    r = 0
    for i in range(S):
        f, e = faces_l[i], edges_l[i]
        k = len(e)
        unfold(f, k + 1, MI, MF, WF, WI)
        portals(f, k, MI, WF, WI)
        A2[i] = WF[0, :6].reshape(3, 2)
        B2[i] = WF[k, :6].reshape(3, 2)
        right = WF[:k, WF_RX : WF_RY + 1]
        left = WF[:k, WF_LX : WF_LY + 1]
        first_is_right = (E[e, 0] == WI[:k, WI_RV])[:, None]
        E2[r : r + k, 0] = np.where(first_is_right, right, left)
        E2[r : r + k, 1] = np.where(first_is_right, left, right)
        r += k
    edges = np.concatenate(edges_l) if S else np.zeros(0, np.int64)
    vertex = np.concatenate(verts_l) if S else np.zeros(0, np.int64)
    t = np.where(vertex == E[edges, 0], T_EPS, 1.0 - T_EPS)
    D = E2[:, 1] - E2[:, 0]
    P = E2[:, 0] + t[:, None] * D
    Q = P + np.stack([-D[:, 1], D[:, 0]], axis=1)
    off = np.concatenate([[0], np.cumsum([len(e) for e in edges_l])]).astype(np.int64)
    no = np.zeros(k_all, bool)
    arrays = (
        np.concatenate(faces_l) if S else np.zeros(0, np.int64),
        off,
        edges.astype(np.int64),
        t,
        vertex.astype(np.int64),
        E2,
        P,
        Q,
        no,
        no.copy(),
        A2,
        B2,
        lengths,
        np.zeros(S, np.int64),
    )
    return PathSet(mesh, a, b, arrays)


def merge_paths(is_second: np.ndarray, first: PathSet | None, second: PathSet | None) -> PathSet:
    """One :class:`PathSet` of ``S`` segments: segment ``i`` from ``second`` where
    ``is_second[i]``, from ``first`` otherwise, both in segment order (``None`` for none)."""
    is_second = np.asarray(is_second, bool)
    parts = [p for p in (first, second) if p is not None and len(p)]
    both = parts[0] if len(parts) == 1 else PathSet.concatenate(parts)
    n_first = int((~is_second).sum())
    perm = np.empty(len(is_second), np.int64)
    perm[~is_second] = np.arange(n_first)
    perm[is_second] = n_first + np.arange(int(is_second.sum()))
    return both if len(parts) == 1 else both.select(perm)


def take_sleeves(sleeves, S: int, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR ``(faces, offsets)`` of the sleeves ``idx`` of ``S`` (a list or a CSR tuple)."""
    faces, off = _as_csr(sleeves, S)
    cnt = np.diff(off)[idx]
    return faces[_ranges(off[idx], cnt)], np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)


def walk_boundary_nodes(
    mesh, walks: TraceSet, nodes: SurfacePoints, ids: np.ndarray, deltas: np.ndarray
) -> TraceSet:
    """``walks`` (one trace per node) with the rows ``ids`` replaced by walks along the boundary.

    Node ``ids[i]`` moves by the component of ``deltas[ids[i]]`` along its boundary edge; its
    transport is the rotation from its old edge direction to its new one, so a moment along the
    boundary stays along it.
    """
    bd = boundary_of(mesh)
    h, s = boundary_locations(mesh, nodes, ids)
    t0 = bd.tangents(h)
    h2, s2, wf, wo = bd.walk(h, s, np.einsum("ij,ij->i", deltas[ids], t0), WALK_MARGIN)
    return walks.with_walks(ids, bd.points(h2, s2), wf, wo, (t0, bd.tangents(h2)), deltas)


def place_on_boundary(
    emb, X: np.ndarray, arc: np.ndarray, face: np.ndarray, bary: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """New arc samples ``(face, bary)`` at ``X`` with those of boundary arcs (``arc``: the arc of
    each) moved to their closest points on their arc's boundary loop, at least ``NODE_MARGIN``
    from its vertices (:func:`~layoutopt.embedding.resample.resample`'s samples)."""
    lay = emb.layout
    on = np.flatnonzero(lay.is_boundary_arc[arc])
    if not len(on):
        return face, bary
    bd = boundary_of(emb.mesh)
    start = np.array([a[0] for a in lay.arcs], np.int64)[arc[on]]
    loops = bd.loop[boundary_locations(emb.mesh, emb.nodes, start)[0]]
    h, s, _ = bd.closest(X[on], loops)
    pts = bd.points(h, np.clip(s, NODE_MARGIN, 1.0 - NODE_MARGIN))
    face, bary = face.copy(), bary.copy()
    face[on], bary[on] = pts.face, pts.bary
    return face, bary
