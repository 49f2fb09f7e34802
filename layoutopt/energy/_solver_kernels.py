"""Numba kernels of :class:`layoutopt.energy.sparse_solver.EnvelopeCholesky`: a Cholesky
factorization ``A = L L^T`` of a symmetric positive definite matrix stored by its envelope
(profile) and the two triangular solves.

Row ``i`` of ``L`` holds the columns ``first[i] .. i`` at ``L[ptr[i] - first[i] + j]``; the
envelope of a row is where its fill can go, so no other storage is needed. With a bandwidth-
reducing ordering (reverse Cuthill-McKee) the envelope of the patch Laplacians is a few dozen
entries per row, and the factorization costs a few hundred thousand multiply-adds, far less than
the ordering and bookkeeping of a general sparse LU.

Every loop runs in a fixed order, so results are bitwise reproducible.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def envelope(r, c, n):
    """Envelope of the lower triangle of a pattern given by its (permuted) entry rows ``r`` and
    columns ``c``.

    Returns
    -------
    first : (n,) int64
        Leftmost column of each row's lower triangle (``n`` when row ``i`` has no diagonal entry:
        the caller checks ``first <= arange(n)``).
    ptr : (n + 1,) int64
        Start of each row in the envelope storage.
    lower, pos : (m,) int64
        Entries on or below the diagonal and their place in the storage.
    work : float
        Multiply-adds of the factorization (``sum_i (i - first[i])^2 / 2``, about).
    """
    first = np.full(n, n, np.int64)
    has_diag = np.zeros(n, np.bool_)
    m = 0
    for k in range(len(r)):
        if c[k] <= r[k]:
            m += 1
            if c[k] < first[r[k]]:
                first[r[k]] = c[k]
            if c[k] == r[k]:
                has_diag[r[k]] = True
    for i in range(n):
        if not has_diag[i]:
            first[i] = n
    ptr = np.zeros(n + 1, np.int64)
    work = 0.0
    for i in range(n):
        w = i - first[i] + 1 if first[i] <= i else 0
        ptr[i + 1] = ptr[i] + w
        work += 0.5 * w * w
    lower = np.empty(m, np.int64)
    pos = np.empty(m, np.int64)
    t = 0
    for k in range(len(r)):
        if c[k] <= r[k]:
            lower[t] = k
            pos[t] = ptr[r[k]] + c[k] - first[r[k]]
            t += 1
    return first, ptr, lower, pos, work


@njit(cache=True)
def cholesky(values, lower, pos, first, ptr):
    """``L`` in envelope storage from the pattern's values; the row of the first pivot that is not
    positive (or not finite), ``-1`` when the factorization succeeded."""
    n = len(first)
    L = np.zeros(ptr[n])
    for t in range(len(lower)):
        L[pos[t]] = values[lower[t]]
    for i in range(n):
        fi = first[i]
        oi = ptr[i] - fi
        for j in range(fi, i):
            fj = first[j]
            oj = ptr[j] - fj
            s = L[oi + j]
            for k in range(max(fi, fj), j):
                s -= L[oi + k] * L[oj + k]
            L[oi + j] = s / L[oj + j]
        s = L[oi + i]
        for k in range(fi, i):
            s -= L[oi + k] * L[oi + k]
        if not (s > 0.0) or not np.isfinite(s):
            return L, i
        L[oi + i] = np.sqrt(s)
    return L, -1


@njit(cache=True)
def solve(L, first, ptr, perm, b):
    """``x`` with ``A x = b`` for ``A = P^T L L^T P`` (``b`` (n, c), original order)."""
    n, nc = b.shape
    y = np.empty((n, nc))
    for i in range(n):
        for q in range(nc):
            y[i, q] = b[perm[i], q]
    for i in range(n):  # L y' = y
        fi = first[i]
        oi = ptr[i] - fi
        for q in range(nc):
            s = y[i, q]
            for k in range(fi, i):
                s -= L[oi + k] * y[k, q]
            y[i, q] = s / L[oi + i]
    for i in range(n - 1, -1, -1):  # L^T x' = y'
        fi = first[i]
        oi = ptr[i] - fi
        d = L[oi + i]
        for q in range(nc):
            xi = y[i, q] / d
            y[i, q] = xi
            for k in range(fi, i):
                y[k, q] -= L[oi + k] * xi
    x = np.empty((n, nc))
    for i in range(n):
        for q in range(nc):
            x[perm[i], q] = y[i, q]
    return x
