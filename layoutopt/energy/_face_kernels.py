"""Numba kernels of :mod:`layoutopt.energy.patches`: per-face geometry and distortion, with their
exact derivatives.

The per-face parts of the distortion energy (paper, Section 5.1) are a few dozen scalar operations
per face; as torch graphs they are hundreds of small tensor operations and twice as many in the
backward pass. These kernels compute each face's values and, in a second pass, the vector-Jacobian
products by the chain rule written out, one face at a time. The formulas are those of
:func:`layoutopt.energy.patches.face_geometry` and :func:`~layoutopt.energy.patches.singular_values`
(see there); the wrappers there turn the kernels into ``torch.autograd.Function`` s.

Conventions: ``P (m, 3, 3)`` the 3D corners of each face, ``Q (m, 3, 2)`` their uv, corner ``k``'s
edges ``a_k = P[k+1] - P[k]`` and ``b_k = P[k-1] - P[k]``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(u0, u1, u2, v0, v1, v2):
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


@njit(cache=True)
def _longest_first(P, f):
    """Index of the corner that starts the longest edge of face ``f`` (first one on ties)."""
    best = -1.0
    kb = 0
    for k in range(3):
        kn = (k + 1) % 3
        e2 = 0.0
        for i in range(3):
            d = P[f, kn, i] - P[f, k, i]
            e2 += d * d
        if e2 > best:
            best = e2
            kb = k
    return kb


@njit(cache=True)
def geometry_forward(P, tol):
    """Twice the area (floored at ``tol`` times the squared longest edge), corner dot products.

    Returns
    -------
    A2 : (m,) float64
    dots : (m, 3) float64
        ``a_k . b_k``.
    degenerate : (m,) bool
        Faces whose double area was floored.
    lmax2 : (m,) float64
        Squared longest edge (zero means three coincident vertices).
    """
    m = P.shape[0]
    A2 = np.empty(m)
    dots = np.empty((m, 3))
    degenerate = np.zeros(m, np.bool_)
    lmax2 = np.empty(m)
    for f in range(m):
        best = -1.0
        for k in range(3):
            kn = (k + 1) % 3
            kp = (k + 2) % 3
            s = 0.0
            e2 = 0.0
            for i in range(3):
                a = P[f, kn, i] - P[f, k, i]
                s += a * (P[f, kp, i] - P[f, k, i])
                e2 += a * a
            dots[f, k] = s
            if e2 > best:
                best = e2
        lmax2[f] = best
        cx, cy, cz = _cross(
            P[f, 1, 0] - P[f, 0, 0],
            P[f, 1, 1] - P[f, 0, 1],
            P[f, 1, 2] - P[f, 0, 2],
            P[f, 2, 0] - P[f, 0, 0],
            P[f, 2, 1] - P[f, 0, 1],
            P[f, 2, 2] - P[f, 0, 2],
        )
        a2 = np.sqrt(cx * cx + cy * cy + cz * cz)
        floor = tol * best
        if a2 <= floor:
            degenerate[f] = True
            a2 = floor
        A2[f] = a2
    return A2, dots, degenerate, lmax2


@njit(cache=True)
def geometry_backward(P, A2, dots, degenerate, tol, gA2, gdots, gcot):
    """``dL/dP (m, 3, 3)`` from the gradients of ``A2``, ``dots`` and ``cot = dots / A2``."""
    m = P.shape[0]
    gP = np.zeros((m, 3, 3))
    for f in range(m):
        a2 = A2[f]
        ga = gA2[f]
        for k in range(3):
            # cot_k = dots_k / A2: its gradient splits between dots_k and A2.
            ga -= gcot[f, k] * dots[f, k] / (a2 * a2)
        for k in range(3):
            gd = gdots[f, k] + gcot[f, k] / a2
            kn = (k + 1) % 3
            kp = (k + 2) % 3
            for i in range(3):
                a = P[f, kn, i] - P[f, k, i]
                b = P[f, kp, i] - P[f, k, i]
                gP[f, kn, i] += gd * b
                gP[f, kp, i] += gd * a
                gP[f, k, i] -= gd * (a + b)
        if degenerate[f]:
            # A2 = tol |a_k|^2 for the first longest edge k.
            kb = _longest_first(P, f)
            s = 2.0 * ga * tol  # A2 = tol |a|^2: dA2 = 2 tol a . da
            kn = (kb + 1) % 3
            for i in range(3):
                d = P[f, kn, i] - P[f, kb, i]
                gP[f, kn, i] += s * d
                gP[f, kb, i] -= s * d
        else:
            # d|c| / dP_i = (P_{i+1} - P_{i-1}) x n for the unit normal n = c / |c|.
            cx, cy, cz = _cross(
                P[f, 1, 0] - P[f, 0, 0],
                P[f, 1, 1] - P[f, 0, 1],
                P[f, 1, 2] - P[f, 0, 2],
                P[f, 2, 0] - P[f, 0, 0],
                P[f, 2, 1] - P[f, 0, 1],
                P[f, 2, 2] - P[f, 0, 2],
            )
            nx, ny, nz = cx / a2, cy / a2, cz / a2
            for k in range(3):
                kn = (k + 1) % 3
                kp = (k + 2) % 3
                gx, gy, gz = _cross(
                    P[f, kn, 0] - P[f, kp, 0],
                    P[f, kn, 1] - P[f, kp, 1],
                    P[f, kn, 2] - P[f, kp, 2],
                    nx,
                    ny,
                    nz,
                )
                gP[f, k, 0] += ga * gx
                gP[f, k, 1] += ga * gy
                gP[f, k, 2] += ga * gz
    return gP


@njit(cache=True)
def _jacobian(P, Q, A2, f, k0):
    """Entries ``a, c`` (first column) and ``b, d`` (second) of the face's Jacobian, and the
    intermediate quantities the backward pass needs."""
    i0, i1, i2 = k0, (k0 + 1) % 3, (k0 + 2) % 3
    l2 = 0.0
    g12 = 0.0
    for i in range(3):
        e1 = P[f, i1, i] - P[f, i0, i]
        l2 += e1 * e1
        g12 += e1 * (P[f, i2, i] - P[f, i0, i])
    l = np.sqrt(l2)
    q1u = Q[f, i1, 0] - Q[f, i0, 0]
    q1v = Q[f, i1, 1] - Q[f, i0, 1]
    q2u = Q[f, i2, 0] - Q[f, i0, 0]
    q2v = Q[f, i2, 1] - Q[f, i0, 1]
    D = l * A2[f]
    a = q1u / l
    c = q1v / l
    b = (l2 * q2u - g12 * q1u) / D
    d = (l2 * q2v - g12 * q1v) / D
    return a, b, c, d, l, l2, g12, q1u, q1v, q2u, q2v, D


@njit(cache=True)
def distortion_forward(P, Q, A2, w_iso, w_area):
    """Per face ``0.5 A2 (w_iso (1 / s_min^2 + s_max^2) + w_area (1 - s_min s_max)^2)``, and
    ``s_max, s_min`` (signed), as :func:`~layoutopt.energy.patches.singular_values` defines them."""
    m = P.shape[0]
    energy = np.empty(m)
    s_max = np.empty(m)
    s_min = np.empty(m)
    for f in range(m):
        k0 = _longest_first(P, f)
        a, b, c, d = _jacobian(P, Q, A2, f, k0)[:4]
        z = 0.5 * np.sqrt((a + d) ** 2 + (c - b) ** 2)
        w = 0.5 * np.sqrt((a - d) ** 2 + (c + b) ** 2)
        hi, lo = z + w, z - w
        det = hi * lo
        s_max[f], s_min[f] = hi, lo
        energy[f] = 0.5 * A2[f] * (w_iso * (1.0 / lo**2 + hi**2) + w_area * (1.0 - det) ** 2)
    return energy, s_max, s_min


@njit(cache=True)
def distortion_backward(P, Q, A2, w_iso, w_area, g):
    """``dL/dP (m, 3, 3)``, ``dL/dQ (m, 3, 2)`` and ``dL/dA2 (m,)`` from ``g = dL/d energy``."""
    m = P.shape[0]
    gP = np.zeros((m, 3, 3))
    gQ = np.zeros((m, 3, 2))
    gA = np.zeros(m)
    for f in range(m):
        k0 = _longest_first(P, f)
        i0, i1, i2 = k0, (k0 + 1) % 3, (k0 + 2) % 3
        a, b, c, d, l, l2, g12, q1u, q1v, q2u, q2v, D = _jacobian(P, Q, A2, f, k0)
        r1 = np.sqrt((a + d) ** 2 + (c - b) ** 2)
        r2 = np.sqrt((a - d) ** 2 + (c + b) ** 2)
        hi = 0.5 * (r1 + r2)
        lo = 0.5 * (r1 - r2)
        det = hi * lo
        e = w_iso * (1.0 / lo**2 + hi**2) + w_area * (1.0 - det) ** 2
        s = 0.5 * A2[f] * g[f]
        gA[f] += 0.5 * e * g[f]
        # Through s_max = z + w and s_min = z - w, with z = r1 / 2 and w = r2 / 2.
        g_lo = s * (-2.0 * w_iso / lo**3 - 2.0 * w_area * (1.0 - det) * hi)
        g_hi = s * (2.0 * w_iso * hi - 2.0 * w_area * (1.0 - det) * lo)
        g_r1 = 0.5 * (g_hi + g_lo)
        g_r2 = 0.5 * (g_hi - g_lo)
        ga = gb = gc = gd = 0.0
        if r1 > 0:  # the norm's subgradient at zero is zero, as safe_norm's
            ga += g_r1 * (a + d) / r1
            gd += g_r1 * (a + d) / r1
            gc += g_r1 * (c - b) / r1
            gb -= g_r1 * (c - b) / r1
        if r2 > 0:
            ga += g_r2 * (a - d) / r2
            gd -= g_r2 * (a - d) / r2
            gc += g_r2 * (c + b) / r2
            gb += g_r2 * (c + b) / r2
        # a, c = q1 / l;  b, d = (l2 q2 - g12 q1) / D with D = l A2.
        g_q1u = ga / l - gb * g12 / D
        g_q1v = gc / l - gd * g12 / D
        g_q2u = gb * l2 / D
        g_q2v = gd * l2 / D
        g_l = -(ga * q1u + gc * q1v) / (l * l)
        g_l2 = (gb * q2u + gd * q2v) / D
        g_g12 = -(gb * q1u + gd * q1v) / D
        g_D = -(gb * b + gd * d) / D
        g_l += g_D * A2[f]
        gA[f] += g_D * l
        g_l2 += g_l / (2.0 * l)
        gQ[f, i1, 0] += g_q1u
        gQ[f, i1, 1] += g_q1v
        gQ[f, i2, 0] += g_q2u
        gQ[f, i2, 1] += g_q2v
        gQ[f, i0, 0] -= g_q1u + g_q2u
        gQ[f, i0, 1] -= g_q1v + g_q2v
        for i in range(3):
            e1 = P[f, i1, i] - P[f, i0, i]
            e2 = P[f, i2, i] - P[f, i0, i]
            g_e1 = 2.0 * g_l2 * e1 + g_g12 * e2
            g_e2 = g_g12 * e1
            gP[f, i1, i] += g_e1
            gP[f, i2, i] += g_e2
            gP[f, i0, i] -= g_e1 + g_e2
    return gP, gQ, gA
