"""Layout nodes on feature curves (issue 22, item 3): crease nodes walk along their curve.

A node that is a crease point (:mod:`layoutopt.surface.creases`, ``docs/contracts.md``) moves by
the component of its update along its crease edge, walked over the curve's edges on the side of
its own face, and never past a feature corner; a node pinned at a feature corner does not move.
Its segments leave it on either side of the crease: a segment's path starts (or ends) in the face
of the node's edge on the side the segment leaves to, with the node written in that face
(:attr:`PathSet.a` / :attr:`PathSet.b` of that segment), so no path crosses the node's own edge
at the node. Sleeves of the segments on the other side get the walk beside the curve on that
side.
"""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.geodesic import PathSet, _as_csr, _ranges
from layoutopt.embedding.trace import TraceSet
from layoutopt.errors import EmbeddingError
from layoutopt.surface.creases import PIN_MARGIN, CreaseGraph
from layoutopt.surface.points import INSIDE_EPS, NODE_MARGIN, SurfacePoints

#: Smallest edge parameter of a walked crease node from either end of its edge.
WALK_MARGIN = INSIDE_EPS


def walk_crease_nodes(
    cg: CreaseGraph,
    walks: TraceSet,
    nodes: SurfacePoints,
    ids: np.ndarray,
    edges: np.ndarray,
    deltas: np.ndarray,
) -> tuple[TraceSet, np.ndarray, np.ndarray]:
    """``walks`` with the rows ``ids`` (crease nodes on ``edges``) replaced by walks along their
    curves; also the new edges and the old faces' sides' walks are the caller's
    (:func:`other_side_walks`). Returns the walks, the nodes' new edges and their new faces."""
    face = nodes.face[ids]
    _, t = cg.locate(nodes[ids])
    T0 = cg.tangents(edges, face)
    length = np.einsum("ij,ij->i", deltas[ids], T0)
    e2, t2, f2, wl = cg.walk(edges, t, face, length, WALK_MARGIN)
    wo = np.concatenate([[0], np.cumsum([len(w) for w in wl])]).astype(np.int64)
    wf = np.concatenate([np.asarray(w, np.int64) for w in wl]) if len(wl) else np.zeros(0, np.int64)
    moved = cg.points(e2, t2, f2)
    return walks.with_walks(ids, moved, wf, wo, (T0, cg.tangents(e2, f2)), deltas), e2, f2


def segment_ends(
    cg: CreaseGraph | None,
    old_nodes: SurfacePoints,
    new_nodes: SurfacePoints,
    segments: np.ndarray,
    paths: PathSet,
    walks: TraceSet,
    crease_ids: np.ndarray,
    old_edges: np.ndarray,
    new_edges: np.ndarray,
) -> tuple[SurfacePoints, SurfacePoints, tuple[np.ndarray, np.ndarray], np.ndarray, np.ndarray]:
    """Per segment its new end points (in the faces its path leaves them through), the walks
    (``walks``' rows, one per node, then one row per segment end on the other side of a crease
    node) and each end's walk row, for :meth:`GeodesicSolver.update_paths`."""
    a = new_nodes[segments[:, 0]]
    b = new_nodes[segments[:, 1]]
    wa = segments[:, 0].copy()
    wb = segments[:, 1].copy()
    if cg is None or not len(crease_ids):
        return a, b, (walks.faces, walks.offsets), wa, wb
    edge_old = np.full(len(old_nodes), -1, np.int64)
    edge_new = np.full(len(old_nodes), -1, np.int64)
    edge_old[crease_ids] = old_edges
    edge_new[crease_ids] = new_edges
    extra, rows = [], len(walks)
    a_face, a_bary = a.face.copy(), a.bary.copy()
    b_face, b_bary = b.face.copy(), b.bary.copy()
    for end, pts_face, pts_bary, w, first in (
        (segments[:, 0], a_face, a_bary, wa, True),
        (segments[:, 1], b_face, b_bary, wb, False),
    ):
        seg_face = paths.a.face if first else paths.b.face
        other = np.flatnonzero((edge_old[end] >= 0) & (seg_face != old_nodes.face[end]))
        for s in other:
            x = int(end[s])
            eo, en = int(edge_old[x]), int(edge_new[x])
            g_old = int(seg_face[s])
            g_new = int(cg.other_face(np.array([en]), new_nodes.face[[x]])[0])
            fw = cg.side_walk(eo, g_old, en)
            if fw[-1] != g_new:
                raise ValueError(f"crease node {x}: the walk beside its curve ends off its face")
            extra.append(np.asarray(fw, np.int64))
            w[s] = rows
            rows += 1
            p = cg.in_face(new_nodes[[x]], np.array([en]), np.array([g_new]))
            pts_face[s], pts_bary[s] = p.face[0], p.bary[0]
    faces = np.concatenate([walks.faces, *extra]) if extra else walks.faces
    off = np.concatenate(
        [walks.offsets, walks.offsets[-1] + np.cumsum([len(x) for x in extra]).astype(np.int64)]
    )
    return SurfacePoints(a_face, a_bary), SurfacePoints(b_face, b_bary), (faces, off), wa, wb


def normalized_sleeves(
    cg: CreaseGraph,
    sleeves,
    a: SurfacePoints,
    b: SurfacePoints,
    edge_a: np.ndarray,
    edge_b: np.ndarray,
) -> tuple[tuple[np.ndarray, np.ndarray], SurfacePoints, SurfacePoints]:
    """Sleeves whose first step crosses their start node's crease edge start on the other side
    (their first face dropped, the node written in the next face); likewise at the end.
    ``edge_a`` / ``edge_b`` (S,): the crease edge of each segment's end node, ``-1`` for none."""
    S = len(a)
    faces, off = _as_csr(sleeves, S)
    faces, off = faces.astype(np.int64), off.astype(np.int64)
    lo, hi = off[:-1].copy(), off[1:].copy()
    mesh = cg.mesh
    a, b = a.copy(), b.copy()
    # a sleeve stored from paths may start in the face across the node's edge already
    for s in np.flatnonzero(edge_a >= 0):
        if faces[lo[s]] != a.face[s] and faces[lo[s]] in mesh.EF[edge_a[s]]:
            p = cg.in_face(a[[s]], edge_a[[s]], faces[[lo[s]]])
            a.face[s], a.bary[s] = p.face[0], p.bary[0]
    for s in np.flatnonzero(edge_b >= 0):
        if faces[hi[s] - 1] != b.face[s] and faces[hi[s] - 1] in mesh.EF[edge_b[s]]:
            p = cg.in_face(b[[s]], edge_b[[s]], faces[[hi[s] - 1]])
            b.face[s], b.bary[s] = p.face[0], p.bary[0]
    for s in np.flatnonzero(edge_a >= 0):
        if hi[s] - lo[s] >= 2 and _crosses(mesh, faces[lo[s]], faces[lo[s] + 1], edge_a[s]):
            lo[s] += 1
            p = cg.in_face(a[[s]], edge_a[[s]], faces[[lo[s]]])
            a.face[s], a.bary[s] = p.face[0], p.bary[0]
    for s in np.flatnonzero(edge_b >= 0):
        if hi[s] - lo[s] >= 2 and _crosses(mesh, faces[hi[s] - 1], faces[hi[s] - 2], edge_b[s]):
            hi[s] -= 1
            p = cg.in_face(b[[s]], edge_b[[s]], faces[[hi[s] - 1]])
            b.face[s], b.bary[s] = p.face[0], p.bary[0]
    cnt = hi - lo
    new_faces = faces[_ranges(lo, cnt)]
    new_off = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
    return (new_faces, new_off), a, b


def _crosses(mesh, f: int, g: int, e: int) -> bool:
    """Faces ``f`` and ``g`` are the two faces of edge ``e``."""
    ef = mesh.EF[e]
    return {int(f), int(g)} == {int(ef[0]), int(ef[1])}


def sides_to_fix(paths: PathSet, edge_a: np.ndarray, edge_b: np.ndarray) -> np.ndarray:
    """Segments whose path crosses its end node's own crease edge right next to the node (the
    first or last crossing): their sleeves are renormalized (:func:`normalized_sleeves`)."""
    if not len(paths.edges):
        return np.zeros(0, np.int64)
    off = paths.offsets
    cnt = np.diff(off)
    has = cnt > 0
    first = np.where(has, paths.edges[np.minimum(off[:-1], len(paths.edges) - 1)], -2)
    last = np.where(has, paths.edges[np.maximum(off[1:] - 1, 0)], -2)
    return np.flatnonzero(((edge_a >= 0) & (first == edge_a)) | ((edge_b >= 0) & (last == edge_b)))


# ---------------------------------------------------------------------- feature arcs
def feature_arcs(
    cg: CreaseGraph, layout, nodes: SurfacePoints
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(arcs (A,) bool, segments (S,) bool, curve (A,) int64)``: the feature arcs, their crease
    segments and each feature arc's curve (``-1`` for the other arcs).

    An arc is a *feature arc* when all its nodes lie on one feature curve: its samples are crease
    nodes of that curve and each end is one too or is pinned at a feature corner that ends the
    curve; an arc of two pinned ends and no sample is one when exactly one curve joins its two
    corners (``docs/contracts.md``). Its segments between two crease nodes are *crease
    segments*: their path is the curve's polyline between the nodes (:func:`crease_paths`); a
    segment at a pinned corner stays a geodesic in its sleeve (the corner node is
    ``NODE_MARGIN`` inside a face, off every curve).
    """
    e, _ = cg.locate(nodes)
    chain = np.where(e >= 0, cg.chain[np.maximum(e, 0)], -1)
    pinned = cg.pinned(nodes) & (e < 0)
    # the feature corner each pinned node sits at
    corner = np.full(len(nodes), -1, np.int64)
    F = cg.mesh.F[nodes.face]
    near = cg.is_corner_vertex[F] & (nodes.bary >= 1.0 - PIN_MARGIN)
    rows = np.flatnonzero(pinned)
    corner[rows] = F[rows, np.argmax(near[rows], axis=1)]
    ends = [
        set() if cg.closed[c] else {int(ch[0]), int(ch[-1])}
        for c, ch in enumerate(cg.curves.chains)
    ]
    joining: dict[frozenset, list[int]] = {}
    for c, ch in enumerate(cg.curves.chains):
        if not cg.closed[c] and int(ch[0]) != int(ch[-1]):
            joining.setdefault(frozenset((int(ch[0]), int(ch[-1]))), []).append(c)
    curve = np.full(layout.num_arcs, -1, np.int64)
    for i, chain_nodes in enumerate(layout.arcs):
        ch = chain[chain_nodes]
        inner, tips = ch[1:-1], chain_nodes[[0, -1]]
        if (inner < 0).any():
            continue
        on = ch[ch >= 0]
        if not len(on):
            if len(chain_nodes) == 2 and pinned[tips].all():
                found = joining.get(frozenset(int(corner[x]) for x in tips), [])
                if len(found) == 1:
                    curve[i] = found[0]
            continue
        c = int(on[0])
        if (on != c).any():
            continue
        if all(chain[x] == c or (pinned[x] and int(corner[x]) in ends[c]) for x in tips):
            curve[i] = c
    arcs = curve >= 0
    seg = layout.segments
    segs = arcs[layout.segment_arc] & (chain[seg[:, 0]] >= 0) & (chain[seg[:, 1]] >= 0)
    return arcs, segs, curve


def crease_paths(solver, cg: CreaseGraph, a: SurfacePoints, b: SurfacePoints) -> PathSet:
    """Paths along the feature curves from ``a[i]`` to ``b[i]``, crease points on one curve.

    The path is the curve's polyline between them (the short way round a closed curve), beside
    the curve on the side of ``a``'s face (the other side where a curve vertex passed has a single
    face there): a vertex passage at each curve vertex it passes, flagged and constant, like a
    boundary path (:func:`~layoutopt.embedding.boundary.passage_paths`); ``b`` is written in the
    last face; ``lengths`` the arc lengths along the curve.
    """
    from layoutopt.embedding.boundary import passage_paths

    mesh = cg.mesh
    ea, _ = cg.locate(a)
    eb, _ = cg.locate(b)
    if (ea < 0).any() or (eb < 0).any() or (cg.chain[ea] != cg.chain[eb]).any():
        raise EmbeddingError("a crease segment's ends are not on one feature curve")
    S = len(a)
    faces_l, edges_l, verts_l = [], [], []
    a_face, a_bary = a.face.copy(), a.bary.copy()
    b_face, b_bary = b.face.copy(), b.bary.copy()
    X = []
    for i in range(S):
        for f0 in (int(a.face[i]), int(cg.other_face(ea[[i]], a.face[[i]])[0])):
            got = _crease_walk(cg, int(ea[i]), f0, int(eb[i]))
            if got is not None:
                break
        else:
            raise EmbeddingError(
                f"a crease segment passes a curve vertex with a single face on both sides "
                f"(edges {int(ea[i])} -> {int(eb[i])})"
            )
        faces, edges, verts = got
        pa = cg.in_face(a[[i]], ea[[i]], np.array([faces[0]]))
        pb = cg.in_face(b[[i]], eb[[i]], np.array([faces[-1]]))
        a_face[i], a_bary[i] = pa.face[0], pa.bary[0]
        b_face[i], b_bary[i] = pb.face[0], pb.bary[0]
        faces_l.append(np.asarray(faces, np.int64))
        edges_l.append(np.asarray(edges, np.int64))
        verts_l.append(np.asarray(verts, np.int64))
        passed = [v for k, v in enumerate(verts) if k == 0 or verts[k - 1] != v]
        X.append((pa.positions(mesh)[0], mesh.V[passed], pb.positions(mesh)[0]))
    lengths = (
        np.array(
            [
                np.linalg.norm(
                    np.diff(np.vstack([p, *([q] if len(q) else []), r]), axis=0), axis=1
                ).sum()
                for p, q, r in X
            ]
        )
        if S
        else np.zeros(0)
    )
    A, B = SurfacePoints(a_face, a_bary), SurfacePoints(b_face, b_bary)
    return passage_paths(solver, A, B, faces_l, edges_l, verts_l, lengths)


def _crease_walk(cg: CreaseGraph, e_from: int, face: int, e_to: int):
    """Sleeve, crossed edges and their vertices beside the curve from ``face`` (a face of
    ``e_from``) to the face of ``e_to`` on that side; ``None`` when a curve vertex passed has a
    single face on that side (no edge to flag the passage with)."""
    mesh = cg.mesh
    c = int(cg.chain[e_from])
    ids = cg.chain_edges[c]
    n = len(ids)
    i0, j = int(cg.index[e_from]), int(cg.index[e_to])
    steps = j - i0
    if cg.closed[c]:
        steps = (j - i0) % n
        if steps > n // 2:
            steps -= n
    faces, edges, verts = [face], [], []
    cur_e, cur_f = int(ids[i0]), face
    for k in range(abs(steps)):
        nxt_e = int(ids[(i0 + (k + 1 if steps > 0 else -(k + 1))) % n])
        v = int(np.intersect1d(mesh.E[cur_e], mesh.E[nxt_e])[0])
        fan: list[int] = []
        cur_f = cg._fan(v, cur_f, cur_e, nxt_e, fan)
        if not fan:
            return None
        for g in fan:
            shared = np.intersect1d(mesh.FE[faces[-1]], mesh.FE[g])
            edges.append(int(shared[0]))
            verts.append(v)
            faces.append(int(g))
        cur_e = nxt_e
    return faces, edges, verts


def place_on_creases(
    emb, X: np.ndarray, arc: np.ndarray, face: np.ndarray, bary: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """New arc samples ``(face, bary)`` at ``X`` with those of feature arcs (``arc``: the arc of
    each) moved onto their curve: the closest point of the curve's edges, exactly on the edge
    (a crease point), at least ``NODE_MARGIN`` from its vertices, in the sample's face when that
    is a face of the edge (:func:`~layoutopt.embedding.resample.resample`'s samples)."""
    cs = emb._crease_state()
    if cs is None:
        return face, bary
    on = np.flatnonzero(emb.feature_arcs[arc])
    if not len(on):
        return face, bary
    cg = cs[0]
    mesh = emb.mesh
    curve = emb.feature_curves
    face, bary = face.copy(), bary.copy()
    for i in on:
        c = int(curve[arc[i]])
        ids = cg.chain_edges[c]
        # the curve's edges of the sample's own face first: the sample stays in its face, which
        # is where its segments' sleeves (cut from the arc's) end
        own = mesh.FE[face[i]][cg.chain[mesh.FE[face[i]]] == c]
        if len(own):
            ids = own
        A, B = mesh.V[mesh.E[ids, 0]], mesh.V[mesh.E[ids, 1]]
        D = B - A
        t = np.clip(np.einsum("ij,ij->i", X[i] - A, D) / np.einsum("ij,ij->i", D, D), 0.0, 1.0)
        k = int(np.argmin(np.linalg.norm(A + t[:, None] * D - X[i], axis=1)))
        e = int(ids[k])
        f = int(face[i]) if int(face[i]) in mesh.EF[e] else int(mesh.EF[e, 0])
        p = cg.points(np.array([e]), np.array([np.clip(t[k], NODE_MARGIN, 1 - NODE_MARGIN)]), [f])
        face[i], bary[i] = p.face[0], p.bary[0]
    return face, bary
