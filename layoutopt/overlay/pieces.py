"""The path pieces of an embedding's segments, one straight piece per target face a segment
passes through, checked for consistency, with vertex passages snapped onto their vertices (paper,
Section 4.2).

*Vertex passages.* Where a path passes through a (saddle) target vertex ``v`` the geodesic engine
reports the crossings of the edges at ``v`` on the sleeve's side, ``T_EPS`` off ``v`` and flagged
with ``v`` (``vertex``, ``docs/contracts.md``). Kept as crossings they leave ``v`` about 1e-11
from the arc, with slivers of area ratio 1e-18 around it that ruin the harmonic map of the patch
(Laplacian condition about 1e10). So :func:`build` snaps every such run of crossings onto ``v``:
the overlay vertex is ``v`` itself (a constant ``MESH_VERTEX``), the pieces inside the fan of the
passage have length zero and disappear (those faces stay whole), and the pieces next to it run
from a crossing or node to the face corner ``v``. A piece between two passages (or a passage and
a crossing of an edge at it) runs along a target edge: it is that target edge (piece), not part of
a face's arrangement. Two passages at one vertex mean that the arcs touch there: invalid. One
exception: a node that sits on a target vertex (a cage corner placed there and pushed
``INSIDE_EPS`` into a face) starts several of its segments with a run at that vertex; snapped,
their first pieces would coincide, so such runs stay crossings.
"""

from __future__ import annotations

import numpy as np

from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints


class Malformed(Exception):
    """Inputs that do not describe paths of the layout's segments on the mesh."""


class Pieces:
    """Path pieces (one straight piece per face a segment passes through), checked for consistency.

    Segment ``s`` has ``cnt[s] + 1`` raw pieces, one per sleeve face. With vertex passages snapped
    onto their vertices, the pieces inside the fan of a passage have length zero and are dropped;
    the others are kept, in segment order: piece ``j`` runs from overlay vertex ``pu`` to ``pw``
    inside target face ``pface``, and ``first[s]`` / ``last[s]`` are the pieces at the segment's
    nodes (never dropped, nodes are strictly inside faces). Pieces with ``along >= 0`` run along
    that target edge (both ends on it); they are target-edge pieces of the overlay, not part of
    any face's arrangement.
    """

    def __init__(self, mesh, layout, nodes, offsets, edges, t, vertex, end_faces=None):
        n, N = mesh.num_vertices, int(layout.num_nodes)
        segments, offsets, edges, t, vertex, kseg = _checked_input(
            mesh, layout, nodes, offsets, edges, t, vertex
        )
        S, K = len(segments), len(edges)
        if end_faces is None:
            end_faces = (nodes.face[segments[:, 0]], nodes.face[segments[:, 1]])
        cnt, pstart, pseg, first, last, kprev, knext, pface = _raw_pieces(
            mesh, end_faces, segments, offsets, edges, kseg
        )
        a, b = segments[pseg, 0], segments[pseg, 1]
        flagged = vertex >= 0
        any_flagged = bool(flagged.any())
        run_of, rv, rs, node_at_vertex = _passage_runs(vertex, kseg, offsets, segments, n)
        self.runs_at_nodes = int(node_at_vertex.sum())

        # ---- overlay vertices: snapped crossings are their target vertex
        snapped = flagged.copy()
        snapped[flagged] = ~node_at_vertex[run_of[flagged]]
        kept_cross = np.flatnonzero(~snapped)
        K1 = len(kept_cross)
        cross_vid = np.where(snapped, vertex, n + np.cumsum(~snapped) - 1)
        nbase_node = n + K1
        # index K (one past the end) stands for "no crossing" at the ends of a segment
        cvx = np.append(cross_vid, -1)
        pu = np.where(first, nbase_node + a, cvx[kprev])
        pw = np.where(last, nbase_node + b, cvx[knext])
        keep = np.flatnonzero(pu != pw)  # pieces inside a passage's fan have length zero
        new_id = np.cumsum(pu != pw) - 1
        self.first = new_id[pstart]
        self.last = new_id[pstart + cnt]
        pu, pw, pseg, pface = pu[keep], pw[keep], pseg[keep], pface[keep]

        # ---- each target vertex carries at most one snapped passage, else the arcs touch there
        self.touch = _first_touch(rv, rs, node_at_vertex)

        # ---- nodes on boundary edges of the surface split those edges like crossings
        self.bnode, self.bedge, self.bt = _boundary_nodes(mesh, layout, nodes)
        self.node_edge = -np.ones(N, np.int64)
        self.node_edge[self.bnode] = self.bedge

        # ---- pieces along a target edge: both ends on one side of their face
        self.along = -np.ones(len(pu), np.int64)
        if any_flagged or len(self.bnode):
            self._find_along(mesh, edges, pu, pw, pface, kept_cross, nbase_node)

        self.segments, self.offsets, self.edges, self.t = segments, offsets, edges, t
        self.vertex, self.snapped, self.kept_cross, self.kseg = vertex, snapped, kept_cross, kseg
        self.cross_vid, self.nbase_node = cross_vid, nbase_node
        self.pu, self.pw, self.pseg, self.pface = pu, pw, pseg, pface
        self.n, self.K, self.K1, self.N, self.S = n, K, K1, N, S

    def _find_along(self, mesh, edges, pu, pw, pface, kept_cross, nbase_node):
        """Set :attr:`along` for pieces whose ends are two face corners, or a corner and a
        crossing of an edge at it (only snapped passages put pieces' ends on corners)."""
        n, K1, E = mesh.num_vertices, len(kept_cross), mesh.E
        is_v_u, is_v_w = pu < n, pw < n
        is_c_u = ~is_v_u & (pu < nbase_node)
        is_c_w = ~is_v_w & (pw < nbase_node)
        flat_u = kept_cross[np.clip(pu - n, 0, max(K1 - 1, 0))] if K1 else np.zeros_like(pu)
        flat_w = kept_cross[np.clip(pw - n, 0, max(K1 - 1, 0))] if K1 else np.zeros_like(pw)
        along = self.along
        vv = np.flatnonzero(is_v_u & is_v_w)
        if len(vv):
            fe = mesh.FE[pface[vv]]
            ends = E[fe]
            u, w = pu[vv, None], pw[vv, None]
            hit = ((ends[..., 0] == u) & (ends[..., 1] == w)) | (
                (ends[..., 0] == w) & (ends[..., 1] == u)
            )
            along[vv] = fe[np.arange(len(vv)), np.argmax(hit, axis=1)]
        for v_end, c_end, flat, vid in (
            (is_v_u, is_c_w, flat_w, pu),
            (is_v_w, is_c_u, flat_u, pw),
        ):
            vc = np.flatnonzero(v_end & c_end)
            e = edges[flat[vc]]
            on = (E[e] == vid[vc, None]).any(axis=1)
            along[vc[on]] = e[on]
        if not len(self.bnode):
            return
        # a node on a boundary edge with a corner of that edge or another node on it
        N = len(self.node_edge)
        ne_u = np.where(pu >= nbase_node, self.node_edge[np.clip(pu - nbase_node, 0, N - 1)], -1)
        ne_w = np.where(pw >= nbase_node, self.node_edge[np.clip(pw - nbase_node, 0, N - 1)], -1)
        for ne_x, vid, is_v in ((ne_u, pw, is_v_w), (ne_w, pu, is_v_u)):
            nv = np.flatnonzero((ne_x >= 0) & is_v)
            on = (E[ne_x[nv]] == vid[nv, None]).any(axis=1)
            along[nv[on]] = ne_x[nv[on]]
        nn = np.flatnonzero((ne_u >= 0) & (ne_u == ne_w))
        along[nn] = ne_u[nn]


def is_open(mesh: TriMesh, layout) -> bool:
    """An open layout on a surface with boundary: its boundary arcs run along the boundary (a
    closed layout drawn on an open surface keeps the closed rules)."""
    return bool(mesh.boundary_loops and getattr(layout, "num_boundary_loops", 0))


def _boundary_nodes(mesh: TriMesh, layout, nodes: SurfacePoints) -> tuple[np.ndarray, ...]:
    """Nodes on boundary edges of the surface (boundary points, ``docs/contracts.md``) of an open
    layout: ids, their edges and their parameters from ``E[e, 0]`` to ``E[e, 1]``."""
    ids, e, t = _interior_edge_nodes(mesh, nodes)
    if is_open(mesh, layout):
        bd = boundary_of(mesh)
        h, s = bd.locate(nodes)
        bids = np.flatnonzero(h >= 0)
        be = bd.edge[h[bids]]
        bt = np.where(mesh.E[be, 0] == bd.start[h[bids]], s[bids], 1.0 - s[bids])
        ids, e, t = np.concatenate([bids, ids]), np.concatenate([be, e]), np.concatenate([bt, t])
        order = np.argsort(ids, kind="stable")
        ids, e, t = ids[order], e[order], t[order]
    if not ((t > 0) & (t < 1)).all():
        i = int(ids[np.flatnonzero(~((t > 0) & (t < 1)))[0]])
        raise Malformed(f"node {i} sits on a target vertex at the end of its boundary edge")
    return ids, e, t


def _interior_edge_nodes(mesh: TriMesh, nodes: SurfacePoints) -> tuple[np.ndarray, ...]:
    """Nodes on inner edges of the surface (crease points, ``docs/contracts.md``: a barycentric
    coordinate exactly 0 opposite an edge with two faces): ids, edges and parameters from
    ``E[e, 0]``. They split their edge in both its faces, like a crossing."""
    zero = nodes.bary == 0.0
    ids = np.flatnonzero(zero.any(axis=1))
    if not len(ids):
        return ids, np.zeros(0, np.int64), np.zeros(0)
    j = np.argmax(zero[ids], axis=1)
    lo = (j + 1) % 3
    f = nodes.face[ids]
    e = mesh.FE[f, lo]
    inner = (mesh.EF[e] >= 0).all(axis=1)
    ids, j, lo, f, e = ids[inner], j[inner], lo[inner], f[inner], e[inner]
    first_is_e0 = mesh.F[f, lo] == mesh.E[e, 0]
    b = nodes.bary[ids]
    r = np.arange(len(ids))
    t = np.where(first_is_e0, b[r, (lo + 1) % 3], b[r, lo])
    return ids, e, t


def _checked_input(mesh, layout, nodes, offsets, edges, t, vertex) -> tuple[np.ndarray, ...]:
    """The inputs of :class:`Pieces` as int64 / float64 arrays, checked (:class:`Malformed` names
    the first problem), and the segment of every crossing ``kseg (K,)``."""
    n, m, ne = mesh.num_vertices, mesh.num_faces, mesh.num_edges
    segments = np.asarray(layout.segments)
    if segments.ndim != 2 or segments.shape[1] != 2 or segments.dtype.kind not in "iu":
        raise Malformed(f"layout segments have shape {segments.shape}, expected (S, 2) int")
    S = len(segments)
    N = int(layout.num_nodes)
    offsets = np.asarray(offsets)
    edges = np.asarray(edges)
    t = np.asarray(t, dtype=np.float64)
    if offsets.shape != (S + 1,) or offsets.dtype.kind not in "iu":
        raise Malformed(f"offsets has shape {offsets.shape}, expected ({S + 1},) int")
    if edges.ndim != 1 or edges.dtype.kind not in "iu" or t.shape != edges.shape:
        raise Malformed(f"edges {edges.shape} and t {t.shape} must be equal-length 1D arrays")
    K = len(edges)
    if offsets[0] != 0 or offsets[-1] != K or (np.diff(offsets) < 0).any():
        raise Malformed(f"offsets must rise from 0 to {K}")
    if K and (edges.min() < 0 or edges.max() >= ne):
        raise Malformed(f"a crossed edge id is outside 0..{ne - 1}")
    if not (np.isfinite(t).all() and ((t > 0) & (t < 1)).all()):
        k = int(np.flatnonzero(~((t > 0) & (t < 1)))[0])
        raise Malformed(f"crossing {k} has t = {t[k]!r}, outside (0, 1)")
    if len(nodes) != N:
        raise Malformed(f"{len(nodes)} node points for {N} layout nodes")
    if N and (nodes.face.min() < 0 or nodes.face.max() >= m):
        raise Malformed(f"a node face id is outside 0..{m - 1}")
    if nodes.bary.shape != (N, 3) or not np.isfinite(nodes.bary).all():
        raise Malformed("node barycentrics must be finite, shape (N, 3)")
    if S and (segments.min() < 0 or segments.max() >= N):
        raise Malformed(f"a segment references a node outside 0..{N - 1}")
    offsets = offsets.astype(np.int64)
    edges = edges.astype(np.int64)
    segments = segments.astype(np.int64)
    kseg = np.repeat(np.arange(S), np.diff(offsets))
    if vertex is None:
        vertex = -np.ones(K, np.int64)
    else:
        vertex = np.asarray(vertex)
        if vertex.shape != (K,) or (K and vertex.dtype.kind not in "iu"):
            raise Malformed(f"vertex has shape {vertex.shape}, expected ({K},) int")
        vertex = vertex.astype(np.int64)
        if K and (vertex.min() < -1 or vertex.max() >= n):
            raise Malformed(f"a vertex passage is outside -1..{n - 1}")
        flagged = np.flatnonzero(vertex >= 0)
        off_edge = ~(mesh.E[edges[flagged]] == vertex[flagged, None]).any(axis=1)
        if off_edge.any():
            k = int(flagged[np.flatnonzero(off_edge)[0]])
            raise Malformed(
                f"segment {kseg[k]}: its crossing {k - offsets[kseg[k]]} passes through target "
                f"vertex {vertex[k]}, which is not an end of its edge {edges[k]}"
            )
    return segments, offsets, edges, t, vertex, kseg


def _raw_pieces(mesh, end_faces, segments, offsets, edges, kseg) -> tuple[np.ndarray, ...]:
    """One raw piece per sleeve face, in segment order, with its target face; checks that
    consecutive crossings bound one face and that every crossing joins the faces on its sides.

    Returns ``cnt (S,)`` crossings per segment, ``pstart (S,)`` first raw piece of each segment,
    and per raw piece its segment ``pseg``, whether it is the segment's ``first`` / ``last``,
    the crossings before and after it ``kprev`` / ``knext`` (flat ids) and its face ``pface``.
    """
    S, K = len(segments), len(edges)
    cnt = np.diff(offsets)
    pstart = offsets[:-1] + np.arange(S)
    pseg = np.repeat(np.arange(S), cnt + 1)
    j = np.arange(K + S) - pstart[pseg]
    first, last = j == 0, j == cnt[pseg]
    kprev, knext = offsets[pseg] + j - 1, offsets[pseg] + j
    fa, fb = (np.asarray(f, np.int64)[pseg] for f in end_faces)
    EF = mesh.EF
    pface = np.where(first, fa, fb)
    single = first & last
    if (fa[single] != fb[single]).any():
        s = int(pseg[single][np.flatnonzero(fa[single] != fb[single])[0]])
        raise Malformed(
            f"segment {s} crosses no edge but its ends lie in different faces "
            f"{end_faces[0][s]} and {end_faces[1][s]}"
        )
    mid = np.flatnonzero(~first & ~last)
    if len(mid):
        e1, e2 = edges[kprev[mid]], edges[knext[mid]]
        A, B = EF[e1], EF[e2]
        in_b = (A[:, :, None] == B[:, None, :]).any(axis=2) & (A >= 0)
        common = np.where(in_b[:, 0], A[:, 0], np.where(in_b[:, 1], A[:, 1], -1))
        bad = (common < 0) | (e1 == e2)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            s, jj = int(pseg[mid[i]]), int(j[mid[i]])
            raise Malformed(
                f"segment {s}: its crossings {jj - 1} and {jj} on target edges "
                f"{e1[i]} and {e2[i]} do not bound one face"
            )
        pface[mid] = common
    before = pface[np.arange(K) + kseg]
    after = pface[np.arange(K) + kseg + 1]
    ef = EF[edges]
    ok = ((before == ef[:, 0]) & (after == ef[:, 1])) | ((before == ef[:, 1]) & (after == ef[:, 0]))
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        s = int(kseg[k])
        raise Malformed(
            f"segment {s}: its crossing {k - offsets[s]} on target edge {edges[k]} does not "
            f"join its faces {before[k]} and {after[k]}"
        )
    return cnt, pstart, pseg, first, last, kprev, knext, pface


def _passage_runs(vertex, kseg, offsets, segments, n) -> tuple[np.ndarray, ...]:
    """Runs of crossings flagged with one vertex, in one segment: the run of each flagged
    crossing ``run_of``, per run its vertex ``rv`` and segment ``rs``, and ``node_at_vertex``,
    the runs that stay crossings because their node sits on the vertex."""
    flagged = vertex >= 0
    same_prev = np.r_[False, flagged[1:] & (vertex[1:] == vertex[:-1]) & (kseg[1:] == kseg[:-1])]
    same_next = np.r_[same_prev[1:], False]
    run_start = np.flatnonzero(flagged & ~same_prev)
    run_end = np.flatnonzero(flagged & ~same_next)
    run_of = np.cumsum(flagged & ~same_prev) - 1  # run of each flagged crossing
    rv, rs = vertex[run_start], kseg[run_start]
    # A node that sits on a target vertex (a cage corner placed there, pushed INSIDE_EPS into
    # a face) starts several segments with a run at that vertex. Snapped, their first pieces
    # would coincide; these runs stay crossings, T_EPS off the vertex.
    at_a = run_start == offsets[rs]
    at_b = run_end == offsets[rs + 1] - 1
    key = np.concatenate(
        [segments[rs[at_a], 0] * n + rv[at_a], segments[rs[at_b], 1] * n + rv[at_b]]
    )
    key_run = np.concatenate([np.flatnonzero(at_a), np.flatnonzero(at_b)])
    _, inv, kcount = np.unique(key, return_inverse=True, return_counts=True)
    node_at_vertex = np.zeros(len(run_start), bool)
    node_at_vertex[key_run[kcount[inv] > 1]] = True
    return run_of, rv, rs, node_at_vertex


def _first_touch(rv, rs, node_at_vertex) -> tuple[int, int, int] | None:
    """``(vertex, segment, segment)`` of the first target vertex with two snapped passages (the
    arcs touch there), or ``None``."""
    live = np.flatnonzero(~node_at_vertex)
    order = live[np.lexsort((live, rv[live]))]
    dup = np.flatnonzero(rv[order[1:]] == rv[order[:-1]])
    touch = None
    if len(dup):
        i = dup[0]
        touch = (int(rv[order[i]]), int(rs[order[i]]), int(rs[order[i + 1]]))
    return touch
