"""Overlay of an embedded layout and its target mesh (paper, Sections 4.2 and 4.3).

The overlay is the common triangulation of the target surface and the embedded arcs. Target faces
that no path touches are copied as they are. Every touched face is split along the path pieces
inside it: its boundary cycle (corners and crossing points, sorted along each side), the nodes
inside it and the pieces (crossing to crossing, node to crossing, node to node) form a small
planar straight-line graph in the face's own 2D frame (:attr:`TriMesh.V2`); the faces of that
graph are walked (next half-edge by angular order) and triangulated by ear clipping. A crossing
is one overlay vertex shared by both faces of its edge, so the overlay is a manifold mesh of the
surface's topology. The per-face work runs in numba (:mod:`layoutopt.overlay._overlay_kernels`).
The input pieces, with vertex passages snapped onto their vertices, are
:mod:`layoutopt.overlay.pieces`; the validity checks :mod:`layoutopt.overlay.validity`; the record
built here :mod:`layoutopt.overlay.record`.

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

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.overlay import _overlay_kernels as kern
from layoutopt.overlay.pieces import Malformed, Pieces, is_open
from layoutopt.overlay.record import CROSSING, MESH_VERTEX, NODE, Overlay
from layoutopt.overlay.validity import (
    boundary_reason,
    crossing_reason,
    label_patches,
    rotation_reason,
    touch_reason,
)
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints

#: Overlay faces with less than this fraction of their target face's area count as tiny.
TINY_AREA_RATIO = 1e-10


def build_overlay(emb: Embedding) -> Overlay:
    """Overlay of an embedding (its layout, nodes and shortened paths); see :func:`build`.

    Examples
    --------
    >>> ov = build_overlay(emb)
    >>> ov.is_valid, ov.reason, ov.num_faces
    """
    p = emb.paths
    return build(
        emb.mesh,
        emb.layout,
        emb.nodes,
        p.offsets,
        p.edges,
        p.t,
        vertex=p.vertex,
        end_faces=(p.a.face, p.b.face),
    )


def build(
    mesh: TriMesh,
    layout,
    nodes: SurfacePoints,
    offsets: np.ndarray,
    edges: np.ndarray,
    t: np.ndarray,
    vertex: np.ndarray | None = None,
    end_faces: tuple[np.ndarray, np.ndarray] | None = None,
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
    end_faces : ((S,), (S,)) int, optional
        The face each segment's path starts and ends in (:attr:`PathSet.a` / ``b``): a node's
        face, except at a crease node whose path leaves on the other side of its edge
        (:mod:`layoutopt.embedding.creases`). ``None``: the nodes' faces.

    Returns
    -------
    Overlay
        With ``is_valid`` and a one-line ``reason``. Malformed inputs (paths that do not join
        their nodes through adjacent faces, out-of-range ids) give an invalid overlay that is the
        target mesh itself, without arcs.
    """
    try:
        P = Pieces(mesh, layout, nodes, offsets, edges, t, vertex, end_faces)
    except Malformed as exc:
        return _bare_overlay(mesh, layout, f"malformed input: {exc}")
    return _assemble(mesh, layout, nodes, P)


# ---------------------------------------------------------------------------- assembly
@dataclass
class _ArcLabels:
    """The arc each overlay vertex lies on, for the side-face rule of the tessellation: per kept
    crossing ``cross``, per target vertex ``vertex`` (snapped passages; ``-1`` elsewhere), per
    node ``node`` (``-2`` a corner, on the arcs that start or end there), and each arc's two end
    nodes ``ends (A, 2)``."""

    cross: np.ndarray
    vertex: np.ndarray
    node: np.ndarray
    ends: np.ndarray


def _arc_labels(layout, P: Pieces) -> _ArcLabels:
    arc_of_seg = np.asarray(layout.segment_arc, np.int64)
    cross_arc = arc_of_seg[P.kseg]
    vertex_arc = -np.ones(P.n, np.int64)
    vertex_arc[P.vertex[P.snapped]] = cross_arc[P.snapped]
    # a sample lies on the arc of its segments, a corner on the arcs that start or end there
    # (segments run arc by arc, in arc order)
    node_arc = -np.ones(P.N, np.int64)
    node_arc[P.segments[:, 0]] = arc_of_seg
    node_arc[P.segments[:, 1]] = arc_of_seg
    node_arc[np.asarray(layout.is_corner, bool)] = -2
    num_arcs = len(layout.arcs)
    first_seg = np.searchsorted(arc_of_seg, np.arange(num_arcs))
    last_seg = np.searchsorted(arc_of_seg, np.arange(num_arcs), side="right") - 1
    arc_ends = np.stack([P.segments[first_seg, 0], P.segments[last_seg, 1]], axis=1)
    return _ArcLabels(cross_arc, vertex_arc, node_arc, arc_ends)


@dataclass
class _EdgeSplits:
    """Target edges split at the crossings that stay crossings and at the nodes on boundary edges.

    Split points have flat ids: the ``K`` crossings ``0..K-1`` (only the kept ones split), then
    ``K + j`` for boundary node ``j``, whose overlay vertex is the node itself. ``edge``, ``t``,
    ``vid``, ``arc`` and ``seg`` are per flat id; ``sorted`` lists the splitting ones edge by edge
    along ``t``, edge ``e``'s at ``ptr[e] : ptr[e + 1]`` (``count[e]`` of them).
    """

    ids: np.ndarray
    edge: np.ndarray
    t: np.ndarray
    vid: np.ndarray
    arc: np.ndarray
    seg: np.ndarray
    count: np.ndarray
    ptr: np.ndarray
    sorted: np.ndarray


def _edge_splits(mesh: TriMesh, P: Pieces, arcs: _ArcLabels) -> _EdgeSplits:
    nb = len(P.bnode)
    split = np.concatenate([P.kept_cross, P.K + np.arange(nb)]).astype(np.int64)
    s_edges = np.concatenate([P.edges, P.bedge])
    s_t = np.concatenate([P.t, P.bt])
    s_vid = np.concatenate([P.cross_vid, P.nbase_node + P.bnode])
    s_arc = np.concatenate([arcs.cross, arcs.node[P.bnode]])
    node_seg = np.zeros(P.N, np.int64)
    node_seg[P.segments[::-1].ravel()] = np.repeat(np.arange(len(P.segments))[::-1], 2)
    s_seg = np.concatenate([P.kseg, node_seg[P.bnode]])
    ncross = np.bincount(s_edges[split], minlength=mesh.num_edges)
    edge_ptr = np.zeros(mesh.num_edges + 1, np.int64)
    np.cumsum(ncross, out=edge_ptr[1:])
    cross_sorted = split[np.lexsort((s_t[split], s_edges[split]))].astype(np.int64)
    return _EdgeSplits(split, s_edges, s_t, s_vid, s_arc, s_seg, ncross, edge_ptr, cross_sorted)


def _pieces_along_edges(
    mesh: TriMesh, P: Pieces, sp: _EdgeSplits
) -> tuple[np.ndarray, tuple[int, int, int] | None]:
    """Overlay edge id of every piece that runs along a target edge (the target-edge piece
    between its two ends, ``-1`` for the other pieces), and the first such piece that another arc
    crosses between its ends as ``(segment, other segment, target face)``, or ``None``."""
    n, N, E = P.n, P.N, mesh.E
    piece_eid = np.full(len(P.pu), -1, np.int64)
    alg = np.flatnonzero(P.along >= 0)
    if not len(alg):
        return piece_eid, None
    nb = len(P.bnode)
    e = P.along[alg]
    rank = np.empty(P.K + nb, np.int64)
    rank[sp.sorted] = np.arange(len(sp.ids)) - sp.ptr[sp.edge[sp.sorted]]
    flat_of_node = -np.ones(N, np.int64)
    flat_of_node[P.bnode] = P.K + np.arange(nb)

    def position(vid):
        # 0 at E[e, 0], r + 1 at the edge's r-th split point, ncross + 1 at E[e, 1]
        at_v = vid < n
        at_node = vid >= P.nbase_node
        k = P.kept_cross[np.where(at_v | at_node, 0, vid - n)] if P.K1 else np.zeros_like(vid)
        k = np.where(at_node, flat_of_node[np.clip(vid - P.nbase_node, 0, N - 1)], k)
        return np.where(at_v, np.where(vid == E[e, 0], 0, sp.count[e] + 1), rank[k] + 1)

    pu_pos, pw_pos = position(P.pu[alg]), position(P.pw[alg])
    lo = np.minimum(pu_pos, pw_pos)
    gap = np.abs(pu_pos - pw_pos) != 1
    run_clash = None
    if gap.any():
        # another arc crosses the target edge between the piece's ends
        i = int(np.flatnonzero(gap)[0])
        other = sp.sorted[sp.ptr[e[i]] + lo[i]]
        run_clash = (int(P.pseg[alg[i]]), int(sp.seg[other]), int(P.pface[alg[i]]))
    eid = sp.ptr[e] + e + lo
    piece_eid[alg[~gap]] = eid[~gap]
    return piece_eid, run_clash


@dataclass
class _Tessellation:
    """The overlay's faces and the per-face results of the tessellation kernel.

    Triangles of target face ``f`` are rows ``ptr[f] : ptr[f + 1]`` of ``tri``/``teid`` (a
    touched face's count is an upper bound; rows it leaves unwritten start with ``-1``).
    ``tfaces`` are the touched target faces; ``status``, ``pair`` and ``side`` are the kernel's
    verdict, the two crossing pieces and the side faces it had to write, per touched face.
    """

    tri: np.ndarray
    teid: np.ndarray
    ntri: np.ndarray
    tfaces: np.ndarray
    untouched: np.ndarray
    n_edges: int
    status: np.ndarray
    pair: np.ndarray
    side: np.ndarray


def _tessellate(
    mesh: TriMesh,
    nodes: SurfacePoints,
    P: Pieces,
    arcs: _ArcLabels,
    sp: _EdgeSplits,
    piece_eid: np.ndarray,
) -> _Tessellation:
    """Split every touched target face along its inner pieces (or the crossings on its sides) and
    copy the others; raises ZeroDivisionError on a degenerate arrangement (the kernel's)."""
    N = P.N
    m, ne = mesh.num_faces, mesh.num_edges
    FE = mesh.FE
    c_f = sp.count[FE].sum(axis=1)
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
    kern.copy_faces(mesh.F, FE, sp.ptr, untouched, tri_ptr[untouched], tri, teid)

    ninner = c_f[tfaces] + 3 * k_f[tfaces]
    int_ptr = np.zeros(len(tfaces) + 1, np.int64)
    np.cumsum(ninner, out=int_ptr[1:])
    int_ptr += ne + len(sp.ids)  # after the target-edge pieces
    pptr = np.zeros(len(tfaces) + 1, np.int64)
    np.cumsum(pcount, out=pptr[1:])
    nb_f = 3 + c_f[tfaces]
    max_v = int((nb_f + k_f[tfaces]).max(initial=3))
    max_e = int((nb_f + pcount + k_f[tfaces]).max(initial=3))
    fstatus = np.zeros(len(tfaces), np.int64)
    fpair = -np.ones((len(tfaces), 2), np.int64)
    fside = np.zeros(len(tfaces), np.int64)
    kern.tessellate(
        mesh.F, FE, mesh.E, mesh.V2, sp.ptr, sp.sorted, sp.t, sp.vid, nodes.bary,
        P.nbase_node, P.nbase_node + N, arcs.vertex, sp.arc, arcs.node, arcs.ends,
        tfaces.astype(np.int64), pptr, P.pu[porder], P.pw[porder], porder.astype(np.int64),
        tri_ptr[tfaces], ntri[tfaces], int_ptr, max_v, max_e, tri, teid, piece_eid, fstatus,
        fpair, fside,
    )  # fmt: skip
    return _Tessellation(
        tri, teid, ntri, tfaces, untouched, int(int_ptr[-1]), fstatus, fpair, fside
    )


def _vertices(mesh: TriMesh, layout, nodes: SurfacePoints, P: Pieces) -> tuple[np.ndarray, ...]:
    """Overlay vertex positions ``V``, provenance ``vkind``, ``vref``, and the corner and
    T-junction labels (numbering: the module docstring)."""
    n, K1, N, E = P.n, P.K1, P.N, mesh.E
    kc = P.kept_cross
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
    return V, vkind, vref, corner_mask, tjunction_patch


def _assemble(mesh: TriMesh, layout, nodes: SurfacePoints, P: Pieces) -> Overlay:
    arcs = _arc_labels(layout, P)
    sp = _edge_splits(mesh, P, arcs)
    # pieces along target edges are target-edge pieces: the one between their two ends
    piece_eid, run_clash = _pieces_along_edges(mesh, P, sp)
    try:
        tess = _tessellate(mesh, nodes, P, arcs, sp, piece_eid)
    except ZeroDivisionError:
        # Points that coincide in floating point inside one target face (a projection onto
        # another surface can place them so) leave the ear clipping a zero-length edge:
        # a degenerate arrangement, invalid like the faces the kernel reports itself.
        return _bare_overlay(
            mesh, layout, "tessellation failed: degenerate arrangement in a target face"
        )
    tri, teid = tess.tri, tess.teid
    face_of_target = np.repeat(np.arange(mesh.num_faces), tess.ntri)
    written = tri[:, 0] >= 0
    if not written.all():
        tri, teid, face_of_target = tri[written], teid[written], face_of_target[written]
    V, vkind, vref, corner_mask, tjunction_patch = _vertices(mesh, layout, nodes, P)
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
    va = arcs.vertex[mesh.F[tess.untouched]]
    whole_side = int(((va[:, 0] >= 0) & (va[:, 0] == va[:, 1]) & (va[:, 0] == va[:, 2])).sum())
    side = int(tess.side.sum()) + whole_side
    ov.stats = _stats(mesh, ov, len(tess.tfaces), P.K1, P, side)
    _judge(ov, mesh, layout, nodes, P, tess, run_clash, piece_eid, sp)
    return ov


def _judge(
    ov: Overlay,
    mesh: TriMesh,
    layout,
    nodes: SurfacePoints,
    P: Pieces,
    tess: _Tessellation,
    run_clash: tuple[int, int, int] | None,
    piece_eid: np.ndarray,
    sp: _EdgeSplits,
) -> None:
    """Set ``ov.reason`` to the first failure in the module docstring's order (and the
    conflicting segments), or label the patches and set ``ov.is_valid``."""
    bad = np.flatnonzero(tess.status != kern.STATUS_OK)
    crossing = np.flatnonzero(tess.status == kern.STATUS_CROSSING)
    if len(crossing):
        i = crossing[0]
        s1, s2 = (int(P.pseg[q]) for q in tess.pair[i])
        ov.reason = crossing_reason(layout, s1, s2, f"in target face {tess.tfaces[i]}")
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return
    if run_clash is not None:
        s1, s2, face = run_clash
        ov.reason = crossing_reason(layout, s1, s2, f"on a side of target face {face}")
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return
    if P.touch is not None:
        v, s1, s2 = P.touch
        ov.reason = touch_reason(layout, v, s1, s2)
        ov.conflict_segments = np.array([s1, s2], np.int64)
        return
    if is_open(mesh, layout):
        ov.reason, ov.conflict_segments = boundary_reason(
            mesh, layout, P, piece_eid, sp.ptr, sp.count
        )
        if ov.reason:
            return
    if len(bad):
        ov.reason = (
            f"tessellation failed in target face {tess.tfaces[bad[0]]} (degenerate arrangement, "
            f"{len(bad)} face(s))"
        )
        return
    ov.reason = rotation_reason(mesh, layout, nodes, P)
    if ov.reason:
        return
    ov.reason = label_patches(ov, layout, tess.n_edges)
    ov.is_valid = not ov.reason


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
    P: Pieces | None = None,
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
