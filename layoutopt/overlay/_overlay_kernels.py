"""Numba kernels of :mod:`layoutopt.overlay`: per-face arrangement, ear clipping, patch extraction.

All kernels work on flat arrays prepared by :func:`layoutopt.overlay.build`; see there for the
meaning of every argument. Overlay edges carry global ids:

* ``[0, ne + K')``: pieces of target edges (``K'`` crossings that are not snapped onto a target
  vertex). Target edge ``e`` crossed ``c_e`` times is split into ``c_e + 1`` pieces with ids
  ``edge_ptr[e] + e + j``, ``j`` counted from ``E[e, 0]``. A path piece that runs along a target
  edge (between two snapped vertex passages, say) is one of these and never reaches the kernels.
* ``[ne + K', ...)``: edges inside touched target faces (path pieces, bridges, ear-clipping
  diagonals), ``c_f + 3 k_f`` per face (``c_f`` crossings on its sides, ``k_f`` nodes inside).

Path pieces inside a face run between nodes, crossings on its sides and its corners (a piece that
ends at a vertex passage ends at the corner).

Per-face status codes written by :func:`tessellate`: ``0`` fine, ``1`` two path pieces intersect
(``fpair`` holds their global piece ids), ``2`` the triangle or edge count differs from the Euler
count of a valid arrangement, ``3`` a degenerate polygon (fewer than 3 sides or no visible
bridge).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from layoutopt._kernels.union_find import find, union

STATUS_OK = 0
STATUS_CROSSING = 1
STATUS_COUNT = 2
STATUS_DEGENERATE = 3

#: Ears thinner than this (twice the area over the summed squared sides) or with another vertex
#: this close to them are clipped only when no better ear exists: that avoids slivers along
#: straight runs through sample nodes, where rounding decides which side a vertex lies on.
EAR_TOL = 1e-12

#: Relative rounding allowance of the orientation tests between path pieces.
COLLINEAR_TOL = 1e-13


@njit(cache=True)
def _orient(x, y, a, b, c):
    """Twice the signed area of local vertices ``a, b, c`` (positive when counter-clockwise)."""
    return (x[b] - x[a]) * (y[c] - y[a]) - (y[b] - y[a]) * (x[c] - x[a])


@njit(cache=True)
def _sgn(v, tol):
    if v > tol:
        return 1
    if v < -tol:
        return -1
    return 0


@njit(cache=True)
def _intersect(x, y, a1, b1, a2, b2):
    """Do the closed segments ``a1 b1`` and ``a2 b2`` (local vertex ids) meet, shared ends aside?

    Segments that share an endpoint meet only if they overlap along a common direction. An
    orientation within rounding of zero (``COLLINEAR_TOL`` times the coordinate scale times the
    lengths) counts as zero: the samples of a straight arc are collinear, and rounding must not
    make two of its segments cross.
    """
    if (a1 == a2 and b1 == b2) or (a1 == b2 and b1 == a2):
        return True
    s, p, q = -1, -1, -1
    if a1 == a2 or a1 == b2:
        s, p, q = a1, b1, (b2 if a1 == a2 else a2)
    elif b1 == a2 or b1 == b2:
        s, p, q = b1, a1, (b2 if b1 == a2 else a2)
    if s >= 0:
        if _orient(x, y, s, p, q) != 0.0:
            return False
        return (x[p] - x[s]) * (x[q] - x[s]) + (y[p] - y[s]) * (y[q] - y[s]) > 0.0
    len1 = np.hypot(x[b1] - x[a1], y[b1] - y[a1])
    len2 = np.hypot(x[b2] - x[a2], y[b2] - y[a2])
    scale = 0.0
    for v in (a1, b1, a2, b2):
        scale = max(scale, abs(x[v]), abs(y[v]))
    tol = COLLINEAR_TOL * (scale + len1 + len2)
    o1 = _sgn(_orient(x, y, a1, b1, a2), tol * len1)
    o2 = _sgn(_orient(x, y, a1, b1, b2), tol * len1)
    o3 = _sgn(_orient(x, y, a2, b2, a1), tol * len2)
    o4 = _sgn(_orient(x, y, a2, b2, b1), tol * len2)
    # an endpoint on the other segment's line meets it only inside that segment (CLRS)
    if o1 == 0 and _within(x, y, a1, b1, a2):
        return True
    if o2 == 0 and _within(x, y, a1, b1, b2):
        return True
    if o3 == 0 and _within(x, y, a2, b2, a1):
        return True
    if o4 == 0 and _within(x, y, a2, b2, b1):
        return True
    return o1 * o2 < 0 and o3 * o4 < 0


@njit(cache=True)
def _within(x, y, a, b, c):
    """Is ``c``, taken to lie on the line ``a b``, inside the segment (dominant-axis projection)?"""
    if abs(x[b] - x[a]) >= abs(y[b] - y[a]):
        return min(x[a], x[b]) <= x[c] <= max(x[a], x[b])
    return min(y[a], y[b]) <= y[c] <= max(y[a], y[b])


@njit(cache=True)
def _side_tri(va, vb, vc, varc, gid, nbase_node, arc_ends):
    """Do the local vertices ``va, vb, vc`` lie on one arc?

    ``varc`` is the arc of each local vertex: ``-1`` off the arcs, ``-2`` a layout corner (on the
    arcs that end there, ``arc_ends``). Such a triangle lies on one side of its patch: the harmonic
    map sends it onto a segment of the rectangle's edge (a *side face*).
    """
    arc = -1
    for v in (va, vb, vc):
        if varc[v] == -1:
            return False
        if varc[v] >= 0:
            if arc < 0:
                arc = varc[v]
            elif varc[v] != arc:
                return False
    if arc < 0:
        return False
    for v in (va, vb, vc):
        if varc[v] == -2:
            node = gid[v] - nbase_node
            if arc_ends[arc, 0] != node and arc_ends[arc, 1] != node:
                return False
    return True


@njit(cache=True)
def _side_ear(k, poly_v, prv, nxt, varc, gid, nbase_node, arc_ends):
    """Is the ear at polygon vertex ``k`` a side face (:func:`_side_tri`)?"""
    return _side_tri(poly_v[prv[k]], poly_v[k], poly_v[nxt[k]], varc, gid, nbase_node, arc_ends)


@njit(cache=True)
def _put_tri(out_tri, out_eid, r, gid, poly_v, a, b, c, leid, eid_ca):
    """Write the ear ``a - b - c`` of a polygon as output triangle ``r``: global vertex ids and
    the overlay edge ids of its sides ``a b``, ``b c`` and ``c a`` (``eid_ca``)."""
    out_tri[r, 0] = gid[poly_v[a]]
    out_tri[r, 1] = gid[poly_v[b]]
    out_tri[r, 2] = gid[poly_v[c]]
    out_eid[r, 0] = leid[a]
    out_eid[r, 1] = leid[b]
    out_eid[r, 2] = eid_ca


@njit(cache=True)
def _ear_clip(
    m, poly_v, poly_e, x, y, mask, varc, gid, nbase_node, arc_ends, nxt, prv, leid, obase, cap,
    written, dbase, out_tri, out_eid,
):  # fmt: skip
    """Triangulate the counter-clockwise polygon ``poly_v[:m]`` (local vertex ids) by ear clipping.

    ``poly_e[k]`` is the overlay edge id of the side from vertex ``k`` to ``k + 1``. Among the
    valid ears the best-shaped one is clipped first (``EAR_TOL`` sets the preference order),
    except that an ear whose three vertices lie on one arc (``varc``, see :func:`_side_tri`)
    comes after every other valid ear, and valid ears next to such an ear come before all others:
    clipping there gives the side ear's tip a new neighbour. Three vertices on one side
    of the target face (``mask``) never form an ear: they are collinear by construction, whatever
    rounding says. If rounding leaves no valid ear, the most convex candidate is clipped, so that a
    polygon of ``m`` vertices always gives ``m - 2`` triangles. Diagonals get ids
    ``dbase, dbase + 1, ...``.

    Returns the number of triangles written so far, the next free diagonal id and the number of
    triangles with their three vertices on one arc (side ears clipped for want of another ear).
    """
    for k in range(m):
        nxt[k] = (k + 1) % m
        prv[k] = (k - 1 + m) % m
        leid[k] = poly_e[k]
    rem = m
    start = 0
    forced = 0
    while rem > 3:
        best = -1
        best_level = 0
        best_q = -np.inf
        k = start
        for _ in range(rem):
            a = prv[k]
            c = nxt[k]
            va, vb, vc = poly_v[a], poly_v[k], poly_v[c]
            if va != vc and (mask[va] & mask[vb] & mask[vc]) == 0:
                cr = _orient(x, y, va, vb, vc)
                l2 = (
                    (x[vb] - x[va]) ** 2
                    + (y[vb] - y[va]) ** 2
                    + (x[vc] - x[vb]) ** 2
                    + (y[vc] - y[vb]) ** 2
                    + (x[va] - x[vc]) ** 2
                    + (y[va] - y[vc]) ** 2
                )
                q = cr / l2
                # level 2: a well-shaped ear clear of every other vertex by a margin; level 1: a
                # convex ear with no other vertex in it; level 0: the most convex candidate.
                level = 0
                if cr > 0.0:
                    tol = EAR_TOL * l2 if q > EAR_TOL else 0.0
                    level = 2 if q > EAR_TOL else 1
                    j = nxt[c]
                    while j != a and level > 0:
                        vj = poly_v[j]
                        if vj != va and vj != vb and vj != vc:
                            o1 = _orient(x, y, va, vb, vj)
                            o2 = _orient(x, y, vb, vc, vj)
                            o3 = _orient(x, y, vc, va, vj)
                            if o1 >= 0.0 and o2 >= 0.0 and o3 >= 0.0:
                                level = 0
                            elif level == 2 and o1 >= -tol and o2 >= -tol and o3 >= -tol:
                                level = 1
                        j = nxt[j]
                # Valid side ears rank 1-2, other valid ears 3-4, and 5-6 when the ear at a
                # neighbour is a side ear: clipping here changes that ear (greedy clipping of, say,
                # the corner ear of the quad crossing - node - crossing - corner would leave the
                # side triangle last). Invalid candidates stay 0.
                # (a tip off the arcs, varc == -1, makes no side ear: the tests are skipped)
                if level > 0 and (
                    varc[vb] == -1
                    or not _side_ear(k, poly_v, prv, nxt, varc, gid, nbase_node, arc_ends)
                ):
                    level += 2
                    if (varc[va] != -1 or varc[vc] != -1) and (
                        _side_ear(a, poly_v, prv, nxt, varc, gid, nbase_node, arc_ends)
                        or _side_ear(c, poly_v, prv, nxt, varc, gid, nbase_node, arc_ends)
                    ):
                        level += 2
                if level > best_level or (level == best_level and q > best_q):
                    best_level = level
                    best_q = q
                    best = k
            k = nxt[k]
        if best < 0:
            best = start
        if _side_ear(best, poly_v, prv, nxt, varc, gid, nbase_node, arc_ends):
            forced += 1
        a = prv[best]
        c = nxt[best]
        if written < cap:
            _put_tri(out_tri, out_eid, obase + written, gid, poly_v, a, best, c, leid, dbase)
        written += 1
        leid[a] = dbase
        dbase += 1
        nxt[a] = c
        prv[c] = a
        rem -= 1
        start = a
    a = prv[start]
    c = nxt[start]
    if _side_tri(poly_v[a], poly_v[start], poly_v[c], varc, gid, nbase_node, arc_ends):
        forced += 1
    if written < cap:
        _put_tri(out_tri, out_eid, obase + written, gid, poly_v, a, start, c, leid, leid[c])
    written += 1
    return written, dbase, forced


@njit(cache=True)
def tessellate(
    F, FE, E, V2, edge_ptr, cross_sorted, t, cross_vid, node_bary, nbase_node, nv_total,
    vertex_arc, cross_arc, node_arc, arc_ends, tfaces, pptr, pu, pw, pid, tri_start, tri_cap,
    int_ptr, max_v, max_e, out_tri, out_eid, piece_eid, fstatus, fpair, fside,
):  # fmt: skip
    """Split every touched target face along its path pieces and triangulate the polygons.

    Parameters
    ----------
    F, FE, E, V2 : target mesh arrays (see :mod:`layoutopt.surface.mesh`).
    edge_ptr : (ne + 1,) CSR of the (not snapped) crossings per target edge; ``cross_sorted``
        (K',) their flat crossing ids by edge, ascending ``t`` within an edge.
    t, cross_vid : (K,) crossing parameters and overlay vertex ids, by flat crossing id.
    node_bary : (N, 3) node barycentrics in their faces.
    nbase_node : overlay id of node 0; ``nv_total`` overlay vertices.
    vertex_arc, cross_arc, node_arc : (n,), (K,), (N,) the arc each target vertex (snapped
        passages), crossing and node lies on: ``-1`` none, ``-2`` a layout corner, which lies on
        the arcs ``a`` with ``arc_ends[a, 0]`` or ``arc_ends[a, 1]`` (first and last node) equal
        to it.
    tfaces : (T,) touched target faces; pieces ``pptr[i]:pptr[i+1]`` lie in ``tfaces[i]``, from
        overlay vertex ``pu`` to ``pw`` (a node, a crossing on a side or a corner), global piece id
        ``pid``.
    tri_start, tri_cap : (T,) first output row and number of rows of each touched face;
        ``int_ptr`` (T + 1,) its inner edge ids.
    max_v, max_e : scratch sizes (local vertices, local edges).
    out_tri, out_eid : outputs, overlay faces and their edge ids (rows left unwritten stay -1).
    piece_eid : (P,) output, overlay edge id of each piece.
    fstatus, fpair : (T,), (T, 2) outputs, see the module docstring.
    fside : (T,) output, triangles with their three vertices on one arc (see :func:`_ear_clip`).
    """
    # Scratch of one target face's arrangement: local vertices (position, overlay id, mask of
    # the face sides they lie on, arc), local edges ``ea -> eb`` with overlay edge ids, and the
    # half-edge structure; reused from face to face.
    g2l = np.full(nv_total, -1, np.int64)
    lx = np.empty(max_v)
    ly = np.empty(max_v)
    lgid = np.empty(max_v, np.int64)
    lmask = np.empty(max_v, np.int64)
    lvarc = np.empty(max_v, np.int64)
    parent = np.empty(max_v, np.int64)
    vptr = np.empty(max_v + 1, np.int64)
    vcur = np.empty(max_v, np.int64)
    ea = np.empty(max_e, np.int64)
    eb = np.empty(max_e, np.int64)
    eeid = np.empty(max_e, np.int64)
    hang = np.empty(2 * max_e)
    vlist = np.empty(2 * max_e, np.int64)
    hpos = np.empty(2 * max_e, np.int64)
    hnext = np.empty(2 * max_e, np.int64)
    hvis = np.empty(2 * max_e, np.bool_)
    poly_v = np.empty(2 * max_e, np.int64)
    poly_e = np.empty(2 * max_e, np.int64)
    nxt = np.empty(2 * max_e, np.int64)
    prv = np.empty(2 * max_e, np.int64)
    leid = np.empty(2 * max_e, np.int64)

    for fi in range(tfaces.shape[0]):
        f = tfaces[fi]
        nb = _boundary_cycle(
            f, F, FE, E, V2, edge_ptr, cross_sorted, t, cross_vid, vertex_arc, cross_arc,
            g2l, lx, ly, lgid, lmask, lvarc, ea, eb, eeid,
        )  # fmt: skip
        nvl, nel, dcur = _add_pieces(
            fi, f, nb, V2, node_bary, nbase_node, node_arc, pptr, pu, pw, pid, int_ptr,
            g2l, lx, ly, lgid, lmask, lvarc, ea, eb, eeid, piece_eid, fstatus,
        )  # fmt: skip
        _check_crossings(fi, nb, nel, lx, ly, ea, eb, pptr, pid, fstatus, fpair)
        nel, dcur = _bridge_holes(fi, nvl, nel, dcur, lx, ly, ea, eb, eeid, parent, fstatus)
        nh = 2 * nel
        _sort_half_edges(nb, nvl, nel, lx, ly, ea, eb, vptr, vcur, hang, vlist, hpos, hnext)
        # ---- walk the inner faces of the arrangement and triangulate them
        for h in range(nh):
            hvis[h] = False
        for q in range(nb):
            hvis[2 * q + 1] = True  # outside of the target face
        cap = tri_cap[fi]
        written = 0
        for h0 in range(nh):
            if hvis[h0]:
                continue
            m = 0
            h = h0
            while not hvis[h]:
                hvis[h] = True
                q = h >> 1
                poly_v[m] = ea[q] if (h & 1) == 0 else eb[q]
                poly_e[m] = eeid[q]
                m += 1
                h = hnext[h]
            if m < 3 or h != h0:
                if fstatus[fi] == STATUS_OK:
                    fstatus[fi] = STATUS_DEGENERATE
                if m < 3:
                    continue
            written, dcur, forced = _ear_clip(
                m, poly_v, poly_e, lx, ly, lmask, lvarc, lgid, nbase_node, arc_ends, nxt, prv,
                leid, tri_start[fi], cap, written, dcur, out_tri, out_eid,
            )  # fmt: skip
            fside[fi] += forced
        if (written != cap or dcur != int_ptr[fi + 1]) and fstatus[fi] == STATUS_OK:
            fstatus[fi] = STATUS_COUNT
        for v in range(nvl):
            g2l[lgid[v]] = -1
        for j in range(pptr[fi], pptr[fi + 1]):
            # endpoints of bad input that never became local vertices
            g2l[pu[j]] = -1
            g2l[pw[j]] = -1


@njit(cache=True)
def copy_faces(F, FE, edge_ptr, faces, rows, out_tri, out_eid):
    """Write the target faces ``faces`` (untouched: no piece inside, no crossing on a side) as
    they are into the rows ``rows`` of ``out_tri``, with their sides' overlay edge ids
    (``edge_ptr[e] + e``: an edge without crossings is one piece) into ``out_eid``."""
    for i in range(len(faces)):
        f, r = faces[i], rows[i]
        for k in range(3):
            e = FE[f, k]
            out_tri[r, k] = F[f, k]
            out_eid[r, k] = edge_ptr[e] + e


@njit(cache=True, inline="always")
def _boundary_cycle(
    f, F, FE, E, V2, edge_ptr, cross_sorted, t, cross_vid, vertex_arc, cross_arc,
    g2l, lx, ly, lgid, lmask, lvarc, ea, eb, eeid,
):  # fmt: skip
    """Local vertices and edges of the boundary cycle of target face ``f``: corner ``i``, then
    the crossings of local edge ``i`` in its direction. Returns their count ``nb``."""
    nvl = 0
    for i in range(3):
        i1 = (i + 1) % 3
        a = F[f, i]
        lgid[nvl] = a
        lx[nvl] = V2[f, i, 0]
        ly[nvl] = V2[f, i, 1]
        lmask[nvl] = (1 << i) | (1 << ((i + 2) % 3))
        lvarc[nvl] = vertex_arc[a]
        g2l[a] = nvl
        corner = nvl
        nvl += 1
        e = FE[f, i]
        fwd = E[e, 0] == a
        s0 = edge_ptr[e]
        nc = edge_ptr[e + 1] - s0
        dx = V2[f, i1, 0] - V2[f, i, 0]
        dy = V2[f, i1, 1] - V2[f, i, 1]
        for r in range(nc):
            if fwd:
                k = cross_sorted[s0 + r]
                s = t[k]
            else:
                k = cross_sorted[s0 + nc - 1 - r]
                s = 1.0 - t[k]
            g = cross_vid[k]
            lgid[nvl] = g
            lx[nvl] = V2[f, i, 0] + s * dx
            ly[nvl] = V2[f, i, 1] + s * dy
            lmask[nvl] = 1 << i
            lvarc[nvl] = cross_arc[k]
            g2l[g] = nvl
            nvl += 1
        for r in range(nc + 1):
            eeid[corner + r] = s0 + e + (r if fwd else nc - r)
    nb = nvl
    for j in range(nb):
        ea[j] = j
        eb[j] = (j + 1) % nb
    return nb


@njit(cache=True, inline="always")
def _add_pieces(
    fi, f, nb, V2, node_bary, nbase_node, node_arc, pptr, pu, pw, pid, int_ptr,
    g2l, lx, ly, lgid, lmask, lvarc, ea, eb, eeid, piece_eid, fstatus,
):  # fmt: skip
    """The nodes inside touched face ``fi`` (target face ``f``) and its path pieces, after the
    ``nb`` boundary vertices and edges. Returns the local vertex and edge counts and the next
    inner edge id."""
    nvl = nb
    nel = nb
    dcur = int_ptr[fi]
    for j in range(pptr[fi], pptr[fi + 1]):
        for g in (pu[j], pw[j]):
            if g2l[g] < 0 and g < nbase_node:
                # a corner or crossing that is not on this face's boundary: bad input
                if fstatus[fi] == STATUS_OK:
                    fstatus[fi] = STATUS_DEGENERATE
                g2l[g] = 0
            elif g2l[g] < 0:
                nd = g - nbase_node
                lgid[nvl] = g
                lx[nvl] = (
                    node_bary[nd, 0] * V2[f, 0, 0]
                    + node_bary[nd, 1] * V2[f, 1, 0]
                    + node_bary[nd, 2] * V2[f, 2, 0]
                )
                ly[nvl] = (
                    node_bary[nd, 0] * V2[f, 0, 1]
                    + node_bary[nd, 1] * V2[f, 1, 1]
                    + node_bary[nd, 2] * V2[f, 2, 1]
                )
                lmask[nvl] = 0
                lvarc[nvl] = node_arc[nd]
                g2l[g] = nvl
                nvl += 1
        ea[nel] = g2l[pu[j]]
        eb[nel] = g2l[pw[j]]
        eeid[nel] = dcur
        piece_eid[pid[j]] = dcur
        dcur += 1
        nel += 1
    return nvl, nel, dcur


@njit(cache=True, inline="always")
def _check_crossings(fi, nb, nel, lx, ly, ea, eb, pptr, pid, fstatus, fpair):
    """Arcs crossing: mark the first two pieces of touched face ``fi`` that meet."""
    p0 = nb
    for q1 in range(p0, nel):
        for q2 in range(q1 + 1, nel):
            if fstatus[fi] == STATUS_OK and _intersect(lx, ly, ea[q1], eb[q1], ea[q2], eb[q2]):
                fstatus[fi] = STATUS_CROSSING
                fpair[fi, 0] = pid[pptr[fi] + q1 - p0]
                fpair[fi, 1] = pid[pptr[fi] + q2 - p0]


@njit(cache=True, inline="always")
def _bridge_holes(fi, nvl, nel, dcur, lx, ly, ea, eb, eeid, parent, fstatus):
    """Bridge the components that do not touch the boundary (layout parts inside the face) to
    the rest, each by the shortest visible edge. Returns the new edge count and inner edge id."""
    for v in range(nvl):
        parent[v] = v
    for q in range(nel):
        union(parent, ea[q], eb[q])
    while True:
        r0 = find(parent, 0)
        hole = -1
        for v in range(nvl):
            if find(parent, v) != r0:
                hole = v
                break
        if hole < 0:
            break
        rh = find(parent, hole)
        best = np.inf
        bp, bq = -1, -1
        fp, fq = -1, -1
        for p in range(nvl):
            if find(parent, p) != rh:
                continue
            for q in range(nvl):
                if find(parent, q) == rh:
                    continue
                d2 = (lx[p] - lx[q]) ** 2 + (ly[p] - ly[q]) ** 2
                if d2 >= best:
                    continue
                if fp < 0:
                    fp, fq = p, q
                visible = True
                for qq in range(nel):
                    if ea[qq] == p or eb[qq] == p or ea[qq] == q or eb[qq] == q:
                        continue
                    if _intersect(lx, ly, p, q, ea[qq], eb[qq]):
                        visible = False
                        break
                if visible:
                    best = d2
                    bp, bq = p, q
        if bp < 0:
            bp, bq = fp, fq
            if fstatus[fi] == STATUS_OK:
                fstatus[fi] = STATUS_DEGENERATE
        ea[nel] = bp
        eb[nel] = bq
        eeid[nel] = dcur
        dcur += 1
        nel += 1
        union(parent, bp, bq)
    return nel, dcur


@njit(cache=True, inline="always")
def _sort_half_edges(nb, nvl, nel, lx, ly, ea, eb, vptr, vcur, hang, vlist, hpos, hnext):
    """Half-edges sorted counter-clockwise around each local vertex, and ``hnext``, the next
    half-edge of the face on the left of each."""
    nh = 2 * nel
    for v in range(nvl + 1):
        vptr[v] = 0
    for q in range(nel):
        vptr[ea[q] + 1] += 1
        vptr[eb[q] + 1] += 1
    for v in range(nvl):
        vptr[v + 1] += vptr[v]
        vcur[v] = vptr[v]
    for h in range(nh):
        q = h >> 1
        o, d = (ea[q], eb[q]) if (h & 1) == 0 else (eb[q], ea[q])
        if o < nb:
            # At a boundary vertex the order is forced: the outgoing counter-clockwise
            # side first, then the inner edges by angle from it, the clockwise side last.
            if q < nb:
                hang[h] = -1.0 if (h & 1) == 0 else 10.0
            else:
                o1 = (o + 1) % nb
                ux, uy = lx[o1] - lx[o], ly[o1] - ly[o]
                wx, wy = lx[d] - lx[o], ly[d] - ly[o]
                ang = np.arctan2(ux * wy - uy * wx, ux * wx + uy * wy)
                hang[h] = min(max(ang, 0.0), np.pi)
        else:
            hang[h] = np.arctan2(ly[d] - ly[o], lx[d] - lx[o])
        vlist[vcur[o]] = h
        vcur[o] += 1
    for v in range(nvl):
        for i in range(vptr[v] + 1, vptr[v + 1]):
            h = vlist[i]
            j = i - 1
            while j >= vptr[v] and hang[vlist[j]] > hang[h]:
                vlist[j + 1] = vlist[j]
                j -= 1
            vlist[j + 1] = h
        for i in range(vptr[v], vptr[v + 1]):
            hpos[vlist[i]] = i - vptr[v]
    for h in range(nh):
        q = h >> 1
        d = eb[q] if (h & 1) == 0 else ea[q]
        tw = h ^ 1
        deg = vptr[d + 1] - vptr[d]
        hnext[h] = vlist[vptr[d] + (hpos[tw] - 1 + deg) % deg]


@njit(cache=True)
def extract_patches(tri, teid, n_edges, is_arc, nv):
    """Flood-fill overlay faces across non-arc edges and measure each region's topology.

    Parameters
    ----------
    tri : (nf, 3) overlay faces; ``teid`` (nf, 3) overlay edge id of each local edge.
    n_edges : number of overlay edge ids; ``is_arc`` (n_edges,) bool; ``nv`` overlay vertices.

    Returns
    -------
    comp : (nf,) region of each face, numbered by first face.
    ncomp : number of regions.
    nface, ncut, ninner, nloops : (ncomp,) per region: faces, cut half-edges (arc or surface
        boundary), vertices with no cut edge, boundary loops. The region cut open along its arcs
        has Euler characteristic ``ninner + ncut / 2 - nface / 2``.
    EFo : (n_edges, 2) face on each side of an edge (side 1 holds the face in which the edge runs
        from the larger to the smaller vertex id), ``-1`` when absent.
    bad_edge : an edge used twice on one side (non-manifold overlay), or ``-1``.
    """
    nf = tri.shape[0]
    EFo = np.full((n_edges, 2), -1, np.int64)
    ELo = np.full((n_edges, 2), -1, np.int64)
    bad_edge = -1
    for f in range(nf):
        for i in range(3):
            u, w = tri[f, i], tri[f, (i + 1) % 3]
            s = 1 if u > w else 0
            e = teid[f, i]
            if EFo[e, s] >= 0:
                if bad_edge < 0:
                    bad_edge = e
            else:
                EFo[e, s] = f
                ELo[e, s] = i
    cut = np.empty(n_edges, np.bool_)
    for e in range(n_edges):
        cut[e] = is_arc[e] or EFo[e, 0] < 0 or EFo[e, 1] < 0
    parent = np.arange(nf)
    for e in range(n_edges):
        if not cut[e]:
            union(parent, EFo[e, 0], EFo[e, 1])
    comp = np.empty(nf, np.int64)
    root_id = np.full(nf, -1, np.int64)
    ncomp = 0
    for f in range(nf):
        r = find(parent, f)
        if root_id[r] < 0:
            root_id[r] = ncomp
            ncomp += 1
        comp[f] = root_id[r]
    nface = np.zeros(ncomp, np.int64)
    ncut = np.zeros(ncomp, np.int64)
    ninner = np.zeros(ncomp, np.int64)
    nloops = np.zeros(ncomp, np.int64)
    vcut = np.zeros(nv, np.bool_)
    vface = np.full(nv, -1, np.int64)
    for f in range(nf):
        nface[comp[f]] += 1
        for i in range(3):
            vface[tri[f, i]] = f
            if cut[teid[f, i]]:
                ncut[comp[f]] += 1
                vcut[tri[f, i]] = True
                vcut[tri[f, (i + 1) % 3]] = True
    for v in range(nv):
        if vface[v] >= 0 and not vcut[v]:
            ninner[comp[vface[v]]] += 1
    if bad_edge >= 0:
        return comp, ncomp, nface, ncut, ninner, nloops, EFo, bad_edge
    # Next cut half-edge along a region's boundary: rotate around the head vertex through the
    # region's faces until a cut edge is met.
    bnext = np.full(3 * nf, -1, np.int64)
    for f in range(nf):
        for i in range(3):
            if not cut[teid[f, i]]:
                continue
            g = 3 * f + (i + 1) % 3
            steps = 0
            while not cut[teid[g // 3, g % 3]] and steps <= nf:
                gf, gi = g // 3, g % 3
                e = teid[gf, gi]
                s = 1 if tri[gf, gi] > tri[gf, (gi + 1) % 3] else 0
                g = 3 * EFo[e, 1 - s] + (ELo[e, 1 - s] + 1) % 3
                steps += 1
            bnext[3 * f + i] = g
    seen = np.zeros(3 * nf, np.bool_)
    for h in range(3 * nf):
        if bnext[h] < 0 or seen[h]:
            continue
        nloops[comp[h // 3]] += 1
        g = h
        while not seen[g]:
            seen[g] = True
            g = bnext[g]
    return comp, ncomp, nface, ncut, ninner, nloops, EFo, bad_edge


@njit(cache=True)
def face_stats(V, tri, tgt, target_area, target_normal, tiny_ratio):
    """Tiny and flipped overlay faces.

    Returns the number of faces with less than ``tiny_ratio`` of their target face's area, the
    number whose normal does not point like the target face's (``<= 0``), and the smallest area
    ratio.
    """
    tiny = 0
    flipped = 0
    min_ratio = np.inf
    for f in range(tri.shape[0]):
        a, b, c = tri[f, 0], tri[f, 1], tri[f, 2]
        ux, uy, uz = V[b, 0] - V[a, 0], V[b, 1] - V[a, 1], V[b, 2] - V[a, 2]
        wx, wy, wz = V[c, 0] - V[a, 0], V[c, 1] - V[a, 1], V[c, 2] - V[a, 2]
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        g = tgt[f]
        ratio = 0.5 * np.sqrt(nx * nx + ny * ny + nz * nz) / target_area[g]
        if ratio < tiny_ratio:
            tiny += 1
        if nx * target_normal[g, 0] + ny * target_normal[g, 1] + nz * target_normal[g, 2] <= 0.0:
            flipped += 1
        min_ratio = min(min_ratio, ratio)
    return tiny, flipped, min_ratio
