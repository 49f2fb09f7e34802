"""Collapse costs of the automatic layout's simplification (:mod:`~layoutopt.layout.init.auto`).

The cheapest candidate goes first. The cost is the length of what disappears (the diagonal, or
sqrt 2 times the ring's mean width), so the smallest quads go first and sizes stay uniform, times
factors for the regularity of the result (the change of ``sum |valence - 4|`` over the vertices
involved, the edge-length ratio of the quads around the merged vertices) and for the deviation it
brings (:class:`CostWeights`). The functions here leave the deviation factor out: what they
return is a lower bound of the full cost, by which candidates are queued and completed when they
come up (lazy greedy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.layout.init.quadops import EditableQuadMesh


@dataclass
class CostWeights:
    """Weights of the collapse cost ``length * irregularity * aspect * deviation``.

    Attributes
    ----------
    irregularity : float
        Factor ``max(floor, 1 + irregularity * dI)`` with ``dI`` the change of
        ``sum |valence - 4|`` over the vertices involved.
    floor : float
        Smallest irregularity factor.
    aspect : float
        Factor ``1 + aspect * log(r)`` with ``r`` the largest edge-length ratio (longest over
        shortest edge) of the quads around the merged vertices afterwards.
    deviation : float
        Factor ``1 + deviation * (d / bound)^2`` with ``d`` the largest surface-to-cage
        distance of the vertices whose distance the collapse changes.
    """

    irregularity: float = 0.25
    floor: float = 0.2
    aspect: float = 1.0
    deviation: float = 1.0


def irregularity(valence: np.ndarray) -> np.ndarray:
    """Irregularity ``|valence - 4|``; a valence-2 vertex is dissolved, so it counts as none."""
    return np.where(valence == 2, 0, np.abs(valence - 4))


def diagonal_costs(em: EditableQuadMesh, ops: list[tuple], w: CostWeights) -> np.ndarray:
    """Costs of the diagonal collapses ``ops`` (``("diag", quad, k)``: corners ``k`` and
    ``k + 2`` merge) without their deviation factor: diagonal length x irregularity factor x
    aspect factor, vectorized. Returns (len(ops),) float64."""
    n = len(ops)
    abcd = np.empty((n, 4), np.int64)
    around: list[list[int]] = []
    for i, (_, f, k) in enumerate(ops):
        q = em.quads[f]
        abcd[i] = q[k:] + q[:k]
        around.append(sorted((em.vf[q[k]] | em.vf[q[(k + 2) % 4]]) - {f}))
    val = np.array([len(em.vf[v]) for v in abcd.ravel().tolist()]).reshape(n, 4)
    va, vb, vc, vd = val.T
    dI = (
        irregularity(va + vc - 2)
        + irregularity(vb - 1)
        + irregularity(vd - 1)
        - irregularity(val).sum(axis=1)
    )
    X = em.X
    length = np.linalg.norm(X[abcd[:, 0]] - X[abcd[:, 2]], axis=1)
    width = max(len(g) for g in around)
    G = np.array([g + [g[0]] * (width - len(g)) for g in around])  # (n, width)
    V4 = np.array([em.quads[g] for g in G.ravel().tolist()]).reshape(n, width, 4)
    merged = (V4 == abcd[:, 0, None, None]) | (V4 == abcd[:, 2, None, None])
    mid = 0.5 * (X[abcd[:, 0]] + X[abcd[:, 2]])
    C = np.where(merged[..., None], mid[:, None, None, :], X[V4])
    e = np.linalg.norm(C - np.roll(C, 1, axis=2), axis=3)
    ratio = e.max(axis=2) / np.maximum(e.min(axis=2), 1e-300)
    aspect = np.log(ratio.max(axis=1))
    return length * np.maximum(w.floor, 1.0 + w.irregularity * dI) * (1.0 + w.aspect * aspect)


def chord_cost(em: EditableQuadMesh, ring: tuple, w: CostWeights) -> float:
    """The same for the polychord collapse of ``ring`` (``(quad, edge)`` pairs): sqrt 2 times
    its mean width stands for the length."""
    pairs = [(em.quads[g][e], em.quads[g][(e + 1) % 4]) for g, e in ring]
    vu = np.array([len(em.vf[u]) for u, _ in pairs])
    vv = np.array([len(em.vf[v]) for _, v in pairs])
    dI = int((irregularity(vu + vv - 4) - irregularity(vu) - irregularity(vv)).sum())
    U, W = em.X[[u for u, _ in pairs]], em.X[[v for _, v in pairs]]
    length = np.sqrt(2.0) * float(np.linalg.norm(U - W, axis=1).mean())
    gone = {g for g, _ in ring}
    mids = {}
    around = set()
    for (u, v), m in zip(pairs, 0.5 * (U + W)):
        mids[u] = mids[v] = m
        around |= em.vf[u] | em.vf[v]
    worst = 1.0
    for g in around - gone:
        C = np.array([mids.get(x, em.X[x]) for x in em.quads[g]])
        e = np.linalg.norm(C - np.roll(C, 1, axis=0), axis=1)
        worst = max(worst, e.max() / max(e.min(), 1e-300))
    return length * max(w.floor, 1.0 + w.irregularity * dI) * (1.0 + w.aspect * np.log(worst))
