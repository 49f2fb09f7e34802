"""Numba kernel of the tracer (:mod:`layoutopt.embedding.trace`): straightest geodesics from surface
points along tangent vectors, with parallel transport across edges (paper, Section 6)."""

from __future__ import annotations

import numpy as np
from numba import njit

from layoutopt.embedding._geodesic_common import cross2, grow1


# ---------------------------------------------------------------------------- tracing
@njit(cache=True)
def trace_batch(face, bary, vec, F, FF, FFi, V2, delta, max_steps):
    """Straightest geodesics from surface points along tangent vectors (face frames).

    The state is (face, barycentric coordinates, unit direction in the face frame). In each face
    the exit edge is the one whose opposite barycentric coordinate reaches zero first; crossing
    it, the point's coordinates are copied to the neighbour (exact: the crossing parameter on
    the shared edge) and the direction is rotated by the rigid motion that unfolds the neighbour
    onto the face, i.e. parallel transport of the discrete Levi-Civita connection. A crossing
    closer than ``delta`` (edge parameter) to a vertex is moved to ``delta``: a deterministic
    perturbation that decides on which side of the vertex the curve continues.

    Returns ``end_face (k,)``, ``end_bary (k, 3)`` (not yet pushed inside), ``end_vec (k, 2)``,
    the visited faces as CSR ``(walk, offsets)``, and ``stop (k,)``: 0 finished, 1 stopped at the
    boundary, 2 ``max_steps`` reached.
    """
    k = len(face)
    end_face = np.empty(k, np.int64)
    end_bary = np.empty((k, 3))
    end_vec = np.empty((k, 2))
    stop = np.zeros(k, np.int64)
    off = np.zeros(k + 1, np.int64)
    walk = np.empty(max(16, 4 * k), np.int64)
    nw = 0
    lam = np.empty(3)
    mu = np.empty(3)
    for q in range(k):
        f = face[q]
        for c in range(3):
            lam[c] = bary[q, c]
        L = np.sqrt(vec[q, 0] ** 2 + vec[q, 1] ** 2)
        if nw + 1 > len(walk):
            walk = grow1(walk, 2 * len(walk))
        walk[nw] = f
        nw += 1
        if L == 0.0:
            end_face[q] = f
            end_bary[q] = lam
            end_vec[q, 0] = vec[q, 0]
            end_vec[q, 1] = vec[q, 1]
            off[q + 1] = nw
            continue
        dx, dy = vec[q, 0] / L, vec[q, 1] / L
        entry = -1  # corner opposite the entry edge (excluded as exit)
        remaining = L
        steps = 0
        while True:
            # barycentric rates: d lambda_c / ds = cross(c_{c+2} - c_{c+1}, d) / (2 area)
            x0, y0 = V2[f, 0, 0], V2[f, 0, 1]
            x1, y1 = V2[f, 1, 0], V2[f, 1, 1]
            x2, y2 = V2[f, 2, 0], V2[f, 2, 1]
            A2x = cross2(x1 - x0, y1 - y0, x2 - x0, y2 - y0)
            mu[0] = cross2(x2 - x1, y2 - y1, dx, dy) / A2x
            mu[1] = cross2(x0 - x2, y0 - y2, dx, dy) / A2x
            mu[2] = -mu[0] - mu[1]
            best = np.inf
            cj = -1
            for c in range(3):
                if c != entry and mu[c] < 0.0:
                    tau = max(lam[c], 0.0) / -mu[c]
                    if tau < best:
                        best = tau
                        cj = c
            if cj < 0 or remaining <= best:
                for c in range(3):
                    lam[c] += remaining * mu[c]
                break
            for c in range(3):
                lam[c] += best * mu[c]
            remaining -= best
            le = (cj + 1) % 3  # the local edge opposite corner cj runs le -> le+1
            le1 = (le + 1) % 3
            wsum = lam[le] + lam[le1]
            sp = lam[le1] / wsum if wsum > 0.0 else 0.5
            if sp < delta:
                sp = delta
            elif sp > 1.0 - delta:
                sp = 1.0 - delta
            g = FF[f, le]
            if g < 0:
                lam[cj] = 0.0
                lam[le] = 1.0 - sp
                lam[le1] = sp
                stop[q] = 1
                break
            lg = FFi[f, le]
            g1, g2 = (lg + 1) % 3, (lg + 2) % 3
            # rotation taking f's edge direction (le -> le1) to g's copy (g1 -> lg)
            ux, uy = V2[f, le1, 0] - V2[f, le, 0], V2[f, le1, 1] - V2[f, le, 1]
            vx, vy = V2[g, lg, 0] - V2[g, g1, 0], V2[g, lg, 1] - V2[g, g1, 1]
            nn = np.sqrt((ux * ux + uy * uy) * (vx * vx + vy * vy))
            c_ = (ux * vx + uy * vy) / nn
            s_ = (ux * vy - uy * vx) / nn
            dx, dy = c_ * dx - s_ * dy, s_ * dx + c_ * dy
            lam[lg] = sp
            lam[g1] = 1.0 - sp
            lam[g2] = 0.0
            entry = g2
            f = g
            if nw + 1 > len(walk):
                walk = grow1(walk, 2 * len(walk))
            walk[nw] = f
            nw += 1
            steps += 1
            if steps >= max_steps:
                stop[q] = 2
                break
        end_face[q] = f
        for c in range(3):
            end_bary[q, c] = lam[c]
        end_vec[q, 0] = dx * L
        end_vec[q, 1] = dy * L
        off[q + 1] = nw
    return end_face, end_bary, end_vec, walk[:nw], off, stop
