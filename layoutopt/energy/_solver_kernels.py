"""Numba kernels of :class:`layoutopt.energy.sparse_solver.EnvelopeCholesky`: a Cholesky
factorization ``A = L L^T`` of a symmetric positive definite matrix stored by its envelope
(profile) and the two triangular solves.

Row ``i`` of ``L`` holds the columns ``first[i] .. i`` at ``L[ptr[i] - first[i] + j]``; the
envelope of a row is where its fill can go, so no other storage is needed. With a bandwidth-
reducing ordering (reverse Cuthill-McKee) the envelope of the patch Laplacians is a few dozen
entries per row, and the factorization costs a few hundred thousand multiply-adds, far less than
the ordering and bookkeeping of a general sparse LU.

A block-diagonal matrix (one block per patch: the patches' systems are independent, paper
Section 5.1) keeps its blocks apart under the ordering, and the blocks are factored and solved in
parallel (numba's ``prange``, as many threads as ``--threads``). Inside a block every loop runs in
a fixed order, and no sum crosses blocks, so results are bitwise reproducible and do not depend on
the thread count.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True)
def profile(r, c, n):
    """Leftmost column of each row's lower triangle of a pattern given by its (permuted) entry
    rows ``r`` and columns ``c`` (``(n,)``; ``n`` for a row without a diagonal entry: the caller
    checks ``first <= arange(n)``)."""
    first = np.full(n, n, np.int64)
    has_diag = np.zeros(n, np.bool_)
    for k in range(len(r)):
        if c[k] <= r[k]:
            if c[k] < first[r[k]]:
                first[r[k]] = c[k]
            if c[k] == r[k]:
                has_diag[r[k]] = True
    for i in range(n):
        if not has_diag[i]:
            first[i] = n
    return first


@njit(cache=True)
def envelope(r, c, first, keep):
    """Envelope storage of the rows ``keep`` (``(n,)`` bool) of the lower triangle.

    Returns
    -------
    ptr : (n + 1,) int64
        Start of each row in the storage (rows not kept take none).
    lower, pos : (m,) int64
        The kept rows' entries on or below the diagonal and their place in the storage.
    """
    n = len(first)
    ptr = np.zeros(n + 1, np.int64)
    for i in range(n):
        ptr[i + 1] = ptr[i] + (i - first[i] + 1 if keep[i] else 0)
    m = 0
    for k in range(len(r)):
        if c[k] <= r[k] and keep[r[k]]:
            m += 1
    lower = np.empty(m, np.int64)
    pos = np.empty(m, np.int64)
    t = 0
    for k in range(len(r)):
        if c[k] <= r[k] and keep[r[k]]:
            lower[t] = k
            pos[t] = ptr[r[k]] + c[k] - first[r[k]]
            t += 1
    return ptr, lower, pos


@njit(cache=True)
def blocks(first):
    """Starts of the diagonal blocks of an envelope: row ``i`` starts a block when no row from
    ``i`` on reaches left of it (``(b + 1,)``, the last entry ``n``)."""
    n = len(first)
    starts = [n]
    reach = n
    for i in range(n - 1, -1, -1):
        if first[i] < reach:
            reach = first[i]
        if reach >= i:
            starts.append(i)
    out = np.empty(len(starts), np.int64)
    for t in range(len(starts)):
        out[t] = starts[len(starts) - 1 - t]
    return out


@njit(cache=True)
def block_work(first, start):
    """Factorization work (multiply-adds, about) of each block between ``start[b]`` and
    ``start[b + 1]``."""
    work = np.zeros(len(start) - 1)
    for b in range(len(start) - 1):
        for i in range(start[b], start[b + 1]):
            w = i - first[i] + 1
            work[b] += 0.5 * w * w
    return work


@njit(cache=True, inline="always")
def _cholesky_block(L, first, ptr, lo, hi):
    """Factor the rows ``lo .. hi - 1`` of one block in place; the row of the first pivot that is
    not positive (or not finite), ``len(first)`` when there is none."""
    for i in range(lo, hi):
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
            return i
        L[oi + i] = np.sqrt(s)
    return len(first)


@njit(cache=True)
def _scatter_lower(values, lower, pos, n_envelope):
    """The envelope storage with the pattern's lower-triangle values in place, zeros elsewhere."""
    L = np.zeros(n_envelope)
    for t in range(len(lower)):
        L[pos[t]] = values[lower[t]]
    return L


@njit(cache=True, parallel=True, nogil=True)
def cholesky(values, lower, pos, first, ptr, block_lo, block_hi):
    """``L`` in envelope storage from the pattern's values; the row of the first pivot that is not
    positive (or not finite), ``-1`` when the factorization succeeded.

    The blocks of rows ``block_lo[b] .. block_hi[b] - 1`` (:func:`blocks`) are independent and factored in
    parallel; inside a block the order is fixed, so ``L`` is the same bit for bit whatever the
    thread count (and the same as :func:`cholesky_serial`'s)."""
    n = len(first)
    L = _scatter_lower(values, lower, pos, ptr[n])
    nb = len(block_lo)
    bad = np.full(nb, n, np.int64)
    for b in prange(nb):
        bad[b] = _cholesky_block(L, first, ptr, block_lo[b], block_hi[b])
    worst = bad.min() if nb > 0 else n
    return L, (worst if worst < n else -1)


@njit(cache=True, nogil=True)
def cholesky_serial(values, lower, pos, first, ptr, block_lo, block_hi):
    """:func:`cholesky` block after block in the calling thread: at one thread, a parallel
    launch costs more than the small blocks' work."""
    n = len(first)
    L = _scatter_lower(values, lower, pos, ptr[n])
    worst = n
    for b in range(len(block_lo)):
        worst = min(worst, _cholesky_block(L, first, ptr, block_lo[b], block_hi[b]))
    return L, (worst if worst < n else -1)


@njit(cache=True, inline="always")
def _solve_block(L, first, ptr, perm, lo, hi, b, x):
    """Rows ``perm[lo:hi]`` of ``x`` from those of ``b`` (``(n, c)``) for one block."""
    nc = b.shape[1]
    y = np.empty((hi - lo, nc))
    for i in range(lo, hi):
        for q in range(nc):
            y[i - lo, q] = b[perm[i], q]
    for i in range(lo, hi):  # L y' = y
        fi = first[i]
        oi = ptr[i] - fi
        for q in range(nc):
            s = y[i - lo, q]
            for k in range(fi, i):
                s -= L[oi + k] * y[k - lo, q]
            y[i - lo, q] = s / L[oi + i]
    for i in range(hi - 1, lo - 1, -1):  # L^T x' = y'
        fi = first[i]
        oi = ptr[i] - fi
        d = L[oi + i]
        for q in range(nc):
            xi = y[i - lo, q] / d
            y[i - lo, q] = xi
            for k in range(fi, i):
                y[k - lo, q] -= L[oi + k] * xi
    for i in range(lo, hi):
        for q in range(nc):
            x[perm[i], q] = y[i - lo, q]


@njit(cache=True, parallel=True, nogil=True)
def solve(L, first, ptr, perm, block_lo, block_hi, b):
    """``x`` with ``A x = b`` for ``A = P^T L L^T P`` (``b`` (n, c), original order) on the blocks
    ``block_lo .. block_hi`` of :func:`cholesky`, block by block in parallel (each block's order fixed); the
    rows of other blocks are left undefined."""
    x = np.empty(b.shape)
    for blk in prange(len(block_lo)):
        _solve_block(L, first, ptr, perm, block_lo[blk], block_hi[blk], b, x)
    return x


@njit(cache=True, nogil=True)
def solve_serial(L, first, ptr, perm, block_lo, block_hi, b):
    """:func:`solve` block after block in the calling thread (see :func:`cholesky_serial`)."""
    x = np.empty(b.shape)
    for blk in range(len(block_lo)):
        _solve_block(L, first, ptr, perm, block_lo[blk], block_hi[blk], b, x)
    return x


@njit(cache=True)
def value_gradient(lam, x, rows, cols):
    """``-sum_c lam[rows[k], c] x[cols[k], c]`` per pattern entry ``k`` (``lam``, ``x``: ``(n, c)``,
    ``c >= 1``), the columns summed left to right: the gradient of the matrix values in the
    backward pass of a solve (:mod:`layoutopt.energy.sparse_solver`)."""
    nc = lam.shape[1]
    out = np.empty(len(rows))
    for k in range(len(rows)):
        r, c = rows[k], cols[k]
        s = lam[r, 0] * x[c, 0]
        for q in range(1, nc):
            s += lam[r, q] * x[c, q]
        out[k] = -s
    return out
