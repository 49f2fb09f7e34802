"""Numba kernel of :class:`layoutopt.correspond.map.PatchCoordinates`: point location in the
uv triangles of a grid cell."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def locate_in_cells(st, key, start, tri, uv):
    """For each query ``st[i]`` (2,), the triangle among ``tri[start[key[i]]:start[key[i] + 1]]``
    that contains it (the first found), else the one whose smallest barycentric coordinate is
    largest; and the barycentric coordinates of ``st[i]`` in it, clipped to ``[0, 1]`` and
    renormalized. Returns ``(face (k,) int64, bary (k, 3) float64)``; face ``-1`` for a query
    whose cell is empty."""
    k = st.shape[0]
    face = np.full(k, -1, np.int64)
    bary = np.zeros((k, 3))
    for i in range(k):
        x, y = st[i, 0], st[i, 1]
        best = -np.inf
        for j in range(start[key[i]], start[key[i] + 1]):
            t = tri[j]
            x0, y0 = uv[t, 0, 0], uv[t, 0, 1]
            e1x, e1y = uv[t, 1, 0] - x0, uv[t, 1, 1] - y0
            e2x, e2y = uv[t, 2, 0] - x0, uv[t, 2, 1] - y0
            det = e1x * e2y - e1y * e2x
            if det == 0.0:
                continue
            dx, dy = x - x0, y - y0
            b1 = (dx * e2y - dy * e2x) / det
            b2 = (e1x * dy - e1y * dx) / det
            b0 = 1.0 - b1 - b2
            score = min(b0, min(b1, b2))
            if score > best:
                best = score
                face[i] = t
                bary[i, 0], bary[i, 1], bary[i, 2] = b0, b1, b2
                if score >= 0.0:
                    break
        if face[i] >= 0:
            s = 0.0
            for c in range(3):
                bary[i, c] = max(bary[i, c], 0.0)
                s += bary[i, c]
            for c in range(3):
                bary[i, c] /= s
    return face, bary
