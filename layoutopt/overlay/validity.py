"""The validity checks of an overlay and their one-line reasons (paper, Section 4.3): crossing and
touching arcs, the surface boundary of an open layout, the cyclic order of arcs at the corners,
and the regions of the flood fill against the layout's patches (one each, disks)."""

from __future__ import annotations

import numpy as np

from layoutopt.embedding.geodesic import _ranges
from layoutopt.overlay import _overlay_kernels as kern
from layoutopt.overlay.pieces import Pieces
from layoutopt.overlay.record import Overlay
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import SurfacePoints


def boundary_reason(mesh, layout, P, piece_eid, edge_ptr, ncross) -> tuple[str, np.ndarray]:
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


def crossing_reason(layout, s1: int, s2: int, where: str) -> str:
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


def touch_reason(layout, v: int, s1: int, s2: int) -> str:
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


def rotation_reason(mesh: TriMesh, layout, nodes: SurfacePoints, P: Pieces) -> str:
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
    # the first piece lies in its own face (the corner's, or one across the corner's crease edge)
    face = P.pface[piece]
    o2 = np.empty((len(flat_c), 2))
    r = np.arange(len(face))
    V2f = mesh.V2[face]
    Ff = mesh.F[face]
    # the first piece ends at a node, a crossing on a side of the corner's face or a face corner
    at_node = other >= P.nbase_node
    at_vertex = other < P.n
    at_cross = ~at_node & ~at_vertex
    o2[at_node] = _node_xy(mesh, nodes, P, other[at_node] - P.nbase_node, face[at_node])
    iv = np.argmax(Ff == other[:, None], axis=1)
    o2[at_vertex] = V2f[r, iv][at_vertex]
    k = P.kept_cross[other[at_cross] - P.n]
    e, rc = P.edges[k], r[at_cross]
    i0 = np.argmax(Ff[rc] == mesh.E[e, 0][:, None], axis=1)
    i1 = np.argmax(Ff[rc] == mesh.E[e, 1][:, None], axis=1)
    o2[at_cross] = (1.0 - P.t[k])[:, None] * V2f[rc, i0] + P.t[k][:, None] * V2f[rc, i1]
    d = o2 - _node_xy(mesh, nodes, P, flat_c, face)
    across = np.flatnonzero(face != nodes.face[flat_c])
    if len(across):
        # unfold the other face onto the corner's across their shared (crease) edge: a rotation
        # taking the edge's direction in one frame to its direction in the other
        en = P.node_edge[flat_c[across]]
        ta = _edge_direction(mesh, en, face[across])
        tb = _edge_direction(mesh, en, nodes.face[flat_c[across]])
        c = (ta * tb).sum(1)
        sn = ta[:, 0] * tb[:, 1] - ta[:, 1] * tb[:, 0]
        u = d[across]
        d[across] = np.stack([c * u[:, 0] - sn * u[:, 1], sn * u[:, 0] + c * u[:, 1]], axis=1)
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


def _edge_direction(mesh: TriMesh, e: np.ndarray, face: np.ndarray) -> np.ndarray:
    """(k, 2) unit direction ``E[e, 0] -> E[e, 1]`` in the frame of ``face`` (a face of ``e``)."""
    Ff = mesh.F[face]
    i0 = np.argmax(Ff == mesh.E[e, 0][:, None], axis=1)
    i1 = np.argmax(Ff == mesh.E[e, 1][:, None], axis=1)
    d = mesh.V2[face, i1] - mesh.V2[face, i0]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _node_xy(mesh: TriMesh, nodes: SurfacePoints, P, ids: np.ndarray, face: np.ndarray):
    """(k, 2) nodes ``ids`` in the frames of ``face``: their own face, or a face across the edge
    they lie on (a node on an edge, :attr:`Pieces.node_edge`)."""
    xy = nodes[ids].local2d(mesh)
    across = np.flatnonzero(face != nodes.face[ids])
    if len(across):
        e = P.node_edge[ids[across]]
        j = np.searchsorted(P.bnode, ids[across])
        t = P.bt[j]
        f = face[across]
        Ff = mesh.F[f]
        i0 = np.argmax(Ff == mesh.E[e, 0][:, None], axis=1)
        i1 = np.argmax(Ff == mesh.E[e, 1][:, None], axis=1)
        xy[across] = (1.0 - t)[:, None] * mesh.V2[f, i0] + t[:, None] * mesh.V2[f, i1]
    return xy


def label_patches(ov: Overlay, layout, n_edges: int) -> str:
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
