"""Overlay of an embedded layout and its target mesh (paper, Sections 4.2 and 4.3).

The overlay is the common triangulation of the target surface and the embedded arcs. Target faces
that no path touches are copied as they are. Every touched face is split along the path pieces
inside it: its boundary cycle (corners and crossing points, sorted along each side), the nodes
inside it and the pieces (crossing to crossing, node to crossing, node to node) form a small
planar straight-line graph in the face's own 2D frame (:attr:`TriMesh.V2`); the faces of that
graph are walked (next half-edge by angular order) and triangulated by ear clipping. A crossing
is one overlay vertex shared by both faces of its edge, so the overlay is a manifold mesh of the
surface's topology. The per-face work runs in numba (:mod:`layoutopt._overlay_kernels`).

Patches are the regions of a flood fill across non-arc edges, each named by the patch on the left
of its bounding arcs (``docs/contracts.md``). An embedding is valid when no two arcs meet away from
their shared nodes, the cyclic order of arcs at every corner is the layout's rotation, and the
regions are the layout's patches, one to one, each a disk. :func:`build` never raises on an invalid
embedding: it reports the first failure in :attr:`Overlay.reason`, one line, in this order:
malformed input, crossing arcs, a failed tessellation, cyclic order, region count, region labels,
disks.

Overlay vertices are numbered target vertices first (``n``), then crossings in flat order (``K``),
then nodes (``N``): ``vref`` is the index inside each block.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import _overlay_kernels as kern
from .mesh import TriMesh
from .surface_point import SurfacePoints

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
        Vertex provenance: ``0`` target vertex, ``1`` crossing (flat crossing index), ``2`` node.
    face_of_target : (nf,) int64
        Target face containing each overlay face.
    face_edges : (nf, 3) int64
        Overlay edge id of local edge ``i`` (``F[f, i] -> F[f, (i + 1) % 3]``) of each face.
    arc_edges : (na, 2) int64
        Overlay edges along the arcs, directed like their segment, in segment order.
    arc_edge_segment, arc_edge_id, arc_edge_face : (na,) int64
        Segment, overlay edge id and target face of each arc edge.
    patch_of_face : (nf,) int64
        Layout patch of each face, ``-1`` where the embedding is invalid and no label applies.
    corner_mask : (nv,) bool
        Vertices that are layout corners.
    patch_euler, patch_loops : (P,) int64
        Euler characteristic and boundary loop count of each patch cut open along its arcs
        (``-1`` when the patch has no region).
    is_valid : bool
    reason : str
        Empty when valid, else one line naming the failure and where it is.
    stats : dict
        Counts: vertices, faces, touched target faces, crossings, tiny and flipped faces.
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
    patch_euler: np.ndarray
    patch_loops: np.ndarray
    is_valid: bool
    reason: str
    stats: dict = field(default_factory=dict)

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
        from .io_utils import atomic_write_text

        verdict = "valid" if self.is_valid else f"invalid: {self.reason}"
        lines = [f"# layoutopt overlay, {verdict}"]
        lines += [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in self.V]
        order = np.argsort(self.patch_of_face, kind="stable")
        labels = self.patch_of_face[order]
        starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
        for lo, hi in zip(starts, np.r_[starts[1:], len(order)]):
            p = int(labels[lo])
            lines.append(f"g patch_{p}" if p >= 0 else "g unlabeled")
            lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in self.F[order[lo:hi]]]
        lines.append("g arcs")
        lines += [f"l {a + 1} {b + 1}" for a, b in self.arc_edges]
        atomic_write_text(path, "\n".join(lines) + "\n")


class _Malformed(Exception):
    """Inputs that do not describe paths of the layout's segments on the mesh."""


def build(
    mesh: TriMesh,
    layout,
    nodes: SurfacePoints,
    offsets: np.ndarray,
    edges: np.ndarray,
    t: np.ndarray,
) -> Overlay:
    """Overlay of an embedded layout: tessellation, provenance, patches and validity.

    Parameters
    ----------
    mesh : TriMesh
        Target surface.
    layout : Layout
        Uses ``num_nodes``, ``segments (S, 2)``, ``segment_arc (S,)``, ``arcs``, ``patches`` and
        ``rotation`` (``docs/contracts.md``).
    nodes : SurfacePoints
        ``N = layout.num_nodes`` node positions, strictly inside their faces.
    offsets : (S + 1,) int
        Segment ``s`` crosses ``edges[offsets[s]:offsets[s + 1]]``, from ``segments[s, 0]`` to
        ``segments[s, 1]``.
    edges : (K,) int
        Crossed target edges.
    t : (K,) float
        Crossing parameters in ``(0, 1)``: the point ``(1 - t) V[E[e, 0]] + t V[E[e, 1]]``.

    Returns
    -------
    Overlay
        With ``is_valid`` and a one-line ``reason``. Malformed inputs (paths that do not join
        their nodes through adjacent faces, out-of-range ids) give an invalid overlay that is the
        target mesh itself, without arcs.
    """
    try:
        P = _Pieces(mesh, layout, nodes, offsets, edges, t)
    except _Malformed as exc:
        return _bare_overlay(mesh, layout, f"malformed input: {exc}")
    return _assemble(mesh, layout, nodes, P)


# ---------------------------------------------------------------------------- input and pieces
class _Pieces:
    """Path pieces (one straight piece per face a segment passes through), checked for consistency.

    Segment ``s`` has ``cnt[s] + 1`` pieces, ids ``pstart[s] ..``; piece ``j`` runs from overlay
    vertex ``pu`` to ``pw`` inside target face ``pface``.
    """

    def __init__(self, mesh, layout, nodes, offsets, edges, t):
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

        cnt = np.diff(offsets)
        pstart = offsets[:-1] + np.arange(S)
        pseg = np.repeat(np.arange(S), cnt + 1)
        j = np.arange(K + S) - pstart[pseg]
        first, last = j == 0, j == cnt[pseg]
        kprev, knext = offsets[pseg] + j - 1, offsets[pseg] + j
        a, b = segments[pseg, 0], segments[pseg, 1]
        nbase_node = n + K
        self.pu = np.where(first, nbase_node + a, n + kprev)
        self.pw = np.where(last, nbase_node + b, n + knext)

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
        kseg = np.repeat(np.arange(S), cnt)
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
        self.segments, self.offsets, self.edges, self.t = segments, offsets, edges, t
        self.cnt, self.pstart, self.pseg, self.pface = cnt, pstart, pseg, pface
        self.n, self.K, self.N, self.S = n, K, N, S


# ---------------------------------------------------------------------------- assembly
def _assemble(mesh: TriMesh, layout, nodes: SurfacePoints, P: _Pieces) -> Overlay:
    n, K, N = P.n, P.K, P.N
    m, ne = mesh.num_faces, mesh.num_edges
    FE = mesh.FE

    ncross = np.bincount(P.edges, minlength=ne)
    edge_ptr = np.zeros(ne + 1, np.int64)
    np.cumsum(ncross, out=edge_ptr[1:])
    cross_sorted = np.lexsort((P.t, P.edges)).astype(np.int64)
    c_f = ncross[FE].sum(axis=1)
    used = np.zeros(N, bool)
    used[P.segments.ravel()] = True
    k_f = np.bincount(nodes.face[used], minlength=m)

    porder = np.argsort(P.pface, kind="stable")
    tfaces, pcount = np.unique(P.pface[porder], return_counts=True)
    touched = np.zeros(m, bool)
    touched[tfaces] = True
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
    int_ptr += ne + K
    n_edges = int(int_ptr[-1])
    pptr = np.zeros(len(tfaces) + 1, np.int64)
    np.cumsum(pcount, out=pptr[1:])
    nb_f = 3 + c_f[tfaces]
    max_v = int((nb_f + k_f[tfaces]).max(initial=3))
    max_e = int((nb_f + pcount + k_f[tfaces]).max(initial=3))
    piece_eid = np.full(K + P.S, -1, np.int64)
    fstatus = np.zeros(len(tfaces), np.int64)
    fpair = -np.ones((len(tfaces), 2), np.int64)
    kern.tessellate(
        mesh.F, FE, mesh.E, mesh.V2, edge_ptr, cross_sorted, P.t, nodes.bary, n, n + K, n + K + N,
        tfaces.astype(np.int64), pptr, P.pu[porder], P.pw[porder], porder.astype(np.int64),
        tri_ptr[tfaces], ntri[tfaces], int_ptr, max_v, max_e, tri, teid, piece_eid, fstatus, fpair,
    )  # fmt: skip
    face_of_target = np.repeat(np.arange(m), ntri)
    written = tri[:, 0] >= 0
    if not written.all():
        tri, teid, face_of_target = tri[written], teid[written], face_of_target[written]

    E = mesh.E
    V = np.concatenate(
        [
            mesh.V,
            (1.0 - P.t)[:, None] * mesh.V[E[P.edges, 0]] + P.t[:, None] * mesh.V[E[P.edges, 1]],
            nodes.positions(mesh),
        ]
    )
    vkind = np.repeat(np.array([MESH_VERTEX, CROSSING, NODE]), [n, K, N])
    vref = np.concatenate([np.arange(n), np.arange(K), np.arange(N)])
    corner_mask = np.zeros(len(V), bool)
    corner_mask[n + K :] = np.asarray(layout.is_corner, bool)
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
        patch_euler=-np.ones(num_patches, np.int64),
        patch_loops=-np.ones(num_patches, np.int64),
        is_valid=False,
        reason="",
    )
    ov.stats = _stats(mesh, ov, len(tfaces), K)

    bad = np.flatnonzero(fstatus != kern.STATUS_OK)
    crossing = np.flatnonzero(fstatus == kern.STATUS_CROSSING)
    if len(crossing):
        i = crossing[0]
        ov.reason = _crossing_reason(layout, P, int(tfaces[i]), *fpair[i])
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
        patch_euler=-np.ones(num_patches, np.int64),
        patch_loops=-np.ones(num_patches, np.int64),
        is_valid=False,
        reason=reason,
    )
    ov.stats = _stats(mesh, ov, 0, 0)
    return ov


def _stats(mesh: TriMesh, ov: Overlay, touched: int, crossings: int) -> dict:
    tiny, flipped, min_ratio = kern.face_stats(
        ov.V, ov.F, ov.face_of_target, mesh.face_areas, mesh.face_normals, TINY_AREA_RATIO
    )
    return {
        "vertices": ov.num_vertices,
        "faces": ov.num_faces,
        "touched_faces": touched,
        "crossings": crossings,
        "tiny_faces": int(tiny),
        "flipped_faces": int(flipped),
        "min_area_ratio": float(min(min_ratio, 1.0)),
    }


# ---------------------------------------------------------------------------- validity
def _crossing_reason(layout, P: _Pieces, face: int, p1: int, p2: int) -> str:
    s1, s2 = int(P.pseg[p1]), int(P.pseg[p2])
    a1, a2 = int(layout.segment_arc[s1]), int(layout.segment_arc[s2])
    if s1 == s2:
        return f"arcs cross: segment {s1} (arc {a1}) crosses itself in target face {face}"
    if a1 == a2:
        return (
            f"arcs cross: arc {a1} crosses itself (segments {min(s1, s2)} and {max(s1, s2)}) "
            f"in target face {face}"
        )
    if s1 > s2:
        s1, s2, a1, a2 = s2, s1, a2, a1
    return (
        f"arcs cross: segments {s1} (arc {a1}) and {s2} (arc {a2}) intersect in target face {face}"
    )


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
    piece = np.where(starts_here, P.pstart[flat_seg], P.pstart[flat_seg] + P.cnt[flat_seg])
    other = np.where(starts_here, P.pw[piece], P.pu[piece])
    face = nodes.face[flat_c]
    node_xy = nodes.local2d(mesh)
    o2 = np.empty((len(flat_c), 2))
    at_node = other >= P.n + P.K
    o2[at_node] = node_xy[other[at_node] - P.n - P.K]
    k = other[~at_node] - P.n
    e, f = P.edges[k], face[~at_node]
    Ff = mesh.F[f]
    i0 = np.argmax(Ff == mesh.E[e, 0][:, None], axis=1)
    i1 = np.argmax(Ff == mesh.E[e, 1][:, None], axis=1)
    V2f = mesh.V2[f]
    r = np.arange(len(f))
    o2[~at_node] = (1.0 - P.t[k])[:, None] * V2f[r, i0] + P.t[k][:, None] * V2f[r, i1]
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
    region = comp[
        np.concatenate([EFo[eid, (u > w).astype(np.int64)], EFo[eid, (w > u).astype(np.int64)]])
    ]
    label = np.concatenate([sides[arc, 0], sides[arc, 1]])
    seg = np.concatenate([ov.arc_edge_segment, ov.arc_edge_segment])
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
