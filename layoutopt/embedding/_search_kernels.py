"""Numba kernels that find and combine sleeves (face walks): shortest walks on the dual graph, A* over
Steiner points on the edges for initial paths, the free reduction of a face word, and the joining
of a sleeve with the walks its end nodes moved along."""

from __future__ import annotations

import numpy as np
from numba import njit

from layoutopt.embedding._geodesic_common import grow1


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
def _append_reversed(out, nout, path, n):
    """Append ``path[:n]`` reversed (a walk traced back from its target) to ``out[:nout]``,
    growing ``out``; returns it and its new length."""
    if nout + n > len(out):
        out = grow1(out, 2 * (nout + n))
    for i in range(n):
        out[nout + i] = path[n - 1 - i]
    return out, nout + n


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
                        hk = grow1(hk, 2 * len(hk))
                        hv = grow1(hv, 2 * len(hv))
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
        out, nout = _append_reversed(out, nout, path, np_)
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
                    hk = grow1(hk, 2 * len(hk))
                    hv = grow1(hv, 2 * len(hv))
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
        out, nout = _append_reversed(out, nout, path, np_)
        off[q + 1] = nout
        for i in range(nt):
            u = touched[i]
            dist[u] = np.inf
            prev[u] = -1
            pface[u] = -1
            closed[u] = False
    return out[:nout], off
