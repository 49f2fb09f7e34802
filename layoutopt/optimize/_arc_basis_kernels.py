"""Numba kernels of :class:`layoutopt.optimize.arc_basis.ArcBasis`: the frame transports' last
product and the two products with ``B``, over a few hundred samples per iteration, where numpy's
``einsum`` spent most of its time in set-up (``docs/measurements.md``).

Each sum runs in the order of the ``einsum`` calls these kernels replace (their results are the
same bit for bit): an output starts at zero and gains its terms in turn, the transport's terms by
``i`` then ``j``; in :func:`apply` each corner's 2 x 2 product is summed first, then the two
corners' sums.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def transport(dst, R, src):
    """``(k, 2, 2)`` products ``dst[s] R[s] src[s]^T`` of ``dst, src (k, 2, 3)`` (frame rows)
    and ``R (k, 3, 3)``."""
    k = R.shape[0]
    out = np.zeros((k, 2, 2))
    for s in range(k):
        for a in range(2):
            for b in range(2):
                acc = 0.0
                for i in range(3):
                    for j in range(3):
                        acc += dst[s, a, i] * R[s, i, j] * src[s, b, j]
                out[s, a, b] = acc
    return out


@njit(cache=True)
def apply(T, sample, corner, e):
    """``B e (N, 2)`` for the samples ``sample (k,)``, their corners ``corner (k, 2)`` and the
    blended transports ``T (k, 2, 2, 2)``."""
    d = e.copy()
    for s in range(len(sample)):
        c0, c1 = corner[s, 0], corner[s, 1]
        for a in range(2):
            first = T[s, 0, a, 0] * e[c0, 0] + T[s, 0, a, 1] * e[c0, 1]
            last = T[s, 1, a, 0] * e[c1, 0] + T[s, 1, a, 1] * e[c1, 1]
            d[sample[s], a] += 0.0 + (first + last)
    return d


@njit(cache=True)
def transpose(T, sample, corner, g):
    """``B^T g (N, 2)``: each corner gains ``T[s, j]^T g[sample[s]]``, sample by sample."""
    out = g.copy()
    for s in range(len(sample)):
        g0, g1 = g[sample[s], 0], g[sample[s], 1]
        for j in range(2):
            for a in range(2):
                acc = 0.0
                acc += T[s, j, 0, a] * g0
                acc += T[s, j, 1, a] * g1
                out[corner[s, j], a] += acc
    return out
