"""Numba kernels of :mod:`layoutopt.layout.init.auto`: distances from points to quads."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _dot(ax, ay, az, bx, by, bz):
    return ax * bx + ay * by + az * bz


@njit(cache=True)
def _segment_sqdist(px, py, pz, ax, ay, az, bx, by, bz):
    ux, uy, uz = bx - ax, by - ay, bz - az
    wx, wy, wz = px - ax, py - ay, pz - az
    den = _dot(ux, uy, uz, ux, uy, uz)
    t = 0.0 if den <= 0.0 else min(1.0, max(0.0, _dot(wx, wy, wz, ux, uy, uz) / den))
    dx, dy, dz = wx - t * ux, wy - t * uy, wz - t * uz
    return _dot(dx, dy, dz, dx, dy, dz)


@njit(cache=True)
def _triangle_sqdist(px, py, pz, Q, j, ia, ib, ic):
    """Squared distance from point ``p`` to the triangle of corners ``ia, ib, ic`` of quad
    ``Q[j]`` (``Q`` is (m, 4, 3)).

    The closest point by Voronoi regions (Ericson, *Real-Time Collision Detection*, 5.1.5);
    degenerate triangles fall back to their edges.
    """
    ax, ay, az = Q[j, ia, 0], Q[j, ia, 1], Q[j, ia, 2]
    bx, by, bz = Q[j, ib, 0], Q[j, ib, 1], Q[j, ib, 2]
    cx, cy, cz = Q[j, ic, 0], Q[j, ic, 1], Q[j, ic, 2]
    abx, aby, abz = bx - ax, by - ay, bz - az
    acx, acy, acz = cx - ax, cy - ay, cz - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = _dot(abx, aby, abz, apx, apy, apz)
    d2 = _dot(acx, acy, acz, apx, apy, apz)
    if d1 <= 0.0 and d2 <= 0.0:
        return _dot(apx, apy, apz, apx, apy, apz)
    bpx, bpy, bpz = px - bx, py - by, pz - bz
    d3 = _dot(abx, aby, abz, bpx, bpy, bpz)
    d4 = _dot(acx, acy, acz, bpx, bpy, bpz)
    if d3 >= 0.0 and d4 <= d3:
        return _dot(bpx, bpy, bpz, bpx, bpy, bpz)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0 and d1 - d3 > 0.0:
        t = d1 / (d1 - d3)
        qx, qy, qz = apx - t * abx, apy - t * aby, apz - t * abz
        return _dot(qx, qy, qz, qx, qy, qz)
    cpx, cpy, cpz = px - cx, py - cy, pz - cz
    d5 = _dot(abx, aby, abz, cpx, cpy, cpz)
    d6 = _dot(acx, acy, acz, cpx, cpy, cpz)
    if d6 >= 0.0 and d5 <= d6:
        return _dot(cpx, cpy, cpz, cpx, cpy, cpz)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0 and d2 - d6 > 0.0:
        t = d2 / (d2 - d6)
        qx, qy, qz = apx - t * acx, apy - t * acy, apz - t * acz
        return _dot(qx, qy, qz, qx, qy, qz)
    va = d3 * d6 - d5 * d4
    e43, e56 = d4 - d3, d5 - d6
    if va <= 0.0 and e43 >= 0.0 and e56 >= 0.0 and e43 + e56 > 0.0:
        t = e43 / (e43 + e56)
        qx = bpx - t * (cx - bx)
        qy = bpy - t * (cy - by)
        qz = bpz - t * (cz - bz)
        return _dot(qx, qy, qz, qx, qy, qz)
    den = va + vb + vc
    if den <= 1e-300:
        return min(
            _segment_sqdist(px, py, pz, ax, ay, az, bx, by, bz),
            _segment_sqdist(px, py, pz, bx, by, bz, cx, cy, cz),
            _segment_sqdist(px, py, pz, cx, cy, cz, ax, ay, az),
        )
    v, w = vb / den, vc / den
    qx = apx - v * abx - w * acx
    qy = apy - v * aby - w * acy
    qz = apz - v * abz - w * acz
    return _dot(qx, qy, qz, qx, qy, qz)


@njit(cache=True)
def points_to_quads(P, C):
    """Squared distance from each point to the nearest of some quads, and which quad.

    Parameters
    ----------
    P : (k, 3) float64
        Points.
    C : (m, 4, 3) float64
        Quad corners; quad ``j`` is the fan ``(0, 1, 2), (0, 2, 3)``, as
        :func:`~layoutopt.layout.cage.cage_deviation` triangulates a cage.

    Returns
    -------
    d2 : (k,) float64
    arg : (k,) int64
        Index into ``C`` of the nearest quad.
    """
    k, m = P.shape[0], C.shape[0]
    # A ball around each quad's first corner bounds its distance from below, which skips most
    # quads once a near one is found.
    R = np.zeros(m)
    for j in range(m):
        for c in range(1, 4):
            dx, dy, dz = C[j, c, 0] - C[j, 0, 0], C[j, c, 1] - C[j, 0, 1], C[j, c, 2] - C[j, 0, 2]
            R[j] = max(R[j], np.sqrt(_dot(dx, dy, dz, dx, dy, dz)))
    d2 = np.full(k, np.inf)
    arg = np.zeros(k, np.int64)
    for i in range(k):
        px, py, pz = P[i, 0], P[i, 1], P[i, 2]
        for j in range(m):
            dx, dy, dz = px - C[j, 0, 0], py - C[j, 0, 1], pz - C[j, 0, 2]
            low = np.sqrt(_dot(dx, dy, dz, dx, dy, dz)) - R[j]
            if low > 0.0 and low * low >= d2[i]:
                continue
            d = min(
                _triangle_sqdist(px, py, pz, C, j, 0, 1, 2),
                _triangle_sqdist(px, py, pz, C, j, 0, 2, 3),
            )
            if d < d2[i]:
                d2[i] = d
                arg[i] = j
    return d2, arg


@njit(cache=True)
def misshapen_quads(X, N, Q, max_angle, min_normal_cos):
    """Which quads have corners that are bad for a layout patch.

    Parameters
    ----------
    X : (n, 3) float64
        Vertex positions.
    N : (n, 3) float64
        Unit surface normals at the vertices.
    Q : (m, 4) int64
        Quads, counter-clockwise seen from outside.
    max_angle : float
        Widest corner angle allowed, in degrees.
    min_normal_cos : float
        Smallest cosine allowed between a corner's surface normal and the quad's normal.

    Returns
    -------
    (m,) bool
        The quad's normal (cross product of the diagonals) faces away from the surface at a
        corner, or a corner angle seen along that normal is not in ``(0, max_angle]`` (a
        reflex or folded corner).
    """
    m = Q.shape[0]
    bad = np.zeros(m, np.bool_)
    for j in range(m):
        q0, q1, q2, q3 = Q[j, 0], Q[j, 1], Q[j, 2], Q[j, 3]
        ux, uy, uz = X[q2, 0] - X[q0, 0], X[q2, 1] - X[q0, 1], X[q2, 2] - X[q0, 2]
        wx, wy, wz = X[q3, 0] - X[q1, 0], X[q3, 1] - X[q1, 1], X[q3, 2] - X[q1, 2]
        nx, ny, nz = uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx
        norm = np.sqrt(_dot(nx, ny, nz, nx, ny, nz))
        if norm <= 0.0:
            bad[j] = True
            continue
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        for i in range(4):
            v, a, b = Q[j, i], Q[j, (i + 1) % 4], Q[j, (i + 3) % 4]
            if _dot(nx, ny, nz, N[v, 0], N[v, 1], N[v, 2]) < min_normal_cos:
                bad[j] = True
            ux, uy, uz = X[a, 0] - X[v, 0], X[a, 1] - X[v, 1], X[a, 2] - X[v, 2]
            wx, wy, wz = X[b, 0] - X[v, 0], X[b, 1] - X[v, 1], X[b, 2] - X[v, 2]
            s = (uy * wz - uz * wy) * nx + (uz * wx - ux * wz) * ny + (ux * wy - uy * wx) * nz
            angle = np.degrees(np.arctan2(s, _dot(ux, uy, uz, wx, wy, wz)))
            if angle <= 0.0 or angle > max_angle:
                bad[j] = True
    return bad


@njit(cache=True)
def interpolated_normals(V, F, VN, face, C):
    """Unit normals at points on triangles, interpolated from vertex normals.

    Parameters
    ----------
    V : (n, 3) float64
        Surface vertices.
    F : (m, 3) int64
        Surface triangles.
    VN : (n, 3) float64
        Unit vertex normals.
    face : (k,) int64
        Triangle of each point.
    C : (k, 3) float64
        Points on (or next to) their triangles.

    Returns
    -------
    (k, 3) float64
        ``normalize(sum_i b_i VN[F[face, i]])`` with ``b`` the barycentric coordinates of the
        point projected onto the triangle's plane.
    """
    k = face.shape[0]
    out = np.empty((k, 3))
    for i in range(k):
        a, b, c = F[face[i], 0], F[face[i], 1], F[face[i], 2]
        e0 = V[b] - V[a]
        e1 = V[c] - V[a]
        e2 = C[i] - V[a]
        d00, d01, d11 = e0 @ e0, e0 @ e1, e1 @ e1
        d20, d21 = e2 @ e0, e2 @ e1
        den = d00 * d11 - d01 * d01
        w1 = (d11 * d20 - d01 * d21) / den if den > 0.0 else 1.0 / 3.0
        w2 = (d00 * d21 - d01 * d20) / den if den > 0.0 else 1.0 / 3.0
        w0 = 1.0 - w1 - w2
        n = w0 * VN[a] + w1 * VN[b] + w2 * VN[c]
        out[i] = n / np.sqrt(n @ n)
    return out
