"""Numba kernels of :mod:`layoutopt.energy.geometry`: per-face geometry and distortion, with their
exact derivatives.

The per-face parts of the distortion energy (paper, Section 5.1) are a few dozen scalar operations
per face; as torch graphs they are hundreds of small tensor operations and twice as many in the
backward pass. These kernels compute each face's values and, in a second pass, the vector-Jacobian
products by the chain rule written out, one face at a time. The formulas are those of
:func:`layoutopt.energy.geometry.face_geometry` and :func:`layoutopt.energy.distortion.face_distortion`
(see there), whose ``torch.autograd.Function`` s wrap these kernels.

Faces are read from ``X (nv, 3)`` through ``F (m, 3)`` (and uv from ``uv (nc, 2)`` through the copies
``FC (m, 3)``) and gradients are scattered back into arrays of the inputs' shapes, face by face in
order, so results do not depend on threads. Per face, ``P (1, 3, 3)`` holds its corners (and ``Q``
their uv); corner ``k``'s edges are ``a_k = P[k+1] - P[k]`` and ``b_k = P[k-1] - P[k]``.

Every kernel uses numba's ``error_model="numpy"``: a division by zero gives ``inf`` or ``nan``
as in numpy (and in the torch code these kernels replaced) instead of raising
``ZeroDivisionError``. A face whose uv triangle collapses has ``s_min = 0`` and an infinite
``1 / s_min^2``: the energy is then not finite, which the objective reports as an invalid
embedding and the optimizer rejects like any other invalid step.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def _cross(u0, u1, u2, v0, v1, v2):
    return u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _face_corners(X, F, f, P):
    """Copy the corners of face ``f`` into the scratch ``P (1, 3, 3)``."""
    for k in range(3):
        for i in range(3):
            P[0, k, i] = X[F[f, k], i]


@njit(cache=True, error_model="numpy")
def geometry_forward(X, F, tol):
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
    m = F.shape[0]
    A2 = np.empty(m)
    dots = np.empty((m, 3))
    degenerate = np.zeros(m, np.bool_)
    lmax2 = np.empty(m)
    P = np.empty((1, 3, 3))
    for f in range(m):
        _face_corners(X, F, f, P)
        best = -1.0
        for k in range(3):
            kn = (k + 1) % 3
            kp = (k + 2) % 3
            s = 0.0
            e2 = 0.0
            for i in range(3):
                a = P[0, kn, i] - P[0, k, i]
                s += a * (P[0, kp, i] - P[0, k, i])
                e2 += a * a
            dots[f, k] = s
            if e2 > best:
                best = e2
        lmax2[f] = best
        cx, cy, cz = _cross(
            P[0, 1, 0] - P[0, 0, 0],
            P[0, 1, 1] - P[0, 0, 1],
            P[0, 1, 2] - P[0, 0, 2],
            P[0, 2, 0] - P[0, 0, 0],
            P[0, 2, 1] - P[0, 0, 1],
            P[0, 2, 2] - P[0, 0, 2],
        )
        a2 = np.sqrt(cx * cx + cy * cy + cz * cz)
        floor = tol * best
        if a2 <= floor:
            degenerate[f] = True
            a2 = floor
        A2[f] = a2
    return A2, dots, degenerate, lmax2


@njit(cache=True, error_model="numpy")
def geometry_backward(X, F, A2, dots, degenerate, tol, gA2, gdots, gcot):
    """``dL/dX (nv, 3)`` from the gradients of ``A2``, ``dots`` and ``cot = dots / A2``."""
    m = F.shape[0]
    gX = np.zeros(X.shape)
    P = np.empty((1, 3, 3))
    gP = np.empty((3, 3))
    for f in range(m):
        _face_corners(X, F, f, P)
        gP[:] = 0.0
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
                a = P[0, kn, i] - P[0, k, i]
                b = P[0, kp, i] - P[0, k, i]
                gP[kn, i] += gd * b
                gP[kp, i] += gd * a
                gP[k, i] -= gd * (a + b)
        if degenerate[f]:
            # A2 = tol |a_k|^2 for the first longest edge k.
            kb = _longest_first(P, 0)
            s = 2.0 * ga * tol
            kn = (kb + 1) % 3
            for i in range(3):
                d = P[0, kn, i] - P[0, kb, i]
                gP[kn, i] += s * d
                gP[kb, i] -= s * d
        else:
            # d|c| / dP_i = (P_{i+1} - P_{i-1}) x n for the unit normal n = c / |c|.
            cx, cy, cz = _cross(
                P[0, 1, 0] - P[0, 0, 0],
                P[0, 1, 1] - P[0, 0, 1],
                P[0, 1, 2] - P[0, 0, 2],
                P[0, 2, 0] - P[0, 0, 0],
                P[0, 2, 1] - P[0, 0, 1],
                P[0, 2, 2] - P[0, 0, 2],
            )
            nx, ny, nz = cx / a2, cy / a2, cz / a2
            for k in range(3):
                kn = (k + 1) % 3
                kp = (k + 2) % 3
                gx, gy, gz = _cross(
                    P[0, kn, 0] - P[0, kp, 0],
                    P[0, kn, 1] - P[0, kp, 1],
                    P[0, kn, 2] - P[0, kp, 2],
                    nx,
                    ny,
                    nz,
                )
                gP[k, 0] += ga * gx
                gP[k, 1] += ga * gy
                gP[k, 2] += ga * gz
        for k in range(3):
            for i in range(3):
                gX[F[f, k], i] += gP[k, i]
    return gX


@njit(cache=True, error_model="numpy")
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


@njit(cache=True, error_model="numpy")
def _face_uv(uv, FC, f, Q):
    """Copy the uv of the corners of face ``f`` into the scratch ``Q (1, 3, 2)``."""
    for k in range(3):
        Q[0, k, 0] = uv[FC[f, k], 0]
        Q[0, k, 1] = uv[FC[f, k], 1]


@njit(cache=True, error_model="numpy")
def distortion_forward(X, F, uv, FC, A2, faces, w_iso, w_area):
    """For each face ``f = faces[i]``: ``0.5 A2 (w_iso (1 / s_min^2 + s_max^2) + w_area
    (1 - s_min s_max)^2)`` and ``s_max, s_min`` (signed), as
    :func:`~layoutopt.energy.distortion.face_distortion` defines them; corners ``X[F[f]]``,
    their uv ``uv[FC[f]]``."""
    m = len(faces)
    energy = np.empty(m)
    s_max = np.empty(m)
    s_min = np.empty(m)
    P = np.empty((1, 3, 3))
    Q = np.empty((1, 3, 2))
    A = np.empty(1)
    for n in range(m):
        f = faces[n]
        _face_corners(X, F, f, P)
        _face_uv(uv, FC, f, Q)
        A[0] = A2[f]
        k0 = _longest_first(P, 0)
        a, b, c, d = _jacobian(P, Q, A, 0, k0)[:4]
        z = 0.5 * np.sqrt((a + d) ** 2 + (c - b) ** 2)
        w = 0.5 * np.sqrt((a - d) ** 2 + (c + b) ** 2)
        hi, lo = z + w, z - w
        det = hi * lo
        s_max[n], s_min[n] = hi, lo
        energy[n] = 0.5 * A[0] * (w_iso * (1.0 / lo**2 + hi**2) + w_area * (1.0 - det) ** 2)
    return energy, s_max, s_min


@njit(cache=True, error_model="numpy")
def distortion_backward(X, F, uv, FC, A2, faces, w_iso, w_area, g):
    """``dL/dX (nv, 3)``, ``dL/duv (nc, 2)`` and ``dL/dA2 (nf,)`` from ``g = dL/d energy``."""
    gX = np.zeros(X.shape)
    guv = np.zeros(uv.shape)
    gA = np.zeros(len(A2))
    P = np.empty((1, 3, 3))
    Q = np.empty((1, 3, 2))
    A = np.empty(1)
    gP = np.empty((3, 3))
    gQ = np.empty((3, 2))
    for n in range(len(faces)):
        f = faces[n]
        _face_corners(X, F, f, P)
        _face_uv(uv, FC, f, Q)
        A[0] = A2[f]
        gP[:] = 0.0
        gQ[:] = 0.0
        k0 = _longest_first(P, 0)
        i0, i1, i2 = k0, (k0 + 1) % 3, (k0 + 2) % 3
        a, b, c, d, l, l2, g12, q1u, q1v, q2u, q2v, D = _jacobian(P, Q, A, 0, k0)
        r1 = np.sqrt((a + d) ** 2 + (c - b) ** 2)
        r2 = np.sqrt((a - d) ** 2 + (c + b) ** 2)
        hi = 0.5 * (r1 + r2)
        lo = 0.5 * (r1 - r2)
        det = hi * lo
        e = w_iso * (1.0 / lo**2 + hi**2) + w_area * (1.0 - det) ** 2
        s = 0.5 * A[0] * g[n]
        gA[f] += 0.5 * e * g[n]
        # Through s_max = z + w and s_min = z - w, with z = r1 / 2 and w = r2 / 2.
        g_lo = s * (-2.0 * w_iso / lo**3 - 2.0 * w_area * (1.0 - det) * hi)
        g_hi = s * (2.0 * w_iso * hi - 2.0 * w_area * (1.0 - det) * lo)
        g_r1 = 0.5 * (g_hi + g_lo)
        g_r2 = 0.5 * (g_hi - g_lo)
        ga = gb = gc = gd = 0.0
        if r1 > 0:  # the norm's subgradient at zero is zero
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
        g_l += g_D * A[0]
        gA[f] += g_D * l
        g_l2 += g_l / (2.0 * l)
        gQ[i1, 0] += g_q1u
        gQ[i1, 1] += g_q1v
        gQ[i2, 0] += g_q2u
        gQ[i2, 1] += g_q2v
        gQ[i0, 0] -= g_q1u + g_q2u
        gQ[i0, 1] -= g_q1v + g_q2v
        for i in range(3):
            e1 = P[0, i1, i] - P[0, i0, i]
            e2 = P[0, i2, i] - P[0, i0, i]
            g_e1 = 2.0 * g_l2 * e1 + g_g12 * e2
            g_e2 = g_g12 * e1
            gP[i1, i] += g_e1
            gP[i2, i] += g_e2
            gP[i0, i] -= g_e1 + g_e2
        for k in range(3):
            for i in range(3):
                gX[F[f, k], i] += gP[k, i]
            guv[FC[f, k], 0] += gQ[k, 0]
            guv[FC[f, k], 1] += gQ[k, 1]
    return gX, guv, gA
