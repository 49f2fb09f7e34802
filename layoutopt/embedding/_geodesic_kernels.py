"""Numba kernels of the geodesic engine and the tracer (flat arrays, no Python objects).

The public wrappers live in :mod:`layoutopt.embedding.geodesic` and :mod:`layoutopt.embedding.trace`; the conventions
(local edges, ``FF``/``FFi``, ``V2`` face frames) are those of :mod:`layoutopt.surface.mesh`.

A sleeve of ``k + 1`` faces has ``k`` *portals* (the shared edges). Unfolded into the plane of its
first face, portal ``i`` has a left end ``L_i`` and a right end ``R_i`` seen by a traveller going
from ``faces[0]`` to ``faces[-1]``; consecutive portals share exactly one end. The left (right)
chain of the strip is numbered by *slots*: a slot is a maximal run of portals with the same left
(right) end, i.e. one visit of the strip to a mesh vertex. A bend of the shortest path is
identified by its side (1 left, 2 right) and slot, never by the vertex id, because a strip may
visit one vertex several times.

Data are packed into few 2D arrays (column layouts below), because every array a numba function
handles costs atomic reference-count updates: with a dozen separate work arrays they dominated the
per-segment time (about 2 us of 4).

* mesh ``MI (m, 12) int64``: ``F``, ``FF``, ``FFi``, ``FE``; ``MF (m, 9) float64``: ``V2``
  (corner ``c`` at columns ``2c, 2c+1``), corner angles; ``VD (n, 3) float64``: total angle,
  boundary flag, valence;
* work ``WF (cap, 10) float64``: the unfolded corners of face ``i`` (as ``MF``'s ``V2``), then
  ``Lx, Ly, Rx, Ry`` of portal ``i``; ``WI (cap, 10) int64``: portal local edge, ``Lv, Rv``, left and
  right slot, then per bend ``j`` its side and portal, its run of portals ``s, e``, re-route marks;
* output ``OF (K, 9) float64``: ``t``, ``E2`` (4), ``P`` (2), ``Q`` (2); ``OI (K, 4) int64``: edge,
  vertex, ``from_a``, ``to_b``; ``SF (S, 13) float64``: ``A2`` (6), ``B2`` (6), length.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIDE_A = 0
SIDE_LEFT = 1
SIDE_RIGHT = 2
SIDE_B = 3

STATUS_OK = 0
STATUS_MAX_ROUNDS = 1
STATUS_NOT_ADJACENT = 2
STATUS_WALK_FAILED = 3

# column layouts (see the module docstring)
MI_F, MI_FF, MI_FFI, MI_FE = 0, 3, 6, 9
MF_CA = 6
VD_THETA, VD_BOUNDARY, VD_VALENCE = 0, 1, 2
WF_LX, WF_LY, WF_RX, WF_RY = 6, 7, 8, 9
WI_PLE, WI_LV, WI_RV, WI_LSLOT, WI_RSLOT = 0, 1, 2, 3, 4
WI_PSIDE, WI_PPORT, WI_RUNS, WI_RUNE, WI_FLIP = 5, 6, 7, 8, 9
OF_T, OF_E2, OF_P, OF_Q = 0, 1, 5, 7
OI_EDGE, OI_VERTEX, OI_FROM_A, OI_TO_B = 0, 1, 2, 3


def pack_mesh(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(MI, MF, VD)`` of a :class:`~layoutopt.surface.mesh.TriMesh` (layouts in the module docstring)."""
    MI = np.ascontiguousarray(np.concatenate([mesh.F, mesh.FF, mesh.FFi, mesh.FE], axis=1))
    MF = np.ascontiguousarray(
        np.concatenate([mesh.V2.reshape(-1, 6), mesh.corner_angles], axis=1), dtype=np.float64
    )
    valence = np.bincount(mesh.F.ravel(), minlength=mesh.num_vertices)
    VD = np.stack([mesh.angle_sums, mesh.is_boundary_vertex.astype(np.float64), valence], axis=1)
    return MI, MF, np.ascontiguousarray(VD, dtype=np.float64)


# ---------------------------------------------------------------------------- small helpers
@njit(cache=True)
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def _angle(ax, ay, bx, by):
    """Unsigned angle in [0, pi] between two plane vectors."""
    return np.arctan2(abs(ax * by - ay * bx), ax * bx + ay * by)


@njit(cache=True)
def _grow1(a, n):
    """Copy of the 1D array ``a`` with room for ``n`` entries."""
    out = np.empty(n, a.dtype)
    out[: len(a)] = a
    return out


@njit(cache=True)
def _grow_rows(a, n):
    """Copy of the nD array ``a`` with room for ``n`` rows."""
    out = np.empty((n,) + a.shape[1:], a.dtype)
    out[: len(a)] = a
    return out


@njit(cache=True)
def reduce_walk(src, i0, n, out):
    """Cancel back-and-forth pairs ``f, g, f -> f`` and repeats ``f, f -> f`` with a stack.

    This is the free reduction of the face word ``src[i0 : i0 + n]``: the same walk up to
    homotopy (a detour into a neighbour and straight back encloses no surface). Writes ``out``
    (room for ``n`` entries, not aliasing ``src``) and returns the new length.
    """
    top = 0
    for i in range(i0, i0 + n):
        x = src[i]
        if top >= 1 and out[top - 1] == x:
            continue
        if top >= 2 and out[top - 2] == x:
            top -= 1
            continue
        out[top] = x
        top += 1
    return top


@njit(cache=True)
def _corner_of(MI, f, v):
    for c in range(3):
        if MI[f, c] == v:
            return c
    return -1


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
        elif _cross(rx - apx, ry - apy, qx - apx, qy - apy) >= 0.0 or right_is_apex:
            if (
                right_is_apex
                or left_is_apex
                or _cross(lx - apx, ly - apy, qx - apx, qy - apy) < 0.0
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
        elif _cross(lx - apx, ly - apy, qx - apx, qy - apy) <= 0.0 or left_is_apex:
            if (
                left_is_apex
                or right_is_apex
                or _cross(rx - apx, ry - apy, qx - apx, qy - apy) > 0.0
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
    gamma = _angle(px - vx, py - vy, WF[s, cx] - vx, WF[s, cx + 1] - vy)
    gamma += _angle(WF[e, cx] - vx, WF[e, cx + 1] - vy, nx - vx, ny - vy)
    for i in range(s + 1, e + 1):
        f = faces[i]
        gamma += MF[f, MF_CA + _corner_of(MI, f, v)]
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
        c = _corner_of(MI, f, v)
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
            out = _grow1(out, 2 * (nout + n))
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
            o_faces = _grow1(o_faces, nc + S)
            OF = _grow_rows(OF, nc)
            OI = _grow_rows(OI, nc)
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
            t = _cross(px - e0x, py - e0y, wx, wy) / _cross(dx, dy, wx, wy)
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


@njit(cache=True)
def join_walks(sl_faces, sl_off, w_faces, w_off, wa, wb, out_off):
    """Per segment: reversed walk ``wa`` (old a face -> new a face), the old sleeve, walk ``wb``.

    ``wa[s]``/``wb[s]`` index walks in the CSR ``w_faces``/``w_off`` (-1: the node did not move).
    The shared faces at the joints are written once. Returns the joined faces; ``out_off``
    (S+1,) receives the offsets. Returns an empty array and sets ``out_off[0] = -1 - s`` if a walk
    does not start at its segment's old end face.
    """
    S = len(sl_off) - 1
    total = 0
    for s in range(S):
        total += sl_off[s + 1] - sl_off[s]
        if wa[s] >= 0:
            total += w_off[wa[s] + 1] - w_off[wa[s]] - 1
        if wb[s] >= 0:
            total += w_off[wb[s] + 1] - w_off[wb[s]] - 1
    out = np.empty(total, np.int64)
    m = 0
    out_off[0] = 0
    for s in range(S):
        f0 = sl_faces[sl_off[s]]
        f1 = sl_faces[sl_off[s + 1] - 1]
        if wa[s] >= 0:
            w0, w1 = w_off[wa[s]], w_off[wa[s] + 1]
            if w_faces[w0] != f0:
                out_off[0] = -1 - s
                return out[:0]
            for i in range(w1 - 1, w0, -1):
                out[m] = w_faces[i]
                m += 1
        for i in range(sl_off[s], sl_off[s + 1]):
            out[m] = sl_faces[i]
            m += 1
        if wb[s] >= 0:
            w0, w1 = w_off[wb[s]], w_off[wb[s] + 1]
            if w_faces[w0] != f1:
                out_off[0] = -1 - s
                return out[:0]
            for i in range(w0 + 1, w1):
                out[m] = w_faces[i]
                m += 1
        out_off[s + 1] = m
    return out


# ---------------------------------------------------------------------------- dual A*
@njit(cache=True)
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) // 2
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@njit(cache=True)
def _heap_pop(hk, hv, n):
    key, val = hk[0], hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        l = 2 * i + 1
        if l >= n:
            break
        c = l
        if l + 1 < n and hk[l + 1] < hk[l]:
            c = l + 1
        if hk[i] <= hk[c]:
            break
        hk[c], hk[i] = hk[i], hk[c]
        hv[c], hv[i] = hv[i], hv[c]
        i = c
    return key, val, n


@njit(cache=True)
def dual_paths(src, dst, xs, xd, FF, C):
    """Shortest walks on the dual graph (face adjacency) from ``src[q]`` to ``dst[q]``.

    A* with edge weights ``|C[f] - C[g]|`` between face centroids and the straight distance to
    the target as heuristic (admissible, so the walk is a true dual shortest path). The first
    and last weights are measured from the query points ``xs[q]``/``xd[q]`` (3D) instead of the
    centroids. Returns the walks as CSR ``(faces, offsets)``; an unreachable target gives an
    empty walk.
    """
    m = len(FF)
    Q = len(src)
    dist = np.full(m, np.inf)
    prev = -np.ones(m, np.int64)
    closed = np.zeros(m, np.bool_)
    touched = np.empty(m, np.int64)
    hk = np.empty(3 * m + 4)
    hv = np.empty(3 * m + 4, np.int64)
    off = np.zeros(Q + 1, np.int64)
    out = np.empty(max(16, 8 * Q), np.int64)
    path = np.empty(m, np.int64)
    nout = 0
    for q in range(Q):
        s, t = src[q], dst[q]
        nt = 0
        nh = 0
        d0 = 0.0
        dist[s] = d0
        touched[nt] = s
        nt += 1
        tx, ty, tz = xd[q, 0], xd[q, 1], xd[q, 2]
        nh = _heap_push(hk, hv, nh, 0.0, s)
        found = False
        while nh > 0:
            _, f, nh = _heap_pop(hk, hv, nh)
            if closed[f]:
                continue
            closed[f] = True
            if f == t:
                found = True
                break
            if f == s:
                fx, fy, fz = xs[q, 0], xs[q, 1], xs[q, 2]
            else:
                fx, fy, fz = C[f, 0], C[f, 1], C[f, 2]
            for j in range(3):
                g = FF[f, j]
                if g < 0 or closed[g]:
                    continue
                if g == t:
                    gx, gy, gz = tx, ty, tz
                else:
                    gx, gy, gz = C[g, 0], C[g, 1], C[g, 2]
                nd = dist[f] + np.sqrt((gx - fx) ** 2 + (gy - fy) ** 2 + (gz - fz) ** 2)
                if nd < dist[g]:
                    if dist[g] == np.inf:
                        touched[nt] = g
                        nt += 1
                    dist[g] = nd
                    prev[g] = f
                    h = np.sqrt((gx - tx) ** 2 + (gy - ty) ** 2 + (gz - tz) ** 2)
                    if nh >= len(hk):
                        hk = _grow1(hk, 2 * len(hk))
                        hv = _grow1(hv, 2 * len(hv))
                    nh = _heap_push(hk, hv, nh, nd + h, g)
        np_ = 0
        if found:
            f = t
            while f != s:
                path[np_] = f
                np_ += 1
                f = prev[f]
            path[np_] = s
            np_ += 1
        if nout + np_ > len(out):
            out = _grow1(out, 2 * (nout + np_))
        for i in range(np_):
            out[nout + i] = path[np_ - 1 - i]
        nout += np_
        off[q + 1] = nout
        for i in range(nt):
            f = touched[i]
            dist[f] = np.inf
            prev[f] = -1
            closed[f] = False
    return out[:nout], off


@njit(cache=True)
def _steiner_pos(u, ns, E, V):
    e = u // ns
    t = (u % ns + 1.0) / (ns + 1.0)
    i, j = E[e, 0], E[e, 1]
    return (
        (1 - t) * V[i, 0] + t * V[j, 0],
        (1 - t) * V[i, 1] + t * V[j, 1],
        (1 - t) * V[i, 2] + t * V[j, 2],
    )


@njit(cache=True)
def steiner_paths(src, dst, xs, xd, FE, EF, E, V, ns):
    """Face walks along shortest paths of a Steiner graph, from ``src[q]`` to ``dst[q]``.

    Graph nodes are ``ns`` points on every edge, plus the query points; two nodes are joined
    when they lie in a common face (on different edges), weighted by their distance. Its
    shortest paths approximate geodesics far better than the dual graph of face centroids,
    whose zigzags distort lengths by up to ~15% depending on direction, so a walk from it lands
    in the basin of the globally shortest geodesic for short pairs. A* with the straight
    distance to the target as heuristic. The walk lists the face of every graph edge used;
    consecutive faces share the edge of the node between them (or repeat).

    Returns the walks as CSR ``(faces, offsets)``.
    """
    ne = len(E)
    N = ne * ns + 2
    SRC, DST = N - 2, N - 1
    Q = len(src)
    dist = np.full(N, np.inf)
    prev = -np.ones(N, np.int64)
    pface = -np.ones(N, np.int64)
    closed = np.zeros(N, np.bool_)
    touched = np.empty(N, np.int64)
    hk = np.empty(1024)
    hv = np.empty(1024, np.int64)
    off = np.zeros(Q + 1, np.int64)
    out = np.empty(max(16, 8 * Q), np.int64)
    path = np.empty(N, np.int64)
    nout = 0
    for q in range(Q):
        tx, ty, tz = xd[q, 0], xd[q, 1], xd[q, 2]
        nt = 0
        nh = 0
        dist[SRC] = 0.0
        touched[nt] = SRC
        nt += 1
        nh = _heap_push(hk, hv, nh, 0.0, SRC)
        while nh > 0:
            _, u, nh = _heap_pop(hk, hv, nh)
            if closed[u]:
                continue
            closed[u] = True
            if u == DST:
                break
            if u == SRC:
                ux, uy, uz = xs[q, 0], xs[q, 1], xs[q, 2]
                e = -1
                nf = 1
            else:
                ux, uy, uz = _steiner_pos(u, ns, E, V)
                e = u // ns
                nf = 2
            for side in range(nf):
                f = src[q] if e < 0 else EF[e, side]
                if f < 0:
                    continue
                if nh + 3 * ns + 1 > len(hk):
                    hk = _grow1(hk, 2 * len(hk))
                    hv = _grow1(hv, 2 * len(hv))
                if f == dst[q] and not closed[DST]:
                    nd = dist[u] + np.sqrt((tx - ux) ** 2 + (ty - uy) ** 2 + (tz - uz) ** 2)
                    if nd < dist[DST]:
                        if dist[DST] == np.inf:
                            touched[nt] = DST
                            nt += 1
                        dist[DST] = nd
                        prev[DST] = u
                        pface[DST] = f
                        nh = _heap_push(hk, hv, nh, nd, DST)
                for l in range(3):
                    e2 = FE[f, l]
                    if e2 == e:
                        continue
                    for j in range(ns):
                        v = e2 * ns + j
                        if closed[v]:
                            continue
                        vx, vy, vz = _steiner_pos(v, ns, E, V)
                        nd = dist[u] + np.sqrt((vx - ux) ** 2 + (vy - uy) ** 2 + (vz - uz) ** 2)
                        if nd < dist[v]:
                            if dist[v] == np.inf:
                                touched[nt] = v
                                nt += 1
                            dist[v] = nd
                            prev[v] = u
                            pface[v] = f
                            h = np.sqrt((vx - tx) ** 2 + (vy - ty) ** 2 + (vz - tz) ** 2)
                            nh = _heap_push(hk, hv, nh, nd + h, v)
        np_ = 0
        if closed[DST]:
            u = DST
            while u != SRC:
                path[np_] = pface[u]
                np_ += 1
                u = prev[u]
        if nout + np_ > len(out):
            out = _grow1(out, 2 * (nout + np_))
        for i in range(np_):
            out[nout + i] = path[np_ - 1 - i]
        nout += np_
        off[q + 1] = nout
        for i in range(nt):
            u = touched[i]
            dist[u] = np.inf
            prev[u] = -1
            pface[u] = -1
            closed[u] = False
    return out[:nout], off


# ---------------------------------------------------------------------------- tracing
@njit(cache=True)
def trace_batch(face, bary, vec, F, FF, FFi, V2, delta, max_steps):
    """Straightest geodesics from surface points along tangent vectors (face frames).

    The state is (face, barycentric coordinates, unit direction in the face frame). In each face
    the exit edge is the one whose opposite barycentric coordinate reaches zero first; crossing
    it, the point's coordinates are copied to the neighbour (exact: the crossing parameter on
    the shared edge) and the direction is rotated by the rigid motion that unfolds the neighbour
    onto the face, i.e. parallel transport of the discrete Levi-Civita connection. A crossing
    closer than ``delta`` (edge parameter) to a vertex is moved to ``delta``: a deterministic
    perturbation that decides on which side of the vertex the curve continues.

    Returns ``end_face (k,)``, ``end_bary (k, 3)`` (not yet pushed inside), ``end_vec (k, 2)``,
    the visited faces as CSR ``(walk, offsets)``, and ``stop (k,)``: 0 finished, 1 stopped at the
    boundary, 2 ``max_steps`` reached.
    """
    k = len(face)
    end_face = np.empty(k, np.int64)
    end_bary = np.empty((k, 3))
    end_vec = np.empty((k, 2))
    stop = np.zeros(k, np.int64)
    off = np.zeros(k + 1, np.int64)
    walk = np.empty(max(16, 4 * k), np.int64)
    nw = 0
    lam = np.empty(3)
    mu = np.empty(3)
    for q in range(k):
        f = face[q]
        for c in range(3):
            lam[c] = bary[q, c]
        L = np.sqrt(vec[q, 0] ** 2 + vec[q, 1] ** 2)
        if nw + 1 > len(walk):
            walk = _grow1(walk, 2 * len(walk))
        walk[nw] = f
        nw += 1
        if L == 0.0:
            end_face[q] = f
            end_bary[q] = lam
            end_vec[q, 0] = vec[q, 0]
            end_vec[q, 1] = vec[q, 1]
            off[q + 1] = nw
            continue
        dx, dy = vec[q, 0] / L, vec[q, 1] / L
        entry = -1  # corner opposite the entry edge (excluded as exit)
        remaining = L
        steps = 0
        while True:
            # barycentric rates: d lambda_c / ds = cross(c_{c+2} - c_{c+1}, d) / (2 area)
            x0, y0 = V2[f, 0, 0], V2[f, 0, 1]
            x1, y1 = V2[f, 1, 0], V2[f, 1, 1]
            x2, y2 = V2[f, 2, 0], V2[f, 2, 1]
            A2x = _cross(x1 - x0, y1 - y0, x2 - x0, y2 - y0)
            mu[0] = _cross(x2 - x1, y2 - y1, dx, dy) / A2x
            mu[1] = _cross(x0 - x2, y0 - y2, dx, dy) / A2x
            mu[2] = -mu[0] - mu[1]
            best = np.inf
            cj = -1
            for c in range(3):
                if c != entry and mu[c] < 0.0:
                    tau = max(lam[c], 0.0) / -mu[c]
                    if tau < best:
                        best = tau
                        cj = c
            if cj < 0 or remaining <= best:
                for c in range(3):
                    lam[c] += remaining * mu[c]
                break
            for c in range(3):
                lam[c] += best * mu[c]
            remaining -= best
            le = (cj + 1) % 3  # the local edge opposite corner cj runs le -> le+1
            le1 = (le + 1) % 3
            wsum = lam[le] + lam[le1]
            sp = lam[le1] / wsum if wsum > 0.0 else 0.5
            if sp < delta:
                sp = delta
            elif sp > 1.0 - delta:
                sp = 1.0 - delta
            g = FF[f, le]
            if g < 0:
                lam[cj] = 0.0
                lam[le] = 1.0 - sp
                lam[le1] = sp
                stop[q] = 1
                break
            lg = FFi[f, le]
            g1, g2 = (lg + 1) % 3, (lg + 2) % 3
            # rotation taking f's edge direction (le -> le1) to g's copy (g1 -> lg)
            ux, uy = V2[f, le1, 0] - V2[f, le, 0], V2[f, le1, 1] - V2[f, le, 1]
            vx, vy = V2[g, lg, 0] - V2[g, g1, 0], V2[g, lg, 1] - V2[g, g1, 1]
            nn = np.sqrt((ux * ux + uy * uy) * (vx * vx + vy * vy))
            c_ = (ux * vx + uy * vy) / nn
            s_ = (ux * vy - uy * vx) / nn
            dx, dy = c_ * dx - s_ * dy, s_ * dx + c_ * dy
            lam[lg] = sp
            lam[g1] = 1.0 - sp
            lam[g2] = 0.0
            entry = g2
            f = g
            if nw + 1 > len(walk):
                walk = _grow1(walk, 2 * len(walk))
            walk[nw] = f
            nw += 1
            steps += 1
            if steps >= max_steps:
                stop[q] = 2
                break
        end_face[q] = f
        for c in range(3):
            end_bary[q, c] = lam[c]
        end_vec[q, 0] = dx * L
        end_vec[q, 1] = dy * L
        off[q + 1] = nw
    return end_face, end_bary, end_vec, walk[:nw], off, stop
