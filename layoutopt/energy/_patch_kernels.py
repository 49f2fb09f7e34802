"""Numba kernels of :class:`layoutopt.energy.patch_system.PatchSystem`: vertex copies, patch topology,
sides and the Laplacian's sparsity, in linear time.

Every kernel reproduces an ordering that :mod:`layoutopt.energy.patch_system` documents (copies patch
by patch and by vertex inside a patch, half-edges by index, entries of the pattern by row and
column), using counting sorts and short per-vertex lists instead of global sorts. Invalid input is
reported by a status code and the ids the caller's error message names; the caller raises.

Half-edge ``h = 3 f + k`` runs from corner ``k`` of face ``f`` to corner ``k + 1``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from layoutopt._kernels.union_find import find, union

#: Status codes of :func:`topology`.
TOPOLOGY_OK = 0
TOPOLOGY_ORIENTATION = 1
TOPOLOGY_SPLIT = 2
TOPOLOGY_PINCH = 3
TOPOLOGY_DISK = 4


@njit(cache=True)
def _csr(keys, n):
    """Offsets (n + 1,) and members (len(keys),) of ``i`` grouped by ``keys[i]``, ascending ``i``."""
    ptr = np.zeros(n + 1, np.int64)
    for i in range(len(keys)):
        ptr[keys[i] + 1] += 1
    for v in range(n):
        ptr[v + 1] += ptr[v]
    members = np.empty(len(keys), np.int64)
    fill = ptr[:-1].copy()
    for i in range(len(keys)):
        members[fill[keys[i]]] = i
        fill[keys[i]] += 1
    return ptr, members


@njit(cache=True)
def copies(Fo, label, nv, P):
    """One copy per (patch, vertex), numbered by patch, then by vertex.

    Returns
    -------
    copy_vertex, copy_patch : (nc,) int64
    face_copies : (nf, 3) int64
    """
    nf = Fo.shape[0]
    ptr, corner = _csr(Fo.ravel(), nv)
    seen = np.full(P, -1, np.int64)
    start = np.zeros(P + 1, np.int64)
    for v in range(nv):
        for t in range(ptr[v], ptr[v + 1]):
            p = label[corner[t] // 3]
            if seen[p] != v:
                seen[p] = v
                start[p + 1] += 1
    for p in range(P):
        start[p + 1] += start[p]
    nc = start[P]
    copy_vertex = np.empty(nc, np.int64)
    copy_patch = np.empty(nc, np.int64)
    face_copies = np.empty((nf, 3), np.int64)
    nxt = start[:-1].copy()
    seen[:] = -1
    current = np.empty(P, np.int64)
    for v in range(nv):
        for t in range(ptr[v], ptr[v + 1]):
            c = corner[t]
            p = label[c // 3]
            if seen[p] != v:
                seen[p] = v
                current[p] = nxt[p]
                nxt[p] += 1
                copy_vertex[current[p]] = v
                copy_patch[current[p]] = p
            face_copies[c // 3, c % 3] = current[p]
    return copy_vertex, copy_patch, face_copies


@njit(cache=True)
def topology(face_copies, label, copy_patch, P):
    """Twins, connectivity and disk test of every patch; the boundary half-edges in index order.

    Returns
    -------
    status : int
        :data:`TOPOLOGY_OK` or the first failed check, in this order: orientation (a half-edge
        used twice), split patch, pinched boundary, not a disk.
    info : (3,) int64
        What the message names: the half-edge used twice (its smallest index, among the smallest
        such pair of copies); the first split patch and the number of split patches; the first
        pinched copy and the number of patches with one; the first patch that is no disk, its
        Euler characteristic and its boundary loop count (and in ``extra`` the number of such
        patches).
    extra : int
    bfrom, bto, succ : (nb,) int64
        Boundary half-edges (no twin in their patch) by index: start copy, end copy, and the
        boundary half-edge that follows each along its loop.
    """
    nf = face_copies.shape[0]
    nc = len(copy_patch)
    nh = 3 * nf
    hfrom = face_copies.ravel()
    hto = np.empty(nh, np.int64)
    for f in range(nf):
        for k in range(3):
            hto[3 * f + k] = face_copies[f, (k + 1) % 3]
    ptr, out = _csr(hfrom, nc)
    # The end of each half-edge in from-copy order: the searches below read it contiguously.
    out_to = np.empty(nh, np.int64)
    for a in range(nh):
        out_to[a] = hto[out[a]]
    info = np.zeros(3, np.int64)
    empty = np.zeros(0, np.int64)
    # A (from, to) pair used twice: inconsistent orientation or a non-manifold edge.
    dup = -1
    for u in range(nc):
        for a in range(ptr[u], ptr[u + 1]):
            for b in range(a + 1, ptr[u + 1]):
                if out_to[a] == out_to[b]:
                    h = min(out[a], out[b])
                    if dup < 0 or hto[h] < hto[dup] or (hto[h] == hto[dup] and h < dup):
                        dup = h
        if dup >= 0:
            info[0] = dup
            return TOPOLOGY_ORIENTATION, info, 0, empty, empty, empty
    twin = np.full(nh, -1, np.int64)
    for h in range(nh):
        v = hto[h]
        for a in range(ptr[v], ptr[v + 1]):
            if out_to[a] == hfrom[h]:
                twin[h] = out[a]
                break
    parent = np.arange(nf)
    for h in range(nh):
        if twin[h] >= 0:
            union(parent, h // 3, twin[h] // 3)
    pieces = np.zeros(P, np.int64)
    for f in range(nf):
        if find(parent, f) == f:
            pieces[label[f]] += 1
    nbad = 0
    for p in range(P):
        if pieces[p] > 1:
            if nbad == 0:
                info[0], info[1] = p, pieces[p]
            nbad += 1
    if nbad:
        return TOPOLOGY_SPLIT, info, nbad, empty, empty, empty
    nb = 0
    for h in range(nh):
        if twin[h] < 0:
            nb += 1
    bfrom = np.empty(nb, np.int64)
    bto = np.empty(nb, np.int64)
    bface = np.empty(nb, np.int64)
    out_deg = np.zeros(nc, np.int64)
    in_deg = np.zeros(nc, np.int64)
    i = 0
    for h in range(nh):
        if twin[h] < 0:
            bfrom[i], bto[i], bface[i] = hfrom[h], hto[h], h // 3
            out_deg[hfrom[h]] += 1
            in_deg[hto[h]] += 1
            i += 1
    first = -1
    pinched = np.zeros(P, np.bool_)
    for c in range(nc):
        if out_deg[c] > 1 or in_deg[c] > 1:
            if first < 0:
                first = c
            pinched[copy_patch[c]] = True
    if first >= 0:
        info[0] = first
        return TOPOLOGY_PINCH, info, int(pinched.sum()), empty, empty, empty
    start_of = np.full(nc, -1, np.int64)
    for i in range(nb):
        start_of[bfrom[i]] = i
    succ = np.empty(nb, np.int64)
    for i in range(nb):
        succ[i] = start_of[bto[i]]
    loops = np.zeros(P, np.int64)
    visited = np.zeros(nb, np.bool_)
    for i in range(nb):
        if not visited[i]:
            loops[label[bface[i]]] += 1
            j = i
            while j >= 0 and not visited[j]:
                visited[j] = True
                j = succ[j]
    chi = np.zeros(P, np.int64)
    for c in range(nc):
        chi[copy_patch[c]] += 1
    faces = np.zeros(P, np.int64)
    for f in range(nf):
        faces[label[f]] += 1
    bnd = np.zeros(P, np.int64)
    for i in range(nb):
        bnd[label[bface[i]]] += 1
    nbad = 0
    for p in range(P):
        chi[p] += faces[p] - (3 * faces[p] + bnd[p]) // 2
        if loops[p] != 1 or chi[p] != 1:
            if nbad == 0:
                info[0], info[1], info[2] = p, chi[p], loops[p]
            nbad += 1
    if nbad:
        return TOPOLOGY_DISK, info, nbad, empty, empty, empty
    return TOPOLOGY_OK, info, 0, bfrom, bto, succ


@njit(cache=True)
def sides(bfrom, succ, is_corner_copy, copy_patch, P):
    """Split each boundary loop at its corners into sides, ordered along the loop.

    Returns
    -------
    ncorner : (P,) int64
        Corners on each patch's boundary; the rest is only meaningful when all are at least 3.
    side_ptr : (P + 1,) int64
        Patch ``p`` has the sides ``side_ptr[p] .. side_ptr[p + 1] - 1`` (``4 p + k`` when every
        patch has 4 corners).
    order : (nb,) int64
        Boundary half-edges by side, then along the side.
    side, rank : (nb,) int64
        Global side ``side_ptr[p] + k`` and position along the side of every boundary half-edge
        (input order).
    corners : (P, kmax) int64
        Corner copy starting each side, ``-1`` past a patch's corner count; side 0 starts at the
        patch's smallest corner copy.
    """
    nb = len(bfrom)
    ncorner = np.zeros(P, np.int64)
    first = np.full(P, -1, np.int64)
    for i in range(nb):
        if is_corner_copy[bfrom[i]]:
            p = copy_patch[bfrom[i]]
            ncorner[p] += 1
            if first[p] < 0 or bfrom[i] < bfrom[first[p]]:
                first[p] = i
    side_ptr = np.zeros(P + 1, np.int64)
    for p in range(P):
        side_ptr[p + 1] = side_ptr[p] + ncorner[p]
    side = np.zeros(nb, np.int64)
    rank = np.zeros(nb, np.int64)
    order = np.zeros(nb, np.int64)
    kmax = 0
    for p in range(P):
        kmax = max(kmax, ncorner[p])
    corners = np.full((P, kmax), -1, np.int64)
    for p in range(P):
        if ncorner[p] < 3:
            return ncorner, side_ptr, order, side, rank, corners
    length = np.zeros(side_ptr[P], np.int64)
    for p in range(P):
        i = first[p]
        for k in range(ncorner[p]):
            corners[p, k] = bfrom[i]
            s = side_ptr[p] + k
            r = 0
            while True:
                side[i], rank[i] = s, r
                r += 1
                i = succ[i]
                if is_corner_copy[bfrom[i]]:
                    break
            length[s] = r
    offset = np.zeros(side_ptr[P] + 1, np.int64)
    for s in range(side_ptr[P]):
        offset[s + 1] = offset[s] + length[s]
    for i in range(nb):
        order[offset[side[i]] + rank[i]] = i
    return ncorner, side_ptr, order, side, rank, corners


@njit(cache=True)
def side_faces(face_copies, bfrom, bto, side, nc):
    """Ids of the faces whose three copies lie on one side of their patch, ascending.

    A boundary copy lies on the side of its outgoing boundary half-edge and on that of its
    incoming one (two different sides only at corners); interior copies lie on none.
    """
    s_out = np.full(nc, -1, np.int64)
    s_in = np.full(nc, -1, np.int64)
    for i in range(len(bfrom)):
        s_out[bfrom[i]] = side[i]
        s_in[bto[i]] = side[i]
    nf = face_copies.shape[0]
    bad = np.zeros(nf, np.bool_)
    count = 0
    for f in range(nf):
        a, b, c = face_copies[f, 0], face_copies[f, 1], face_copies[f, 2]
        if s_out[a] < 0 or s_out[b] < 0 or s_out[c] < 0:
            continue
        for s in (s_out[a], s_in[a]):
            if (s == s_out[b] or s == s_in[b]) and (s == s_out[c] or s == s_in[c]):
                bad[f] = True
        count += bad[f]
    out = np.empty(count, np.int64)
    k = 0
    for f in range(nf):
        if bad[f]:
            out[k] = f
            k += 1
    return out


@njit(cache=True)
def laplacian(face_copies, slot, n_int):
    """Sparsity of the interior cotangent Laplacian and of its boundary right-hand side.

    Corner ``k`` of face ``f`` (weight ``m = 3 f + k``) couples the two ends ``i, j`` of the
    opposite edge. Contributions are listed as: off-diagonal ``(i, j)`` then ``(j, i)`` for the
    pairs of interior ends, then the diagonal ``(i, i)`` for interior ``i`` and ``(j, j)`` for
    interior ``j``, each in order of ``m``.

    Returns
    -------
    entry, weight, sign : (k,) int64, int64, float64
        Per contribution: its entry in the pattern, its weight index ``m`` and sign.
    rows, cols : (nnz,) int64
        Pattern entries by row, then column.
    csc : (nnz,) int64
        The entries by column, then row (the pattern is symmetric: the transposes).
    rhs_row, rhs_weight, rhs_bnd : (q,) int64
        ``-L_IB u_B``: interior end (slot), weight index and boundary end (boundary slot minus
        ``n_int``) of every edge with exactly one interior end, first those whose ``i`` is
        interior, then those whose ``j`` is.
    """
    nf = face_copies.shape[0]
    nm = 3 * nf
    si = np.empty(nm, np.int64)
    sj = np.empty(nm, np.int64)
    for f in range(nf):
        for k in range(3):
            si[3 * f + k] = slot[face_copies[f, (k + 1) % 3]]
            sj[3 * f + k] = slot[face_copies[f, (k + 2) % 3]]
    n_both = n_i = n_j = n_ib = n_jb = 0
    for m in range(nm):
        ii, jj = si[m] < n_int, sj[m] < n_int
        n_both += ii and jj
        n_i += ii
        n_j += jj
        n_ib += ii and not jj
        n_jb += jj and not ii
    k = 2 * n_both + n_i + n_j
    crow = np.empty(k, np.int64)
    ccol = np.empty(k, np.int64)
    weight = np.empty(k, np.int64)
    sign = np.empty(k)
    # One pass with a cursor per part (each part lists its contributions in order of m).
    t0, t1, t2, t3 = 0, n_both, 2 * n_both, 2 * n_both + n_i
    for m in range(nm):
        a, b = si[m], sj[m]
        if a < n_int:
            if b < n_int:
                crow[t0], ccol[t0], sign[t0], weight[t0] = a, b, -1.0, m
                crow[t1], ccol[t1], sign[t1], weight[t1] = b, a, -1.0, m
                t0 += 1
                t1 += 1
            crow[t2], ccol[t2], sign[t2], weight[t2] = a, a, 1.0, m
            t2 += 1
        if b < n_int:
            crow[t3], ccol[t3], sign[t3], weight[t3] = b, b, 1.0, m
            t3 += 1
    # Entries: contributions grouped by row, columns sorted and deduplicated inside a row.
    ptr, members = _csr(crow, n_int)
    entry = np.empty(k, np.int64)
    rows = np.empty(k, np.int64)
    cols = np.empty(k, np.int64)
    row_start = np.zeros(n_int + 1, np.int64)
    # Per row: its distinct columns (a row's two dozen contributions have about seven), sorted,
    # then each contribution's entry by its column's place among them.
    seen = np.full(n_int, -1, np.int64)
    place = np.empty(n_int, np.int64)
    distinct = np.empty(n_int, np.int64)
    nnz = 0
    for r in range(n_int):
        m = 0
        for a in range(ptr[r], ptr[r + 1]):
            c = ccol[members[a]]
            if seen[c] != r:
                seen[c] = r
                b = m - 1  # insertion sort of the distinct columns
                while b >= 0 and distinct[b] > c:
                    distinct[b + 1] = distinct[b]
                    b -= 1
                distinct[b + 1] = c
                m += 1
        row_start[r] = nnz
        for b in range(m):
            rows[nnz + b], cols[nnz + b] = r, distinct[b]
            place[distinct[b]] = nnz + b
        for a in range(ptr[r], ptr[r + 1]):
            entry[members[a]] = place[ccol[members[a]]]
        nnz += m
    row_start[n_int] = nnz
    rows, cols = rows[:nnz], cols[:nnz]
    csc = np.empty(nnz, np.int64)
    for e in range(nnz):
        # The transpose (cols[e], rows[e]) of entry e, found by bisection in row cols[e]; listing
        # the transposes in row order lists the entries in column order.
        lo, hi = row_start[cols[e]], row_start[cols[e] + 1]
        while lo < hi:
            mid = (lo + hi) // 2
            if cols[mid] < rows[e]:
                lo = mid + 1
            else:
                hi = mid
        csc[e] = lo
    rhs_row = np.empty(n_ib + n_jb, np.int64)
    rhs_weight = np.empty(n_ib + n_jb, np.int64)
    rhs_bnd = np.empty(n_ib + n_jb, np.int64)
    t0, t1 = 0, n_ib
    for m in range(nm):
        a, b = si[m], sj[m]
        if a < n_int and b >= n_int:
            rhs_row[t0], rhs_bnd[t0], rhs_weight[t0] = a, b - n_int, m
            t0 += 1
        elif b < n_int and a >= n_int:
            rhs_row[t1], rhs_bnd[t1], rhs_weight[t1] = b, a - n_int, m
            t1 += 1
    return entry, weight, sign, rows, cols, csc, rhs_row, rhs_weight, rhs_bnd


@njit(cache=True)
def laplacian_values(cot, entry, weight, sign, nnz):
    """Values ``(nnz,)`` of the pattern from the corner cotangents ``cot (3 nf,)``: contribution
    ``t`` adds ``sign[t] cot[weight[t]] / 2`` to entry ``entry[t]``."""
    vals = np.zeros(nnz)
    for t in range(len(entry)):
        vals[entry[t]] += sign[t] * (0.5 * cot[weight[t]])
    return vals


@njit(cache=True)
def laplacian_values_backward(entry, weight, sign, g, ncot):
    """Gradient ``(3 nf,)`` w.r.t. the cotangents from the gradient ``g`` of the values."""
    gcot = np.zeros(ncot)
    for t in range(len(entry)):
        gcot[weight[t]] += 0.5 * sign[t] * g[entry[t]]
    return gcot


@njit(cache=True)
def boundary_rhs(cot, uv_b, row, weight, bnd, n):
    """``-L_IB u_B (n, 2)``: contribution ``t`` adds ``cot[weight[t]] / 2`` times the boundary
    value ``uv_b[bnd[t]]`` to interior row ``row[t]``."""
    rhs = np.zeros((n, 2))
    for t in range(len(row)):
        w = 0.5 * cot[weight[t]]
        rhs[row[t], 0] += w * uv_b[bnd[t], 0]
        rhs[row[t], 1] += w * uv_b[bnd[t], 1]
    return rhs


@njit(cache=True)
def boundary_rhs_backward(cot, uv_b, row, weight, bnd, g):
    """Gradients w.r.t. the cotangents ``(3 nf,)`` and the boundary values ``(nb, 2)``."""
    gcot = np.zeros(len(cot))
    guv = np.zeros(uv_b.shape)
    for t in range(len(row)):
        r, b, m = row[t], bnd[t], weight[t]
        gcot[m] += 0.5 * (g[r, 0] * uv_b[b, 0] + g[r, 1] * uv_b[b, 1])
        w = 0.5 * cot[m]
        guv[b, 0] += w * g[r, 0]
        guv[b, 1] += w * g[r, 1]
    return gcot, guv
