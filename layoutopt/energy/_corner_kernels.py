"""Numba kernels of :func:`layoutopt.energy.corners.corner_energy`: the (corner, patch) pairs of an
overlay, and the corner regularizer with its exact gradient in one pass (no autograd graph).

The pairs are numbered as :func:`~layoutopt.energy.corners.corner_angle_pairs` numbers them (by
overlay vertex, then patch); the face corners of a pair are summed in face order, as the
``index_add`` of :func:`~layoutopt.energy.corners.corner_angles` sums them.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def pairs(Fo, label, corner_mask, tjunction_patch, P):
    """Face corners at layout corners and their (corner, patch) pairs.

    Returns
    -------
    face, local : (m,) int64
        Every face corner at a layout corner, by face, then local corner.
    pair : (m,) int64
        Its pair, ``-1`` where the vertex is a T-junction on the side of the face's patch (no
        pair: :func:`~layoutopt.energy.corners.corner_angle_pairs`).
    vertex, patch : (K,) int64
        Overlay vertex and patch of each pair, by vertex, then patch.
    """
    nf = Fo.shape[0]
    m = 0
    for f in range(nf):
        for k in range(3):
            if corner_mask[Fo[f, k]]:
                m += 1
    face = np.empty(m, np.int64)
    local = np.empty(m, np.int64)
    key = np.empty(m, np.int64)
    t = 0
    for f in range(nf):
        for k in range(3):
            v = Fo[f, k]
            if corner_mask[v]:
                face[t], local[t] = f, k
                key[t] = v * P + label[f] if tjunction_patch[v] != label[f] else -1
                t += 1
    order = np.argsort(key, kind="mergesort")
    pair = np.full(m, -1, np.int64)
    K = 0
    last = -1
    for a in range(m):
        kk = key[order[a]]
        if kk < 0:
            continue
        if kk != last:
            K += 1
            last = kk
        pair[order[a]] = K - 1
    vertex = np.empty(K, np.int64)
    patch = np.empty(K, np.int64)
    for a in range(m):
        if pair[a] >= 0:
            kk = key[a]
            vertex[pair[a]] = kk // P
            patch[pair[a]] = kk % P
    return face, local, pair, vertex, patch


@njit(cache=True, error_model="numpy")
def _corner(X, a, b, c):
    """Angle at ``a`` of the triangle ``a, b, c`` and its gradient w.r.t. the three points."""
    u0, u1, u2 = X[b, 0] - X[a, 0], X[b, 1] - X[a, 1], X[b, 2] - X[a, 2]
    w0, w1, w2 = X[c, 0] - X[a, 0], X[c, 1] - X[a, 1], X[c, 2] - X[a, 2]
    c0 = u1 * w2 - u2 * w1
    c1 = u2 * w0 - u0 * w2
    c2 = u0 * w1 - u1 * w0
    y = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    x = u0 * w0 + u1 * w1 + u2 * w2
    angle = np.arctan2(y, x)
    r2 = x * x + y * y
    da_dy = x / r2
    da_dx = -y / r2
    g = np.zeros((3, 3))
    if y > 0.0:  # d|u x w| = chat . (du x w + u x dw); zero at y = 0, as torch's norm
        h0, h1, h2 = c0 / y, c1 / y, c2 / y
        # d/du: w x chat, d/dw: chat x u
        g[1, 0] += da_dy * (w1 * h2 - w2 * h1)
        g[1, 1] += da_dy * (w2 * h0 - w0 * h2)
        g[1, 2] += da_dy * (w0 * h1 - w1 * h0)
        g[2, 0] += da_dy * (h1 * u2 - h2 * u1)
        g[2, 1] += da_dy * (h2 * u0 - h0 * u2)
        g[2, 2] += da_dy * (h0 * u1 - h1 * u0)
    g[1, 0] += da_dx * w0
    g[1, 1] += da_dx * w1
    g[1, 2] += da_dx * w2
    g[2, 0] += da_dx * u0
    g[2, 1] += da_dx * u1
    g[2, 2] += da_dx * u2
    for q in range(3):
        g[0, q] = -(g[1, q] + g[2, q])
    return angle, g


@njit(cache=True, error_model="numpy")
def energy(X, Fo, label, face, local, pair, vertex, patch, tjunction_patch, P, tol):
    """The corner regularizer (:mod:`layoutopt.energy.corners`) and its gradient.

    Returns
    -------
    energy : float
    theta : (K,) float64
        Angle of each pair (radians).
    grad : (nv, 3) float64
        ``d energy / d X``.
    """
    nv = X.shape[0]
    nf = Fo.shape[0]
    m = len(face)
    K = len(vertex)
    angle = np.empty(m)
    theta = np.zeros(K)
    around = np.zeros(nv)
    for t in range(m):
        f, k = face[t], local[t]
        a, b, c = Fo[f, k], Fo[f, (k + 1) % 3], Fo[f, (k + 2) % 3]
        ang, _ = _corner(X, a, b, c)
        angle[t] = ang
        around[a] += ang
        if pair[t] >= 0:
            theta[pair[t]] += ang
    # Target angle of each pair: the snapped angle around its vertex, less a half turn at a
    # T-junction, split evenly over the vertex's pairs.
    npairs = np.zeros(nv, np.int64)
    for q in range(K):
        npairs[vertex[q]] += 1
    corners_per_patch = np.zeros(P)
    for q in range(K):
        corners_per_patch[patch[q]] += 1.0
    target = np.empty(K)
    for q in range(K):
        v = vertex[q]
        turn = np.pi * max(np.round(around[v] / np.pi), 1.0)
        if tjunction_patch[v] >= 0:
            turn -= np.pi
        target[q] = turn / npairs[v]
    # 3D patch areas (the weights, differentiated too).
    area = np.empty(nf)
    normal = np.zeros((nf, 3))
    patch_area = np.zeros(P)
    for f in range(nf):
        i0, i1, i2 = Fo[f, 0], Fo[f, 1], Fo[f, 2]
        e0 = X[i1, 0] - X[i0, 0]
        e1 = X[i1, 1] - X[i0, 1]
        e2 = X[i1, 2] - X[i0, 2]
        d0 = X[i2, 0] - X[i0, 0]
        d1 = X[i2, 1] - X[i0, 1]
        d2 = X[i2, 2] - X[i0, 2]
        n0 = e1 * d2 - e2 * d1
        n1 = e2 * d0 - e0 * d2
        n2 = e0 * d1 - e1 * d0
        nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        area[f] = 0.5 * nn
        if nn > 0.0:
            normal[f, 0], normal[f, 1], normal[f, 2] = n0 / nn, n1 / nn, n2 / nn
        patch_area[label[f]] += area[f]
    e = 0.0
    g_theta = np.zeros(K)
    g_patch_area = np.zeros(P)
    for q in range(K):
        p = patch[q]
        cpp = max(corners_per_patch[p], 1.0)
        weight = patch_area[p] / cpp
        dev = theta[q] - target[q]
        excess = max(abs(dev) / target[q] - tol, 0.0)
        e += weight * excess * excess
        if excess > 0.0:
            s = 1.0 if dev > 0.0 else (-1.0 if dev < 0.0 else 0.0)
            g_theta[q] = weight * 2.0 * excess * s / target[q]
        g_patch_area[p] += excess * excess / cpp
    grad = np.zeros((nv, 3))
    for t in range(m):
        if pair[t] < 0 or g_theta[pair[t]] == 0.0:
            continue
        f, k = face[t], local[t]
        a, b, c = Fo[f, k], Fo[f, (k + 1) % 3], Fo[f, (k + 2) % 3]
        _, g = _corner(X, a, b, c)
        gt = g_theta[pair[t]]
        for q in range(3):
            grad[a, q] += gt * g[0, q]
            grad[b, q] += gt * g[1, q]
            grad[c, q] += gt * g[2, q]
    for f in range(nf):
        ga = g_patch_area[label[f]]
        if ga == 0.0:
            continue
        # d area / d p_i = n_hat x (p_{i+2} - p_{i+1}) / 2
        for i in range(3):
            j, k = Fo[f, (i + 1) % 3], Fo[f, (i + 2) % 3]
            r0 = X[k, 0] - X[j, 0]
            r1 = X[k, 1] - X[j, 1]
            r2 = X[k, 2] - X[j, 2]
            h0, h1, h2 = normal[f, 0], normal[f, 1], normal[f, 2]
            v = Fo[f, i]
            grad[v, 0] += 0.5 * ga * (h1 * r2 - h2 * r1)
            grad[v, 1] += 0.5 * ga * (h2 * r0 - h0 * r2)
            grad[v, 2] += 0.5 * ga * (h0 * r1 - h1 * r0)
    return e, theta, grad
