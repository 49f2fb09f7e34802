"""Overlay of an embedded layout and its target mesh (paper, Sections 4.2 and 4.3).

The overlay is the common triangulation of the target surface and the embedded arcs. Target faces
that no path touches are copied as they are. Every touched face is split along the path pieces
inside it: its boundary cycle (corners and crossing points, sorted along each side), the nodes
inside it and the pieces (crossing to crossing, node to crossing, node to node) form a small
planar straight-line graph in the face's own 2D frame (:attr:`TriMesh.V2`); the faces of that
graph are walked (next half-edge by angular order) and triangulated by ear clipping. A crossing
is one overlay vertex shared by both faces of its edge, so the overlay is a manifold mesh of the
surface's topology. The per-face work runs in numba (:mod:`layoutopt._overlay_kernels`).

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

*Side faces.* A triangle whose three vertices lie on one arc lies on one side of its patch and
maps onto a segment of the rectangle's edge in the harmonic map (zero uv area; the distortion
energy leaves it out). The ear clipping clips such ears only when a polygon leaves no other ear
(never inserting Steiner points), and :func:`side_faces` / ``stats`` report the ones left: a
polygon that is such a triangle by itself, e.g. where a sample node lies next to a target edge
whose two ends are vertex passages of its arc.

Patches are the regions of a flood fill across non-arc edges, each named by the patch on the left
of its bounding arcs (``docs/contracts.md``). An embedding is valid when no two arcs meet away from
their shared nodes, the cyclic order of arcs at every corner is the layout's rotation, and the
regions are the layout's patches, one to one, each a disk. :func:`build` never raises on an invalid
embedding: it reports the first failure in :attr:`Overlay.reason`, one line, in this order:
malformed input, crossing arcs (inside a target face, then along a target edge), touching arcs
(two passages at one target vertex), a failed tessellation, cyclic order, region count, region
labels, disks.

Overlay vertices are numbered target vertices first (``n``), then the ``K'`` crossings that are not
snapped onto a target vertex, in flat order, then nodes (``N``): ``vref`` is the target vertex id,
the flat crossing index (into the ``K`` crossings given to :func:`build`) and the node id.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.geodesic import _ranges
from layoutopt.io import write_obj
from layoutopt.overlay import _overlay_kernels as kern
from layoutopt.surface.boundary import boundary_of
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints

#: Vertex kinds in :attr:`Overlay.vkind`.
MESH_VERTEX, CROSSING, NODE = 0, 1, 2

#: Overlay faces with less than this fraction of their target face's area count as tiny.
TINY_AREA_RATIO = 1e-10


@dataclass
class Overlay:
    """The overlay mesh with provenance and patch labels (field conventions: ``docs/contracts.md``).

    Attributes
    ----------
    V : (nv, 3) float64
        Vertex positions.
    F : (nf, 3) int64
        Faces, counter-clockwise seen from outside like the target mesh, grouped by target face.
    vkind, vref : (nv,) int64
        Vertex provenance: ``0`` target vertex, ``1`` crossing (flat crossing index; snapped vertex
        passages are target vertices and have none), ``2`` node.
    face_of_target : (nf,) int64
        Target face containing each overlay face.
    face_edges : (nf, 3) int64
        Overlay edge id of local edge ``i`` (``F[f, i] -> F[f, (i + 1) % 3]``) of each face.
    arc_edges : (na, 2) int64
        Overlay edges along the arcs, directed like their segment, in segment order (one per face a
        segment runs through; none inside the fan of a snapped vertex passage).
    arc_edge_segment, arc_edge_id, arc_edge_face : (na,) int64
        Segment, overlay edge id and target face of each arc edge (a piece that runs along a
        target edge has that edge's piece id, below ``ne + K'``; ``-1`` where another arc crosses
        it there, in an invalid overlay).
    patch_of_face : (nf,) int64
        Layout patch of each face, ``-1`` where the embedding is invalid and no label applies.
    corner_mask : (nv,) bool
        Vertices that are layout corners.
    tjunction_patch : (nv,) int64
        For a T-junction node the patch on whose side it lies (``Layout.tjunction_patch``: not a
        corner of that patch), ``-1`` elsewhere.
    patch_euler, patch_loops : (P,) int64
        Euler characteristic and boundary loop count of each patch cut open along its arcs
        (``-1`` when the patch has no region).
    is_valid : bool
    reason : str
        Empty when valid, else one line naming the failure and where it is.
    conflict_segments : (k,) int64
        The segments named by a crossing or touching failure (empty otherwise), so an optimizer
        can hold back just the nodes involved.
    stats : dict
        Counts: vertices, faces, touched target faces, crossings (overlay vertices), tiny and
        flipped faces, the smallest area ratio to the target face; ``snapped_crossings``,
        ``vertex_passages``, ``passages_at_nodes`` (runs kept as crossings, see the module
        docstring), ``pieces_along_edges``; ``side_faces`` (faces with their three vertices on
        one arc, left where the ear clipping found no other ear; :func:`side_faces` lists them).
    """

    V: np.ndarray
    F: np.ndarray
    vkind: np.ndarray
    vref: np.ndarray
    face_of_target: np.ndarray
    face_edges: np.ndarray
    arc_edges: np.ndarray
    arc_edge_segment: np.ndarray
    arc_edge_id: np.ndarray
    arc_edge_face: np.ndarray
    patch_of_face: np.ndarray
    corner_mask: np.ndarray
    tjunction_patch: np.ndarray
    patch_euler: np.ndarray
    patch_loops: np.ndarray
    is_valid: bool
    reason: str
    stats: dict = field(default_factory=dict)
    conflict_segments: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def num_vertices(self) -> int:
        return len(self.V)

    @property
    def num_faces(self) -> int:
        return len(self.F)

    def save_obj(self, path: str | Path) -> None:
        """Write the overlay as OBJ: one ``g patch_<id>`` group per patch, arc edges as ``l`` lines.

        Faces without a label go to ``g unlabeled``; the validity verdict is a leading comment.
        """
        verdict = "valid" if self.is_valid else f"invalid: {self.reason}"
        write_obj(
            path,
            self.V,
            self.F,
            groups=self.patch_of_face,
            lines=self.arc_edges,
            comment=f"layoutopt overlay, {verdict}",
        )


class _Malformed(Exception):
    """Inputs that do not describe paths of the layout's segments on the mesh."""


def build_overlay(emb: Embedding) -> Overlay:
    """Overlay of an embedding (its layout, nodes and shortened paths); see :func:`build`.

    Examples
    --------
    >>> ov = build_overlay(emb)
    >>> ov.is_valid, ov.reason, ov.num_faces
    """
    p = emb.paths
    return build(emb.mesh, emb.layout, emb.nodes, p.offsets, p.edges, p.t, vertex=p.vertex)


def build(
    mesh: TriMesh,
    layout,
    nodes: SurfacePoints,
    offsets: np.ndarray,
    edges: np.ndarray,
    t: np.ndarray,
    vertex: np.ndarray | None = None,
) -> Overlay:
    """Overlay of an embedded layout: tessellation, provenance, patches and validity.

    Parameters
    ----------
    mesh : TriMesh
        Target surface.
    layout : Layout
        Uses ``num_nodes``, ``is_corner``, ``segments (S, 2)``, ``segment_arc (S,)``, ``arcs``,
        ``patches``, ``rotation`` and, when it has one, ``tjunction_patch`` (``docs/contracts.md``).
    nodes : SurfacePoints
        ``N = layout.num_nodes`` node positions, strictly inside their faces.
    offsets : (S + 1,) int
        Segment ``s`` crosses ``edges[offsets[s]:offsets[s + 1]]``, from ``segments[s, 0]`` to
        ``segments[s, 1]``.
    edges : (K,) int
        Crossed target edges.
    t : (K,) float
        Crossing parameters in ``(0, 1)``: the point ``(1 - t) V[E[e, 0]] + t V[E[e, 1]]``.
    vertex : (K,) int, optional
        Vertex passages (:attr:`PathSet.vertex`): a crossing with ``vertex[k] >= 0`` stands for
        the path passing through that target vertex, an end of ``edges[k]``. It is snapped onto
        the vertex (see the module docstring); ``None`` snaps nothing.

    Returns
    -------
    Overlay
        With ``is_valid`` and a one-line ``reason``. Malformed inputs (paths that do not join
        their nodes through adjacent faces, out-of-range ids) give an invalid overlay that is the
        target mesh itself, without arcs.
    """
    try:
        P = _Pieces(mesh, layout, nodes, offsets, edges, t, vertex)
    except _Malformed as exc:
        return _bare_overlay(mesh, layout, f"malformed input: {exc}")
    return _assemble(mesh, layout, nodes, P)


# ---------------------------------------------------------------------------- input and pieces
class _Pieces:
    """Path pieces (one straight piece per face a segment passes through), checked for consistency.

    Segment ``s`` has ``cnt[s] + 1`` raw pieces, one per sleeve face. With vertex passages snapped
    onto their vertices, the pieces inside the fan of a passage have length zero and are dropped;
    the others are kept, in segment order: piece ``j`` runs from overlay vertex ``pu`` to ``pw``
    inside target face ``pface``, and ``first[s]`` / ``last[s]`` are the pieces at the segment's
    nodes (never dropped, nodes are strictly inside faces). Pieces with ``along >= 0`` run along
    that target edge (both ends on it); they are target-edge pieces of the overlay, not part of
    any face's arrangement.
    """

    def __init__(self, mesh, layout, nodes, offsets, edges, t, vertex):
        n, m, ne = mesh.num_vertices, mesh.num_faces, mesh.num_edges
        segments = np.asarray(layout.segments)
        if segments.ndim != 2 or segments.shape[1] != 2 or segments.dtype.kind not in "iu":
            raise _Malformed(f"layout segments have shape {segments.shape}, expected (S, 2) int")
        S = len(segments)
        N = int(layout.num_nodes)
        offsets = np.asarray(offsets)
        edges = np.asarray(edges)
        t = np.asarray(t, dtype=np.float64)
        if offsets.shape != (S + 1,) or offsets.dtype.kind not in "iu":
            raise _Malformed(f"offsets has shape {offsets.shape}, expected ({S + 1},) int")
        if edges.ndim != 1 or edges.dtype.kind not in "iu" or t.shape != edges.shape:
            raise _Malformed(f"edges {edges.shape} and t {t.shape} must be equal-length 1D arrays")
        K = len(edges)
        if offsets[0] != 0 or offsets[-1] != K or (np.diff(offsets) < 0).any():
            raise _Malformed(f"offsets must rise from 0 to {K}")
        if K and (edges.min() < 0 or edges.max() >= ne):
            raise _Malformed(f"a crossed edge id is outside 0..{ne - 1}")
        if not (np.isfinite(t).all() and ((t > 0) & (t < 1)).all()):
            k = int(np.flatnonzero(~((t > 0) & (t < 1)))[0])
            raise _Malformed(f"crossing {k} has t = {t[k]!r}, outside (0, 1)")
        if len(nodes) != N:
            raise _Malformed(f"{len(nodes)} node points for {N} layout nodes")
        if N and (nodes.face.min() < 0 or nodes.face.max() >= m):
            raise _Malformed(f"a node face id is outside 0..{m - 1}")
        if nodes.bary.shape != (N, 3) or not np.isfinite(nodes.bary).all():
            raise _Malformed("node barycentrics must be finite, shape (N, 3)")
        if S and (segments.min() < 0 or segments.max() >= N):
            raise _Malformed(f"a segment references a node outside 0..{N - 1}")
        offsets = offsets.astype(np.int64)
        edges = edges.astype(np.int64)
        segments = segments.astype(np.int64)
        kseg = np.repeat(np.arange(S), np.diff(offsets))
        if vertex is None:
            vertex = -np.ones(K, np.int64)
        else:
            vertex = np.asarray(vertex)
            if vertex.shape != (K,) or (K and vertex.dtype.kind not in "iu"):
                raise _Malformed(f"vertex has shape {vertex.shape}, expected ({K},) int")
            vertex = vertex.astype(np.int64)
            if K and (vertex.min() < -1 or vertex.max() >= n):
                raise _Malformed(f"a vertex passage is outside -1..{n - 1}")
            flagged = np.flatnonzero(vertex >= 0)
            off_edge = ~(mesh.E[edges[flagged]] == vertex[flagged, None]).any(axis=1)
            if off_edge.any():
                k = int(flagged[np.flatnonzero(off_edge)[0]])
                raise _Malformed(
                    f"segment {kseg[k]}: its crossing {k - offsets[kseg[k]]} passes through target "
                    f"vertex {vertex[k]}, which is not an end of its edge {edges[k]}"
                )

        # ---- raw pieces (one per sleeve face) and their faces, which checks the sleeves
        cnt = np.diff(offsets)
        pstart = offsets[:-1] + np.arange(S)
        pseg = np.repeat(np.arange(S), cnt + 1)
        j = np.arange(K + S) - pstart[pseg]
        first, last = j == 0, j == cnt[pseg]
        kprev, knext = offsets[pseg] + j - 1, offsets[pseg] + j
        a, b = segments[pseg, 0], segments[pseg, 1]
        EF = mesh.EF
        pface = np.where(first, nodes.face[a], nodes.face[b])
        single = first & last
        if (nodes.face[a][single] != nodes.face[b][single]).any():
            s = int(pseg[single][np.flatnonzero(nodes.face[a][single] != nodes.face[b][single])[0]])
            raise _Malformed(
                f"segment {s} crosses no edge but its nodes lie in different faces "
                f"{nodes.face[segments[s, 0]]} and {nodes.face[segments[s, 1]]}"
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
                raise _Malformed(
                    f"segment {s}: its crossings {jj - 1} and {jj} on target edges "
                    f"{e1[i]} and {e2[i]} do not bound one face"
                )
            pface[mid] = common
        before = pface[np.arange(K) + kseg]
        after = pface[np.arange(K) + kseg + 1]
        ef = EF[edges]
        ok = ((before == ef[:, 0]) & (after == ef[:, 1])) | (
            (before == ef[:, 1]) & (after == ef[:, 0])
        )
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            s = int(kseg[k])
            raise _Malformed(
                f"segment {s}: its crossing {k - offsets[s]} on target edge {edges[k]} does not "
                f"join its faces {before[k]} and {after[k]}"
            )

        # ---- vertex passages: runs of crossings flagged with one vertex, in one segment
        flagged = vertex >= 0
        any_flagged = bool(flagged.any())
        same_prev = np.r_[
            False, flagged[1:] & (vertex[1:] == vertex[:-1]) & (kseg[1:] == kseg[:-1])
        ]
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
        live = np.flatnonzero(~node_at_vertex)
        order = live[np.lexsort((live, rv[live]))]
        dup = np.flatnonzero(rv[order[1:]] == rv[order[:-1]])
        self.touch = None
        if len(dup):
            i = dup[0]
            self.touch = (int(rv[order[i]]), int(rs[order[i]]), int(rs[order[i + 1]]))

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


# ---------------------------------------------------------------------------- assembly
def _assemble(mesh: TriMesh, layout, nodes: SurfacePoints, P: _Pieces) -> Overlay:
    n, K1, N = P.n, P.K1, P.N
    m, ne = mesh.num_faces, mesh.num_edges
    FE, E = mesh.FE, mesh.E
    arc_of_seg = np.asarray(layout.segment_arc, np.int64)
    npieces = len(P.pu)
    # the arc each overlay vertex lies on (-1 none, -2 a corner), for the side-face rule
    cross_arc = arc_of_seg[P.kseg]
    vertex_arc = -np.ones(n, np.int64)
    vertex_arc[P.vertex[P.snapped]] = cross_arc[P.snapped]
    # a sample lies on the arc of its segments, a corner on the arcs that start or end there
    # (segments run arc by arc, in arc order)
    node_arc = -np.ones(N, np.int64)
    node_arc[P.segments[:, 0]] = arc_of_seg
    node_arc[P.segments[:, 1]] = arc_of_seg
    node_arc[np.asarray(layout.is_corner, bool)] = -2
    num_arcs = len(layout.arcs)
    first_seg = np.searchsorted(arc_of_seg, np.arange(num_arcs))
    last_seg = np.searchsorted(arc_of_seg, np.arange(num_arcs), side="right") - 1
    arc_ends = np.stack([P.segments[first_seg, 0], P.segments[last_seg, 1]], axis=1)

    # ---- target edges split at the crossings that stay crossings
    kc = P.kept_cross
    # Edge split points: the kept crossings (flat ids 0..K-1) and the nodes on boundary edges
    # (flat ids K + j for boundary node j), whose overlay vertex is the node itself.
    nb = len(P.bnode)
    split = np.concatenate([kc, P.K + np.arange(nb)]).astype(np.int64)
    s_edges = np.concatenate([P.edges, P.bedge])
    s_t = np.concatenate([P.t, P.bt])
    s_vid = np.concatenate([P.cross_vid, P.nbase_node + P.bnode])
    s_arc = np.concatenate([cross_arc, node_arc[P.bnode]])
    node_seg = np.zeros(N, np.int64)
    node_seg[P.segments[::-1].ravel()] = np.repeat(np.arange(len(P.segments))[::-1], 2)
    s_seg = np.concatenate([P.kseg, node_seg[P.bnode]])
    ncross = np.bincount(s_edges[split], minlength=ne)
    edge_ptr = np.zeros(ne + 1, np.int64)
    np.cumsum(ncross, out=edge_ptr[1:])
    cross_sorted = split[np.lexsort((s_t[split], s_edges[split]))].astype(np.int64)
    c_f = ncross[FE].sum(axis=1)

    # ---- pieces along target edges are target-edge pieces: the one between their two ends
    piece_eid = np.full(npieces, -1, np.int64)
    run_clash = None
    alg = np.flatnonzero(P.along >= 0)
    if len(alg):
        e = P.along[alg]
        rank = np.empty(P.K + nb, np.int64)
        rank[cross_sorted] = np.arange(len(split)) - edge_ptr[s_edges[cross_sorted]]
        flat_of_node = -np.ones(N, np.int64)
        flat_of_node[P.bnode] = P.K + np.arange(nb)

        def position(vid):
            # 0 at E[e, 0], r + 1 at the edge's r-th split point, ncross + 1 at E[e, 1]
            at_v = vid < n
            at_node = vid >= P.nbase_node
            k = P.kept_cross[np.where(at_v | at_node, 0, vid - n)] if K1 else np.zeros_like(vid)
            k = np.where(at_node, flat_of_node[np.clip(vid - P.nbase_node, 0, N - 1)], k)
            return np.where(at_v, np.where(vid == E[e, 0], 0, ncross[e] + 1), rank[k] + 1)

        pu_pos, pw_pos = position(P.pu[alg]), position(P.pw[alg])
        lo = np.minimum(pu_pos, pw_pos)
        gap = np.abs(pu_pos - pw_pos) != 1
        if gap.any():
            # another arc crosses the target edge between the piece's ends
            i = int(np.flatnonzero(gap)[0])
            other = cross_sorted[edge_ptr[e[i]] + lo[i]]
            run_clash = (int(P.pseg[alg[i]]), int(s_seg[other]), int(P.pface[alg[i]]))
        eid = edge_ptr[e] + e + lo
        piece_eid[alg[~gap]] = eid[~gap]

    # ---- faces split by inner pieces (or whose sides hold crossings)
    used = np.zeros(N, bool)
    used[P.segments.ravel()] = True
    used[P.bnode] = False  # on a side of their face, counted in c_f
    k_f = np.bincount(nodes.face[used], minlength=m)
    inner = np.flatnonzero(P.along < 0)
    porder = inner[np.argsort(P.pface[inner], kind="stable")]
    touched = np.zeros(m, bool)
    touched[P.pface[inner]] = True
    touched |= c_f > 0
    tfaces = np.flatnonzero(touched)
    pcount = np.bincount(P.pface[inner], minlength=m)[tfaces]
    # A valid arrangement in a face with c crossings on its sides and k nodes inside is a
    # triangulated disk: 1 + c + 2k triangles and c + 3k inner edges (Euler).
    ntri = np.where(touched, 1 + c_f + 2 * k_f, 1)
    tri_ptr = np.zeros(m + 1, np.int64)
    np.cumsum(ntri, out=tri_ptr[1:])
    nf = int(tri_ptr[-1])
    tri = np.full((nf, 3), -1, np.int64)
    teid = np.full((nf, 3), -1, np.int64)
    untouched = np.flatnonzero(~touched)
    rows = tri_ptr[untouched]
    tri[rows] = mesh.F[untouched]
    teid[rows] = edge_ptr[FE[untouched]] + FE[untouched]

    ninner = c_f[tfaces] + 3 * k_f[tfaces]
    int_ptr = np.zeros(len(tfaces) + 1, np.int64)
    np.cumsum(ninner, out=int_ptr[1:])
    int_ptr += ne + len(split)  # after the target-edge pieces
    n_edges = int(int_ptr[-1])
    pptr = np.zeros(len(tfaces) + 1, np.int64)
    np.cumsum(pcount, out=pptr[1:])
    nb_f = 3 + c_f[tfaces]
    max_v = int((nb_f + k_f[tfaces]).max(initial=3))
    max_e = int((nb_f + pcount + k_f[tfaces]).max(initial=3))
    fstatus = np.zeros(len(tfaces), np.int64)
    fpair = -np.ones((len(tfaces), 2), np.int64)
    fside = np.zeros(len(tfaces), np.int64)
    try:
        kern.tessellate(
            mesh.F, FE, E, mesh.V2, edge_ptr, cross_sorted, s_t, s_vid, nodes.bary,
            P.nbase_node, P.nbase_node + N, vertex_arc, s_arc, node_arc, arc_ends,
            tfaces.astype(np.int64), pptr, P.pu[porder], P.pw[porder], porder.astype(np.int64),
            tri_ptr[tfaces], ntri[tfaces], int_ptr, max_v, max_e, tri, teid, piece_eid, fstatus,
            fpair, fside,
        )  # fmt: skip
    except ZeroDivisionError:
        # Points that coincide in floating point inside one target face (measured on a
        # projection of a teddy layout onto a koala) leave the ear clipping a zero-length edge:
        # a degenerate arrangement, invalid like the faces the kernel reports itself.
        return _bare_overlay(
            mesh, layout, "tessellation failed: degenerate arrangement in a target face"
        )
    face_of_target = np.repeat(np.arange(m), ntri)
    written = tri[:, 0] >= 0
    if not written.all():
        tri, teid, face_of_target = tri[written], teid[written], face_of_target[written]

    kt = P.t[kc]
    V = np.concatenate(
        [
            mesh.V,
            (1.0 - kt)[:, None] * mesh.V[E[P.edges[kc], 0]]
            + kt[:, None] * mesh.V[E[P.edges[kc], 1]],
            nodes.positions(mesh),
        ]
    )
    vkind = np.repeat(np.array([MESH_VERTEX, CROSSING, NODE]), [n, K1, N])
    vref = np.concatenate([np.arange(n), kc, np.arange(N)])
    corner_mask = np.zeros(len(V), bool)
    corner_mask[P.nbase_node :] = np.asarray(layout.is_corner, bool)
    tjunction_patch = np.full(len(V), -1, np.int64)
    tjunction_patch[P.nbase_node :] = getattr(layout, "tjunction_patch", -1)
    num_patches = len(layout.patches)
    ov = Overlay(
        V=V,
        F=tri,
        vkind=vkind,
        vref=vref,
        face_of_target=face_of_target,
        face_edges=teid,
        arc_edges=np.stack([P.pu, P.pw], axis=1),
        arc_edge_segment=P.pseg,
        arc_edge_id=piece_eid,
        arc_edge_face=P.pface,
        patch_of_face=-np.ones(len(tri), np.int64),
        corner_mask=corner_mask,
        tjunction_patch=tjunction_patch,
        patch_euler=-np.ones(num_patches, np.int64),
        patch_loops=-np.ones(num_patches, np.int64),
        is_valid=False,
        reason="",
    )
    # side faces: the kernel counts the ones it had to write; a target face left whole is one
    # when its three corners are vertex passages of one arc
    va = vertex_arc[mesh.F[untouched]]
    whole_side = int(((va[:, 0] >= 0) & (va[:, 0] == va[:, 1]) & (va[:, 0] == va[:, 2])).sum())
    ov.stats = _stats(mesh, ov, len(tfaces), K1, P, int(fside.sum()) + whole_side)

    bad = np.flatnonzero(fstatus != kern.STATUS_OK)
    crossing = np.flatnonzero(fstatus == kern.STATUS_CROSSING)
    if len(crossing):
        i = crossing[0]
        s1, s2 = (int(P.pseg[q]) for q in fpair[i])
        ov.reason = _crossing_reason(layout, s1, s2, f"in target face {tfaces[i]}")
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return ov
    if run_clash is not None:
        s1, s2, face = run_clash
        ov.reason = _crossing_reason(layout, s1, s2, f"on a side of target face {face}")
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return ov
    if P.touch is not None:
        v, s1, s2 = P.touch
        ov.reason = _touch_reason(layout, v, s1, s2)
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return ov
    if _is_open(mesh, layout):
        ov.reason, ov.conflict_segments = _boundary_reason(
            mesh, layout, P, piece_eid, edge_ptr, ncross
        )
        if ov.reason:
            return ov
    if len(bad):
        ov.reason = (
            f"tessellation failed in target face {tfaces[bad[0]]} (degenerate arrangement, "
            f"{len(bad)} face(s))"
        )
        return ov
    ov.reason = _rotation_reason(mesh, layout, nodes, P)
    if ov.reason:
        return ov
    ov.reason = _label_patches(ov, layout, n_edges)
    ov.is_valid = not ov.reason
    return ov


def _bare_overlay(mesh: TriMesh, layout, reason: str) -> Overlay:
    """The target mesh as an (invalid) overlay without arcs."""
    m = mesh.num_faces
    num_patches = len(layout.patches)
    ov = Overlay(
        V=mesh.V.copy(),
        F=mesh.F.copy(),
        vkind=np.zeros(mesh.num_vertices, np.int64),
        vref=np.arange(mesh.num_vertices),
        face_of_target=np.arange(m),
        face_edges=mesh.FE.copy(),
        arc_edges=np.zeros((0, 2), np.int64),
        arc_edge_segment=np.zeros(0, np.int64),
        arc_edge_id=np.zeros(0, np.int64),
        arc_edge_face=np.zeros(0, np.int64),
        patch_of_face=-np.ones(m, np.int64),
        corner_mask=np.zeros(mesh.num_vertices, bool),
        tjunction_patch=np.full(mesh.num_vertices, -1, np.int64),
        patch_euler=-np.ones(num_patches, np.int64),
        patch_loops=-np.ones(num_patches, np.int64),
        is_valid=False,
        reason=reason,
    )
    ov.stats = _stats(mesh, ov, 0, 0)
    return ov


def _stats(
    mesh: TriMesh,
    ov: Overlay,
    touched: int,
    crossings: int,
    P: _Pieces | None = None,
    side: int = 0,
) -> dict:
    tiny, flipped, min_ratio = kern.face_stats(
        ov.V, ov.F, ov.face_of_target, mesh.face_areas, mesh.face_normals, TINY_AREA_RATIO
    )
    out = {
        "vertices": ov.num_vertices,
        "faces": ov.num_faces,
        "touched_faces": touched,
        "crossings": crossings,
        "tiny_faces": int(tiny),
        "flipped_faces": int(flipped),
        "min_area_ratio": float(min(min_ratio, 1.0)),
        "snapped_crossings": 0,
        "vertex_passages": 0,
        "passages_at_nodes": 0,
        "pieces_along_edges": 0,
        "side_faces": side,
    }
    if P is not None:
        out["snapped_crossings"] = int(P.snapped.sum())
        out["passages_at_nodes"] = P.runs_at_nodes
        out["vertex_passages"] = int(np.count_nonzero(ov.vkind[ov.arc_edges[:, 1]] == MESH_VERTEX))
        out["pieces_along_edges"] = int(np.count_nonzero(P.along >= 0))
    return out


def side_faces(ov: Overlay, layout) -> np.ndarray:
    """Overlay faces whose three vertices lie on one arc (corners count on each of their arcs).

    Such a face lies on one side of its patch and maps onto a segment of the rectangle's edge in
    the harmonic map (zero uv area, see :mod:`layoutopt.energy.distortion`). The triangulation
    avoids them where a polygon leaves a choice; ``stats["side_faces"]`` counts the ones left
    (this function finds them from the arcs alone, for checks and reports).
    """
    if not len(ov.arc_edges):
        return np.zeros(0, np.int64)
    na = len(layout.arcs)
    arc = np.asarray(layout.segment_arc, np.int64)[ov.arc_edge_segment]
    # sorted codes vertex * na + arc of every (vertex, arc it lies on)
    code = np.unique(np.concatenate([ov.arc_edges[:, 0] * na + arc, ov.arc_edges[:, 1] * na + arc]))
    on_arc = np.zeros(ov.num_vertices, bool)
    on_arc[code // na] = True
    cand = np.flatnonzero(on_arc[ov.F].all(axis=1))
    if not len(cand):
        return cand
    v0 = ov.F[cand, 0]
    lo = np.searchsorted(code, v0 * na)
    cnt = np.searchsorted(code, (v0 + 1) * na) - lo
    face = np.repeat(cand, cnt)
    a = code[np.repeat(lo - np.cumsum(cnt) + cnt, cnt) + np.arange(cnt.sum())] % na

    def has(v):
        q = v * na + a
        pos = np.minimum(np.searchsorted(code, q), len(code) - 1)
        return code[pos] == q

    return np.unique(face[has(ov.F[face, 1]) & has(ov.F[face, 2])])


# ---------------------------------------------------------------------------- validity
def _is_open(mesh: TriMesh, layout) -> bool:
    """An open layout on a surface with boundary: its boundary arcs run along the boundary (a
    closed layout drawn on an open surface keeps the closed rules)."""
    return bool(mesh.boundary_loops and getattr(layout, "num_boundary_loops", 0))


def _boundary_nodes(mesh: TriMesh, layout, nodes: SurfacePoints) -> tuple[np.ndarray, ...]:
    """Nodes on boundary edges of the surface (boundary points, ``docs/contracts.md``) of an open
    layout: ids, their edges and their parameters from ``E[e, 0]`` to ``E[e, 1]``."""
    if not _is_open(mesh, layout):
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    bd = boundary_of(mesh)
    h, s = bd.locate(nodes)
    ids = np.flatnonzero(h >= 0)
    e = bd.edge[h[ids]]
    t = np.where(mesh.E[e, 0] == bd.start[h[ids]], s[ids], 1.0 - s[ids])
    if not ((t > 0) & (t < 1)).all():
        i = int(ids[np.flatnonzero(~((t > 0) & (t < 1)))[0]])
        raise _Malformed(f"node {i} sits on a target vertex at the end of its boundary edge")
    return ids, e, t


def _boundary_reason(mesh, layout, P, piece_eid, edge_ptr, ncross) -> tuple[str, np.ndarray]:
    """Arcs along the surface boundary must cover each piece of it exactly once: a piece used
    twice means two boundary arcs overlap (a boundary node overtook its neighbour) or an arc runs
    along a boundary arc; a piece used by none, that the layout leaves part of the boundary
    uncovered."""
    along = np.flatnonzero((P.along >= 0) & (piece_eid >= 0))
    order = along[np.argsort(piece_eid[along], kind="stable")]
    dup = np.flatnonzero(piece_eid[order[1:]] == piece_eid[order[:-1]])
    if len(dup):
        i, j = order[dup[0]], order[dup[0] + 1]
        s1, s2 = sorted((int(P.pseg[i]), int(P.pseg[j])))
        a1, a2 = int(layout.segment_arc[s1]), int(layout.segment_arc[s2])
        return (
            f"arcs overlap: segments {s1} (arc {a1}) and {s2} (arc {a2}) both run along target "
            f"edge {int(P.along[i])}",
            np.array([s1, s2], np.int64),
        )
    be = np.flatnonzero(mesh.is_boundary_edge)
    pieces = _ranges(edge_ptr[be] + be, ncross[be] + 1)
    covered = np.zeros(int(edge_ptr[-1]) + len(edge_ptr), bool)
    covered[piece_eid[along]] = True
    bare = np.flatnonzero(~covered[pieces])
    if len(bare):
        e = int(np.repeat(be, ncross[be] + 1)[bare[0]])
        return (
            f"target boundary edge {e} lies on no boundary arc: the layout does not cover the "
            "surface boundary",
            np.zeros(0, np.int64),
        )
    return "", np.zeros(0, np.int64)


def _crossing_reason(layout, s1: int, s2: int, where: str) -> str:
    a1, a2 = int(layout.segment_arc[s1]), int(layout.segment_arc[s2])
    if s1 == s2:
        return f"arcs cross: segment {s1} (arc {a1}) crosses itself {where}"
    if a1 == a2:
        return (
            f"arcs cross: arc {a1} crosses itself (segments {min(s1, s2)} and {max(s1, s2)}) "
            f"{where}"
        )
    if s1 > s2:
        s1, s2, a1, a2 = s2, s1, a2, a1
    return f"arcs cross: segments {s1} (arc {a1}) and {s2} (arc {a2}) intersect {where}"


def _touch_reason(layout, v: int, s1: int, s2: int) -> str:
    """Two vertex passages at one target vertex: the arcs touch (or cross) there."""
    a1, a2 = int(layout.segment_arc[s1]), int(layout.segment_arc[s2])
    if s1 > s2:
        s1, s2, a1, a2 = s2, s1, a2, a1
    if s1 == s2:
        return f"arcs touch: segment {s1} (arc {a1}) passes through target vertex {v} twice"
    if a1 == a2:
        return (
            f"arcs touch: arc {a1} passes through target vertex {v} twice (segments {s1} and {s2})"
        )
    return f"arcs touch: segments {s1} (arc {a1}) and {s2} (arc {a2}) both pass through target vertex {v}"


def _rotation_reason(mesh: TriMesh, layout, nodes: SurfacePoints, P: _Pieces) -> str:
    """Compare the counter-clockwise order of the first pieces at each corner with the layout's."""
    rot = layout.rotation
    corners = np.array(sorted(int(c) for c in rot), dtype=np.int64)
    if not len(corners):
        return ""
    lens = np.array([len(rot[c]) for c in corners], dtype=np.int64)
    flat_seg = np.concatenate([np.asarray(rot[c], dtype=np.int64) for c in corners])
    flat_c = np.repeat(corners, lens)
    ends = P.segments[flat_seg]
    starts_here = ends[:, 0] == flat_c
    if not (starts_here | (ends[:, 1] == flat_c)).all():
        i = int(np.flatnonzero(~(starts_here | (ends[:, 1] == flat_c)))[0])
        return f"malformed layout: rotation of corner {flat_c[i]} lists segment {flat_seg[i]}"
    piece = np.where(starts_here, P.first[flat_seg], P.last[flat_seg])
    other = np.where(starts_here, P.pw[piece], P.pu[piece])
    face = nodes.face[flat_c]
    node_xy = nodes.local2d(mesh)
    o2 = np.empty((len(flat_c), 2))
    r = np.arange(len(face))
    V2f = mesh.V2[face]
    Ff = mesh.F[face]
    # the first piece ends at a node, a crossing on a side of the corner's face or a face corner
    at_node = other >= P.nbase_node
    at_vertex = other < P.n
    at_cross = ~at_node & ~at_vertex
    o2[at_node] = node_xy[other[at_node] - P.nbase_node]
    iv = np.argmax(Ff == other[:, None], axis=1)
    o2[at_vertex] = V2f[r, iv][at_vertex]
    k = P.kept_cross[other[at_cross] - P.n]
    e, rc = P.edges[k], r[at_cross]
    i0 = np.argmax(Ff[rc] == mesh.E[e, 0][:, None], axis=1)
    i1 = np.argmax(Ff[rc] == mesh.E[e, 1][:, None], axis=1)
    o2[at_cross] = (1.0 - P.t[k])[:, None] * V2f[rc, i0] + P.t[k][:, None] * V2f[rc, i1]
    d = o2 - node_xy[flat_c]
    grp = np.repeat(np.arange(len(corners)), lens)
    measured = flat_seg[np.lexsort((np.arctan2(d[:, 1], d[:, 0]), grp))]
    ptr = np.r_[0, np.cumsum(lens)]
    hit = np.flatnonzero(measured == np.repeat(flat_seg[ptr[:-1]], lens))
    if len(hit) != len(corners):
        return "malformed layout: a corner's rotation lists a segment twice"
    pos = hit - ptr[:-1]
    local = np.arange(len(flat_seg)) - np.repeat(ptr[:-1], lens)
    idx = np.repeat(ptr[:-1], lens) + (np.repeat(pos, lens) + local) % np.repeat(lens, lens)
    wrong = np.flatnonzero(measured[idx] != flat_seg)
    if not len(wrong):
        return ""
    g = grp[wrong[0]]
    found = measured[idx[ptr[g] : ptr[g + 1]]].tolist()
    return (
        f"cyclic order of arcs at corner {corners[g]} differs from the layout: segments {found} "
        f"run counter-clockwise, the layout has {flat_seg[ptr[g] : ptr[g + 1]].tolist()}"
    )


def _label_patches(ov: Overlay, layout, n_edges: int) -> str:
    """Flood fill, name the regions by their arcs, check them against the patches; set labels."""
    is_arc = np.zeros(n_edges, bool)
    is_arc[ov.arc_edge_id] = True
    comp, ncomp, nface, ncut, ninner, nloops, EFo, bad_edge = kern.extract_patches(
        ov.F, ov.face_edges, n_edges, is_arc, ov.num_vertices
    )
    if bad_edge >= 0:
        return f"tessellation failed: overlay edge {bad_edge} is not manifold"
    num_patches = len(layout.patches)
    sides = -np.ones((len(layout.arcs), 2), np.int64)
    for p, cyc in enumerate(layout.patches):
        for arc, sign in cyc:
            sides[arc, 0 if sign > 0 else 1] = p
    u, w = ov.arc_edges[:, 0], ov.arc_edges[:, 1]
    eid = ov.arc_edge_id
    arc = np.asarray(layout.segment_arc, np.int64)[ov.arc_edge_segment]
    # The face holding the half-edge u -> w lies on its left; see extract_patches for the sides.
    face = np.concatenate([EFo[eid, (u > w).astype(np.int64)], EFo[eid, (w > u).astype(np.int64)]])
    region = comp[face]
    label = np.concatenate([sides[arc, 0], sides[arc, 1]])
    seg = np.concatenate([ov.arc_edge_segment, ov.arc_edge_segment])
    outside = np.flatnonzero((face < 0) & (label >= 0))
    if len(outside):
        # only on a surface with boundary: an arc edge on it with a patch on its outer side
        return (
            f"segment {seg[outside[0]]} runs along the surface boundary with patch "
            f"{label[outside[0]]} outside it"
        )
    if ncomp != num_patches:
        return (
            f"the arcs cut the surface into {ncomp} regions, the layout has {num_patches} patches"
        )
    keep = label >= 0
    region, label, seg = region[keep], label[keep], seg[keep]
    order = np.lexsort((label, region))
    region, label, seg = region[order], label[order], seg[order]
    first = np.r_[True, region[1:] != region[:-1]]
    comp_label = -np.ones(ncomp, np.int64)
    comp_label[region[first]] = label[first]
    clash = np.flatnonzero(label != comp_label[region])
    if len(clash):
        i = clash[0]
        j = np.flatnonzero(region == region[i])[0]
        f0 = int(np.flatnonzero(comp == region[i])[0])
        return (
            f"region of target face {ov.face_of_target[f0]} is bounded as patch {label[j]} by "
            f"segment {seg[j]} and as patch {label[i]} by segment {seg[i]}"
        )
    if (comp_label < 0).any():
        f0 = int(np.flatnonzero(comp == np.flatnonzero(comp_label < 0)[0])[0])
        return f"region of target face {ov.face_of_target[f0]} is bounded by no arc"
    counts = np.bincount(comp_label, minlength=num_patches)
    if (counts != 1).any():
        p = int(np.flatnonzero(counts > 1)[0])
        return (
            f"patch {p} labels {counts[p]} regions and patch {np.flatnonzero(counts == 0)[0]} none"
        )
    ov.patch_of_face = comp_label[comp]
    euler2 = 2 * ninner + ncut - nface
    ov.patch_euler[comp_label] = euler2 // 2
    ov.patch_loops[comp_label] = nloops
    bad = np.flatnonzero((ov.patch_euler != 1) | (ov.patch_loops != 1))
    if len(bad):
        p = int(bad[0])
        return (
            f"patch {p} is not a disk (Euler characteristic {ov.patch_euler[p]}, "
            f"{ov.patch_loops[p]} boundary loops)"
        )
    return ""
