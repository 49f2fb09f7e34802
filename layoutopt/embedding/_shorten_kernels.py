"""Numba kernels that shorten a segment inside its sleeve (paper, Appendix A): unfolding the sleeve
into the plane, the funnel algorithm, flip-out at bends, and batches over many segments.

Data layouts (packed mesh, work and output arrays) are those of
:mod:`layoutopt.embedding._geodesic_common`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from layoutopt.embedding._geodesic_common import (
    MF_CA,
    MI_FE,
    MI_FF,
    MI_FFI,
    OF_E2,
    OF_P,
    OF_Q,
    OF_T,
    OI_EDGE,
    OI_FROM_A,
    OI_TO_B,
    OI_VERTEX,
    SIDE_A,
    SIDE_B,
    SIDE_LEFT,
    SIDE_RIGHT,
    STATUS_MAX_ROUNDS,
    STATUS_NOT_ADJACENT,
    STATUS_OK,
    STATUS_WALK_FAILED,
    VD_BOUNDARY,
    VD_THETA,
    VD_VALENCE,
    WF_LX,
    WF_LY,
    WF_RX,
    WF_RY,
    WI_FLIP,
    WI_LSLOT,
    WI_LV,
    WI_PLE,
    WI_PPORT,
    WI_PSIDE,
    WI_RSLOT,
    WI_RUNE,
    WI_RUNS,
    WI_RV,
    angle2,
    corner_of,
    cross2,
    grow1,
    grow_rows,
)
from layoutopt.embedding._search_kernels import reduce_walk


# ---------------------------------------------------------------------------- unfolding
@njit(cache=True)
def unfold(faces, k1, MI, MF, WF, WI):
    """Lay the sleeve ``faces[:k1]`` flat, face 0 in its own frame (``V2``).

    Each next face is placed by the rigid motion of its own frame that maps its copy of the
    shared edge onto the already placed one, so shared corners are copied bit for bit and only
    the third corner is computed. Writes the corners of face ``i`` to ``WF[i, :6]`` and the local
    index in ``faces[i]`` of the edge shared with ``faces[i + 1]`` to ``WI[i, WI_PLE]``. Returns
    False if two consecutive faces are not adjacent.
    """
    f0 = faces[0]
    for j in range(6):
        WF[0, j] = MF[f0, j]
    for i in range(k1 - 1):
        f = faces[i]
        g = faces[i + 1]
        l = -1
        for j in range(3):
            if MI[f, MI_FF + j] == g:
                l = j
        if l < 0:
            return False
        WI[i, WI_PLE] = l
        lg = MI[f, MI_FFI + l]
        l1 = (l + 1) % 3
        # in g, corner lg is f's corner l+1 and corner lg+1 is f's corner l
        qax, qay = WF[i, 2 * l1], WF[i, 2 * l1 + 1]
        qbx, qby = WF[i, 2 * l], WF[i, 2 * l + 1]
        g1, g2 = (lg + 1) % 3, (lg + 2) % 3
        pax, pay = MF[g, 2 * lg], MF[g, 2 * lg + 1]
        d1x, d1y = MF[g, 2 * g1] - pax, MF[g, 2 * g1 + 1] - pay
        d2x, d2y = qbx - qax, qby - qay
        nn = np.sqrt((d1x * d1x + d1y * d1y) * (d2x * d2x + d2y * d2y))
        c = (d1x * d2x + d1y * d2y) / nn
        s = (d1x * d2y - d1y * d2x) / nn
        rx, ry = MF[g, 2 * g2] - pax, MF[g, 2 * g2 + 1] - pay
        WF[i + 1, 2 * lg] = qax
        WF[i + 1, 2 * lg + 1] = qay
        WF[i + 1, 2 * g1] = qbx
        WF[i + 1, 2 * g1 + 1] = qby
        WF[i + 1, 2 * g2] = qax + c * rx - s * ry
        WF[i + 1, 2 * g2 + 1] = qay + s * rx + c * ry
    return True


@njit(cache=True)
def portals(faces, k, MI, WF, WI):
    """Left/right ends of the ``k`` portals and their slot numbers (see module docstring).

    Crossing from face ``f`` over its local edge ``l`` (which runs ``F[f, l] -> F[f, l+1]``
    counter-clockwise, ``f`` on its left), the traveller has ``F[f, l+1]`` on the left.
    """
    for i in range(k):
        f = faces[i]
        l = WI[i, WI_PLE]
        l1 = (l + 1) % 3
        WF[i, WF_LX] = WF[i, 2 * l1]
        WF[i, WF_LY] = WF[i, 2 * l1 + 1]
        WI[i, WI_LV] = MI[f, l1]
        WF[i, WF_RX] = WF[i, 2 * l]
        WF[i, WF_RY] = WF[i, 2 * l + 1]
        WI[i, WI_RV] = MI[f, l]
        if i == 0:
            WI[i, WI_LSLOT] = 0
            WI[i, WI_RSLOT] = 0
        else:
            WI[i, WI_LSLOT] = WI[i - 1, WI_LSLOT] + (WI[i, WI_LV] != WI[i - 1, WI_LV])
            WI[i, WI_RSLOT] = WI[i - 1, WI_RSLOT] + (WI[i, WI_RV] != WI[i - 1, WI_RV])


# ---------------------------------------------------------------------------- funnel
@njit(cache=True)
def _portal_point(p, left, k, ax, ay, bx, by, WF, WI):
    """Point of funnel portal ``p`` (0: a, 1..k: mesh portals, k+1: b) on one side."""
    if p == 0:
        return ax, ay, SIDE_A, 0
    if p == k + 1:
        return bx, by, SIDE_B, 0
    if left:
        return WF[p - 1, WF_LX], WF[p - 1, WF_LY], SIDE_LEFT, WI[p - 1, WI_LSLOT]
    return WF[p - 1, WF_RX], WF[p - 1, WF_RY], SIDE_RIGHT, WI[p - 1, WI_RSLOT]


@njit(cache=True)
def funnel(k, ax, ay, bx, by, WF, WI):
    """Shortest path from ``a`` to ``b`` inside an unfolded strip (Lee-Preparata funnel).

    The "simple stupid funnel" formulation (Mononen) with point identity by (side, slot)
    instead of coordinates. While the apex is a strip vertex whose run of portals continues,
    the side that coincides with the apex imposes no constraint, which keeps every comparison
    between consecutive portals (angles below pi) even when a fan around the apex spans more
    than pi. Writes the bends (side, portal index) to ``WI[j, WI_PSIDE / WI_PPORT]`` and
    returns their number.
    """
    apx, apy, aps, apl = ax, ay, SIDE_A, 0
    api = 0
    lx, ly, ls, ll, li = ax, ay, SIDE_A, 0, 0
    rx, ry, rs, rl, ri = ax, ay, SIDE_A, 0, 0
    npiv = 0
    p = 1
    while p <= k + 1:
        qx, qy, qs, ql = _portal_point(p, False, k, ax, ay, bx, by, WF, WI)
        right_is_apex = rs == aps and rl == apl
        left_is_apex = ls == aps and ll == apl
        if qs == aps and ql == apl:
            # the new right end is the apex itself: no constraint on this side
            rx, ry, rs, rl, ri = qx, qy, qs, ql, p
        elif cross2(rx - apx, ry - apy, qx - apx, qy - apy) >= 0.0 or right_is_apex:
            if (
                right_is_apex
                or left_is_apex
                or cross2(lx - apx, ly - apy, qx - apx, qy - apy) < 0.0
            ):
                rx, ry, rs, rl, ri = qx, qy, qs, ql, p
            else:
                # the right side crosses over the left one: the left end is a bend
                if ls == SIDE_B:
                    break
                WI[npiv, WI_PSIDE] = ls
                WI[npiv, WI_PPORT] = li - 1
                npiv += 1
                apx, apy, aps, apl, api = lx, ly, ls, ll, li
                rx, ry, rs, rl, ri = lx, ly, ls, ll, li
                p = api + 1
                continue
        qx, qy, qs, ql = _portal_point(p, True, k, ax, ay, bx, by, WF, WI)
        right_is_apex = rs == aps and rl == apl
        left_is_apex = ls == aps and ll == apl
        if qs == aps and ql == apl:
            lx, ly, ls, ll, li = qx, qy, qs, ql, p
        elif cross2(lx - apx, ly - apy, qx - apx, qy - apy) <= 0.0 or left_is_apex:
            if (
                left_is_apex
                or right_is_apex
                or cross2(rx - apx, ry - apy, qx - apx, qy - apy) > 0.0
            ):
                lx, ly, ls, ll, li = qx, qy, qs, ql, p
            else:
                if rs == SIDE_B:
                    break
                WI[npiv, WI_PSIDE] = rs
                WI[npiv, WI_PPORT] = ri - 1
                npiv += 1
                apx, apy, aps, apl, api = rx, ry, rs, rl, ri
                lx, ly, ls, ll, li = rx, ry, rs, rl, ri
                p = api + 1
                continue
        p += 1
    return npiv


@njit(cache=True)
def _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI):
    """Position and vertex of bend ``j`` (-1: a, npiv: b; vertex -1 for both)."""
    if j < 0:
        return ax, ay, -1
    if j >= npiv:
        return bx, by, -1
    i = WI[j, WI_PPORT]
    if WI[j, WI_PSIDE] == SIDE_LEFT:
        return WF[i, WF_LX], WF[i, WF_LY], WI[i, WI_LV]
    return WF[i, WF_RX], WF[i, WF_RY], WI[i, WI_RV]


@njit(cache=True)
def pivot_runs(npiv, k, WI):
    """First and last portal of each bend's slot (the portals crossed at the bend vertex)."""
    for j in range(npiv):
        i = WI[j, WI_PPORT]
        col = WI_LSLOT if WI[j, WI_PSIDE] == SIDE_LEFT else WI_RSLOT
        sl = WI[i, col]
        s = i
        while s > 0 and WI[s - 1, col] == sl:
            s -= 1
        e = i
        while e < k - 1 and WI[e + 1, col] == sl:
            e += 1
        WI[j, WI_RUNS] = s
        WI[j, WI_RUNE] = e


@njit(cache=True)
def sleeve_side_angle(j, npiv, faces, MI, MF, ax, ay, bx, by, WF, WI):
    """Angle at bend ``j`` between the incoming and outgoing path on the portals' side.

    The path enters the fan through ``faces[s]`` and leaves through ``faces[e + 1]``; the angle
    is the part of ``faces[s]``'s corner beyond the incoming ray, the full corners of the faces
    in between, and the part of ``faces[e + 1]``'s corner before the outgoing ray. It is the
    sleeve side of Sharp and Crane's (2020) flip-out test; the other side is the vertex's total
    angle minus this one. Returns the angle and the vertex.
    """
    vx, vy, v = _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI)
    px, py, _ = _pivot_geometry(j - 1, npiv, ax, ay, bx, by, WF, WI)
    nx, ny, _ = _pivot_geometry(j + 1, npiv, ax, ay, bx, by, WF, WI)
    s, e = WI[j, WI_RUNS], WI[j, WI_RUNE]
    cx = WF_RX if WI[j, WI_PSIDE] == SIDE_LEFT else WF_LX
    gamma = angle2(px - vx, py - vy, WF[s, cx] - vx, WF[s, cx + 1] - vy)
    gamma += angle2(WF[e, cx] - vx, WF[e, cx + 1] - vy, nx - vx, ny - vy)
    for i in range(s + 1, e + 1):
        f = faces[i]
        gamma += MF[f, MF_CA + corner_of(MI, f, v)]
    return gamma, v


@njit(cache=True)
def _walk_other_way(faces, s, e, v, MI, WI, buf, nbuf, max_steps):
    """Append to ``buf`` the faces around ``v`` strictly between ``faces[s]`` and ``faces[e+1]``
    going the other way round (leaving ``faces[s]`` by its edge at ``v`` that is not portal
    ``s``). Returns the new length, or -1 if the boundary is hit or ``max_steps`` exceeded."""
    f = faces[s]
    target = faces[e + 1]
    excl = WI[s, WI_PLE]
    steps = 0
    while f != target:
        c = corner_of(MI, f, v)
        ex = (c + 2) % 3 if excl == c else c
        g = MI[f, MI_FF + ex]
        if g < 0:
            return -1
        excl = MI[f, MI_FFI + ex]
        f = g
        if f != target:
            buf[nbuf] = f
            nbuf += 1
        steps += 1
        if steps > max_steps:
            return -1
    return nbuf


@njit(cache=True)
def _endpoint(bar, s, WF, i):
    """Point with barycentrics ``bar[s]`` in the placed face ``i``."""
    return (
        bar[s, 0] * WF[i, 0] + bar[s, 1] * WF[i, 2] + bar[s, 2] * WF[i, 4],
        bar[s, 0] * WF[i, 1] + bar[s, 1] * WF[i, 3] + bar[s, 2] * WF[i, 5],
    )


@njit(cache=True)
def _path_length(npiv, ax, ay, bx, by, WF, WI):
    """Length of the funnel path held in ``WF``/``WI``: its straight pieces between bends."""
    L = 0.0
    x0, y0 = ax, ay
    for j in range(npiv + 1):
        x1, y1, _ = _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI)
        L += np.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
        x0, y0 = x1, y1
    return L


# ---------------------------------------------------------------------------- one segment
@njit(cache=True)
def new_ws(cap):
    """Work arrays ``(WF, WI, tmp)`` for sleeves of up to ``cap`` faces (``tmp``: re-routes)."""
    return np.empty((cap, 10)), np.empty((cap, 10), np.int64), np.empty(2 * cap, np.int64)


@njit(cache=True)
def shorten_one(cur, n, abar, bbar, s, MI, MF, VD, flip_tol, max_rounds, WF, WI, tmp):
    """Flip-out loop on one sleeve: funnel, then re-route every bend whose far side is below pi.

    At a bend at vertex ``v`` the path is locally shortest only if the angle on both sides is at
    least pi (Sharp and Crane 2020). The funnel guarantees it on the sleeve side; when the far
    side (total angle at ``v`` minus the sleeve side) is smaller, the sleeve is re-routed around
    ``v`` through the far-side faces, which keeps the homotopy class (the path slides over
    ``v``) and strictly shortens the path. Boundary vertices are never re-routed around (the
    other side is outside the surface). Several bends are re-routed per round when their fans do
    not overlap.

    ``cur`` holds the sleeve (reduced) in its first ``n`` entries; the endpoints are
    ``abar[s]``, ``bbar[s]``. Returns ``(cur, n, npiv, status, WF, WI, tmp)``: the final sleeve,
    its number of bends and the work arrays holding its unfolding, portals and bends (they may
    have been reallocated).
    """
    rounds = 0
    while True:
        if n > len(WF):
            WF, WI, tmp = new_ws(2 * n)
        k = n - 1
        if not unfold(cur, n, MI, MF, WF, WI):
            return cur, n, 0, STATUS_NOT_ADJACENT, WF, WI, tmp
        ax, ay = _endpoint(abar, s, WF, 0)
        bx, by = _endpoint(bbar, s, WF, k)
        portals(cur, k, MI, WF, WI)
        npiv = funnel(k, ax, ay, bx, by, WF, WI)
        pivot_runs(npiv, k, WI)
        # bends to re-route: far side below pi, interior vertex, fan disjoint from the previous
        nflip = 0
        last_e = -1
        extra = 0
        for j in range(npiv):
            if WI[j, WI_RUNS] <= last_e:
                continue
            gamma, v = sleeve_side_angle(j, npiv, cur, MI, MF, ax, ay, bx, by, WF, WI)
            if VD[v, VD_BOUNDARY] != 0.0 or VD[v, VD_THETA] - gamma >= np.pi - flip_tol:
                continue
            WI[nflip, WI_FLIP] = j
            nflip += 1
            last_e = WI[j, WI_RUNE]
            extra += int(VD[v, VD_VALENCE])
        if nflip == 0:
            return cur, n, npiv, STATUS_OK, WF, WI, tmp
        if rounds >= max_rounds:
            return cur, n, npiv, STATUS_MAX_ROUNDS, WF, WI, tmp
        rounds += 1
        if len(tmp) < n + extra:
            tmp = np.empty(2 * (n + extra), np.int64)
        m = 0
        i0 = 0
        for q in range(nflip):
            j = WI[q, WI_FLIP]
            s0, e0 = WI[j, WI_RUNS], WI[j, WI_RUNE]
            _, _, v = _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI)
            for i in range(i0, s0 + 1):
                tmp[m] = cur[i]
                m += 1
            m = _walk_other_way(cur, s0, e0, v, MI, WI, tmp, m, int(VD[v, VD_VALENCE]) + 2)
            if m < 0:
                return cur, n, npiv, STATUS_WALK_FAILED, WF, WI, tmp
            i0 = e0 + 1
        for i in range(i0, n):
            tmp[m] = cur[i]
            m += 1
        if len(cur) < m:
            cur = np.empty(2 * m, np.int64)
        n = reduce_walk(tmp, 0, m, cur)


@njit(cache=True)
def improve_one(
    cur, n, abar, bbar, s, MI, MF, VD, flip_tol, max_rounds, max_hops, WF, WI, tmp, WF2, WI2, tmp2
):
    """Shorten a sleeve, then look for a shorter geodesic by moving the path over one vertex.

    Two geodesics from ``a`` to ``b`` may pass on either side of a cone vertex, and the
    flip-out loop keeps whichever side the initial walk chose. For initial sleeves only (it
    makes the path jump, so the optimizer never uses it): for each interior vertex on the strip's
    boundary that is not a bend, re-route the sleeve to its other side, shorten, and keep the
    result when it is shorter; repeat up to ``max_hops`` times. Sliding a path over a vertex
    keeps its homotopy class. Returns ``(cur, n, status)`` and the two work triples.
    """
    cur, n, npiv, st, WF, WI, tmp = shorten_one(
        cur, n, abar, bbar, s, MI, MF, VD, flip_tol, max_rounds, WF, WI, tmp
    )
    if st != STATUS_OK:
        return cur, n, st, WF, WI, tmp, WF2, WI2, tmp2
    ax, ay = _endpoint(abar, s, WF, 0)
    bx, by = _endpoint(bbar, s, WF, n - 1)
    best = _path_length(npiv, ax, ay, bx, by, WF, WI)
    cand = np.empty(len(cur), np.int64)
    red = np.empty(len(cur), np.int64)
    for _ in range(max_hops):
        k = n - 1
        found = False
        for side in (SIDE_LEFT, SIDE_RIGHT):
            col = WI_LSLOT if side == SIDE_LEFT else WI_RSLOT
            vcol = WI_LV if side == SIDE_LEFT else WI_RV
            s0 = 0
            while s0 < k and not found:
                e0 = s0
                while e0 < k - 1 and WI[e0 + 1, col] == WI[s0, col]:
                    e0 += 1
                v = WI[s0, vcol]
                bend = False
                for j in range(npiv):
                    if WI[j, WI_PSIDE] == side and WI[WI[j, WI_PPORT], col] == WI[s0, col]:
                        bend = True
                if not bend and VD[v, VD_BOUNDARY] == 0.0:
                    val = int(VD[v, VD_VALENCE])
                    if len(cand) < n + val + 2:
                        cand = np.empty(2 * (n + val + 2), np.int64)
                        red = np.empty(2 * (n + val + 2), np.int64)
                    m = 0
                    for i in range(s0 + 1):
                        cand[m] = cur[i]
                        m += 1
                    m = _walk_other_way(cur, s0, e0, v, MI, WI, cand, m, val + 2)
                    if m >= 0:
                        for i in range(e0 + 1, n):
                            cand[m] = cur[i]
                            m += 1
                        m = reduce_walk(cand, 0, m, red)
                        red, m, npiv2, st2, WF2, WI2, tmp2 = shorten_one(
                            red, m, abar, bbar, s, MI, MF, VD, flip_tol, max_rounds, WF2, WI2,
                            tmp2,
                        )  # fmt: skip
                        if st2 == STATUS_OK:
                            ax, ay = _endpoint(abar, s, WF2, 0)
                            bx, by = _endpoint(bbar, s, WF2, m - 1)
                            L = _path_length(npiv2, ax, ay, bx, by, WF2, WI2)
                            if L < best * (1.0 - 1e-12):
                                best = L
                                found = True
                                cur, red = red, cur
                                n, npiv = m, npiv2
                                WF, WF2 = WF2, WF
                                WI, WI2 = WI2, WI
                                tmp, tmp2 = tmp2, tmp
                                if len(cand) < len(cur):
                                    cand = np.empty(len(cur), np.int64)
                                if len(red) < len(cur):
                                    red = np.empty(len(cur), np.int64)
                s0 = e0 + 1
            if found:
                break
        if not found:
            break
    return cur, n, STATUS_OK, WF, WI, tmp, WF2, WI2, tmp2


@njit(cache=True)
def improve_batch(sl_faces, sl_off, a_bary, b_bary, MI, MF, VD, flip_tol, max_rounds, max_hops):
    """:func:`improve_one` for ``S`` sleeves (CSR in, CSR out) and their status."""
    S = len(sl_off) - 1
    WF, WI, tmp = new_ws(64)
    WF2, WI2, tmp2 = new_ws(64)
    out = np.empty(max(16, 2 * (sl_off[S] - sl_off[0])), np.int64)
    off = np.zeros(S + 1, np.int64)
    status = np.zeros(S, np.int64)
    nout = 0
    for s in range(S):
        n0 = sl_off[s + 1] - sl_off[s]
        cur = np.empty(2 * n0 + 16, np.int64)
        n = reduce_walk(sl_faces, sl_off[s], n0, cur)
        cur, n, st, WF, WI, tmp, WF2, WI2, tmp2 = improve_one(
            cur, n, a_bary, b_bary, s, MI, MF, VD, flip_tol, max_rounds, max_hops, WF, WI, tmp,
            WF2, WI2, tmp2,
        )  # fmt: skip
        status[s] = st
        if nout + n > len(out):
            out = grow1(out, 2 * (nout + n))
        out[nout : nout + n] = cur[:n]
        nout += n
        off[s + 1] = nout
    return out[:nout], off, status


# ---------------------------------------------------------------------------- batches
@njit(cache=True)
def shorten_batch(sl_faces, sl_off, a_bary, b_bary, MI, MF, VD, E, t_eps, flip_tol, max_rounds):
    """Shortest paths of ``S`` segments in their sleeves' homotopy classes.

    Parameters are the sleeves as CSR (``sl_faces``, ``sl_off (S+1,)``), the endpoint
    barycentrics ``(S, 3)`` (with respect to the first and last sleeve face), the packed mesh and
    its edges ``E``. Returns the flat :class:`~layoutopt.embedding.geodesic.PathSet` data: ``faces``,
    ``offsets`` (crossings), ``OF``, ``OI``, ``SF`` (layouts in the module docstring) and
    ``status (S,)``.
    """
    S = len(sl_off) - 1
    cap = 16
    for s in range(S):
        cap = max(cap, sl_off[s + 1] - sl_off[s])
    WF, WI, tmp = new_ws(2 * cap)
    ocap = max(16, 2 * (sl_off[S] - sl_off[0]))
    o_faces = np.empty(ocap + S, np.int64)
    OF = np.empty((ocap, 9))
    OI = np.empty((ocap, 4), np.int64)
    offsets = np.zeros(S + 1, np.int64)
    SF = np.empty((S, 13))
    status = np.zeros(S, np.int64)
    cur = np.empty(4 * cap, np.int64)
    K = 0
    for s in range(S):
        n0 = sl_off[s + 1] - sl_off[s]
        if len(cur) < n0:
            cur = np.empty(2 * n0, np.int64)
        n = reduce_walk(sl_faces, sl_off[s], n0, cur)
        cur, n, npiv, st, WF, WI, tmp = shorten_one(
            cur, n, a_bary, b_bary, s, MI, MF, VD, flip_tol, max_rounds, WF, WI, tmp
        )
        status[s] = st
        if st == STATUS_NOT_ADJACENT:
            n = 1  # the caller raises; emit the first face only
            npiv = 0
        k = n - 1
        if K + k > len(OF):
            nc = 2 * (K + k)
            o_faces = grow1(o_faces, nc + S)
            OF = grow_rows(OF, nc)
            OI = grow_rows(OI, nc)
        for i in range(n):
            o_faces[K + s + i] = cur[i]
        for c in range(6):
            SF[s, c] = WF[0, c]
            SF[s, 6 + c] = WF[k, c]
        ax, ay = _endpoint(a_bary, s, WF, 0)
        bx, by = _endpoint(b_bary, s, WF, k)
        SF[s, 12] = _path_length(npiv, ax, ay, bx, by, WF, WI)
        _emit(cur, k, npiv, MI, E, ax, ay, bx, by, WF, WI, t_eps, K, OF, OI)
        K += k
        offsets[s + 1] = K
    return o_faces[: K + S], offsets, OF[:K], OI[:K], SF, status


@njit(cache=True)
def _emit(cur, k, npiv, MI, E, ax, ay, bx, by, WF, WI, t_eps, K, OF, OI):
    """Crossings of one shortened sleeve and their differentiation data (docs/contracts.md).

    A crossing on a straight piece between bends ``j - 1`` and ``j`` gets that piece as
    ``P -> Q``; a crossing at a bend vertex (or one closer than ``t_eps`` to a vertex) is
    flagged, shifted ``t_eps`` along its edge, and gets a constant ``P -> Q`` through the shifted
    point (``P`` on the edge, ``Q - P`` normal to it), so the contract's formula returns the
    stored ``t`` for every crossing. Rows ``K .. K + k`` of ``OF``/``OI`` are written.
    """
    j = 0  # next bend; the current piece runs from bend j-1 (a if -1) to bend j (b if npiv)
    for i in range(k):
        f = cur[i]
        l = WI[i, WI_PLE]
        e = MI[f, MI_FE + l]
        if E[e, 0] == WI[i, WI_RV]:
            e0x, e0y, e1x, e1y = WF[i, WF_RX], WF[i, WF_RY], WF[i, WF_LX], WF[i, WF_LY]
        else:
            e0x, e0y, e1x, e1y = WF[i, WF_LX], WF[i, WF_LY], WF[i, WF_RX], WF[i, WF_RY]
        r = K + i
        OI[r, OI_EDGE] = e
        OF[r, OF_E2] = e0x
        OF[r, OF_E2 + 1] = e0y
        OF[r, OF_E2 + 2] = e1x
        OF[r, OF_E2 + 3] = e1y
        while j < npiv and WI[j, WI_RUNE] < i:
            j += 1
        dx, dy = e1x - e0x, e1y - e0y
        vert = -1
        if j < npiv and WI[j, WI_RUNS] <= i:
            _, _, vert = _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI)
            t = t_eps if vert == E[e, 0] else 1.0 - t_eps
        else:
            px, py, _ = _pivot_geometry(j - 1, npiv, ax, ay, bx, by, WF, WI)
            qx, qy, _ = _pivot_geometry(j, npiv, ax, ay, bx, by, WF, WI)
            wx, wy = qx - px, qy - py
            t = cross2(px - e0x, py - e0y, wx, wy) / cross2(dx, dy, wx, wy)
            if t <= t_eps:
                t = t_eps
                vert = E[e, 0]
            elif t >= 1.0 - t_eps:
                t = 1.0 - t_eps
                vert = E[e, 1]
            else:
                OF[r, OF_P] = px
                OF[r, OF_P + 1] = py
                OF[r, OF_Q] = qx
                OF[r, OF_Q + 1] = qy
                OI[r, OI_FROM_A] = j == 0
                OI[r, OI_TO_B] = j == npiv
        OF[r, OF_T] = t
        OI[r, OI_VERTEX] = vert
        if vert >= 0:
            px, py = e0x + t * dx, e0y + t * dy
            OF[r, OF_P] = px
            OF[r, OF_P + 1] = py
            OF[r, OF_Q] = px - dy
            OF[r, OF_Q + 1] = py + dx
            OI[r, OI_FROM_A] = 0
            OI[r, OI_TO_B] = 0
