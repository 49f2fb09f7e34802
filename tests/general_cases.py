"""Cages of general layouts (paper, Appendix B) shared by the tests of non-quad patches and
T-junctions: the cube cage fitted to a mesh, a turn that is no symmetry of the cube, and a bad
input, a cube with a two-corner patch (the procedural layouts themselves:
:mod:`layoutopt.layout.init.procedural`)."""

from __future__ import annotations

import numpy as np

from layoutopt.layout.init.procedural import cube_cage


def with_digon(Vc: np.ndarray, polys: list[list[int]], a: int, b: int, offset: float = 0.05):
    """Edge ``a b`` doubled into two arcs through samples on either side, with a two-corner
    patch (a digon) between them, appended last."""
    Vc = np.asarray(Vc, float)
    mid = 0.5 * (Vc[a] + Vc[b])
    out, extra = [], {}
    s1, s2 = len(Vc), len(Vc) + 1
    for poly in polys:
        poly = list(poly)
        n = len(poly)
        for j in range(n):
            if (poly[j], poly[(j + 1) % n]) in ((a, b), (b, a)):
                s = s1 if poly[j] == a else s2
                towards = Vc[poly].mean(axis=0) - mid
                extra[s] = mid + offset * towards / np.linalg.norm(towards)
                poly.insert(j + 1, s)
                break
        out.append(poly)
    return np.vstack([Vc, extra[s1], extra[s2]]), out + [[b, s1, a, s2]]


def cube(fit_to: np.ndarray, samples_per_arc: int = 0):
    """The cube cage fitted to a mesh's bounding box."""
    return cube_cage(k=1, samples_per_arc=samples_per_arc, fit_to=fit_to)


def rotation(degrees: float, axis=(0.3, 0.5, 0.8)) -> np.ndarray:
    """Rotation matrix about ``axis`` (no symmetry axis of the cube)."""
    u = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    t = np.radians(degrees)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K
