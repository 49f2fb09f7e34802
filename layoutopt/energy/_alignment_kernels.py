"""Numba kernel of :func:`layoutopt.energy.alignment.alignment_energy`: the value and its exact
gradient in one pass (the formulas of that module, differentiated by hand)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def alignment(X, edges, edge_face, frames, z_re, z_im, min_sq):
    """Length-weighted mean 4-RoSy misalignment of the arc edges and ``d value / d X (nv, 3)``."""
    na = edges.shape[0]
    nv = X.shape[0]
    length = np.empty(na)
    err = np.empty(na)
    total = 0.0
    weighted = 0.0
    for e in range(na):
        a, b, f = edges[e, 0], edges[e, 1], edge_face[e]
        d0, d1, d2 = X[b, 0] - X[a, 0], X[b, 1] - X[a, 1], X[b, 2] - X[a, 2]
        c = d0 * frames[f, 0, 0] + d1 * frames[f, 0, 1] + d2 * frames[f, 0, 2]
        s = d0 * frames[f, 1, 0] + d1 * frames[f, 1, 1] + d2 * frames[f, 1, 2]
        r2 = max(c * c + s * s, min_sq)
        c2, s2 = c * c, s * s
        re = (c2 * c2 - 6.0 * c2 * s2 + s2 * s2) / (r2 * r2)
        im = 4.0 * c * s * (c2 - s2) / (r2 * r2)
        err[e] = (re - z_re[f]) ** 2 + (im - z_im[f]) ** 2
        length[e] = np.sqrt(max(d0 * d0 + d1 * d1 + d2 * d2, min_sq))
        total += length[e]
        weighted += length[e] * err[e]
    value = weighted / total
    grad = np.zeros((nv, 3))
    for e in range(na):
        a, b, f = edges[e, 0], edges[e, 1], edge_face[e]
        d0, d1, d2 = X[b, 0] - X[a, 0], X[b, 1] - X[a, 1], X[b, 2] - X[a, 2]
        c = d0 * frames[f, 0, 0] + d1 * frames[f, 0, 1] + d2 * frames[f, 0, 2]
        s = d0 * frames[f, 1, 0] + d1 * frames[f, 1, 1] + d2 * frames[f, 1, 2]
        q = c * c + s * s
        r2 = max(q, min_sq)
        c2, s2 = c * c, s * s
        r4 = r2 * r2
        n_re = c2 * c2 - 6.0 * c2 * s2 + s2 * s2
        n_im = 4.0 * c * s * (c2 - s2)
        re, im = n_re / r4, n_im / r4
        g_err = length[e] / total
        g_re = g_err * 2.0 * (re - z_re[f])
        g_im = g_err * 2.0 * (im - z_im[f])
        # re = n_re / r2^2, im = n_im / r2^2; r2 = c^2 + s^2 unless clamped
        g_r2 = -2.0 * (g_re * n_re + g_im * n_im) / (r4 * r2)
        g_c = (
            g_re * (4.0 * c2 * c - 12.0 * c * s2) / r4 + g_im * (12.0 * c2 * s - 4.0 * s2 * s) / r4
        )
        g_s = (
            g_re * (4.0 * s2 * s - 12.0 * c2 * s) / r4 + g_im * (4.0 * c2 * c - 12.0 * c * s2) / r4
        )
        if q >= min_sq:
            g_c += g_r2 * 2.0 * c
            g_s += g_r2 * 2.0 * s
        gd0 = g_c * frames[f, 0, 0] + g_s * frames[f, 1, 0]
        gd1 = g_c * frames[f, 0, 1] + g_s * frames[f, 1, 1]
        gd2 = g_c * frames[f, 0, 2] + g_s * frames[f, 1, 2]
        sq = d0 * d0 + d1 * d1 + d2 * d2
        if sq >= min_sq:
            # value = sum(l err) / sum(l): d / d l_e = (err_e - value) / total
            g_l = (err[e] - value) / total / length[e]
            gd0 += g_l * d0
            gd1 += g_l * d1
            gd2 += g_l * d2
        grad[b, 0] += gd0
        grad[b, 1] += gd1
        grad[b, 2] += gd2
        grad[a, 0] -= gd0
        grad[a, 1] -= gd1
        grad[a, 2] -= gd2
    return value, grad
