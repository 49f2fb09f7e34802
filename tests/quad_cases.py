"""Quad meshes shared by the quad-mesh, layout-from-quads and chord tests.

Procedural grids with known structure (a subdivided cube, a torus grid, a helical torus grid)
and small QuadriFlow meshes of built-in shapes (made once per session).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from layoutopt.layout.init import quadriflow_cage
from layoutopt.surface.shapes import builtin, cube_grid


def cube_quads(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The cube ``[0, n]^3`` with ``n x n`` quads per side, counter-clockwise from outside.

    Vertex ids are :func:`layoutopt.surface.shapes.cube_grid`'s; the 8 cube corners have
    valence 3, all other vertices valence 4.
    """
    L, ids = cube_grid(n)
    Q = np.concatenate(
        [
            np.stack([s[:-1, :-1], s[1:, :-1], s[1:, 1:], s[:-1, 1:]], axis=-1).reshape(-1, 4)
            for s in ids
        ]
    )
    return L.astype(np.float64), Q


def torus_quads(N: int, M: int, R: float = 1.0, r: float = 0.4) -> tuple[np.ndarray, np.ndarray]:
    """``N x M`` quad grid on a torus; vertex ``(i, j)`` has id ``i M + j``, ``i`` around z.

    Quad ``(i, j)`` is ``(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)`` (indices mod N, M),
    counter-clockwise seen from outside; edges ``(i, j) - (i + 1, j)`` are "u edges".
    """
    i, j = np.meshgrid(np.arange(N), np.arange(M), indexing="ij")
    ids = np.arange(N * M).reshape(N, M)
    Q = np.stack(
        [ids[i, j], ids[(i + 1) % N, j], ids[(i + 1) % N, (j + 1) % M], ids[i, (j + 1) % M]],
        axis=-1,
    ).reshape(-1, 4)
    u, w = 2 * np.pi * i / N, 2 * np.pi * j / M
    rho = R + r * np.cos(w)
    V = np.stack([rho * np.cos(u), rho * np.sin(u), r * np.sin(w)], axis=-1).reshape(-1, 3)
    return V, Q


def helical_torus_quads(N: int, M: int) -> tuple[np.ndarray, np.ndarray]:
    """A torus grid whose rows are glued with a shift: vertex ``k`` neighbours ``k +- 1`` and
    ``k +- N`` (mod ``N M``), so the straight loop ``0, 1, 2, ...`` passes every vertex."""
    K = N * M
    k = np.arange(K)
    Q = np.stack([k, (k + 1) % K, (k + 1 + N) % K, (k + N) % K], axis=1)
    t = 2 * np.pi * k / K
    V = np.stack([np.cos(t), np.sin(t), np.cos(t * N)], axis=1)
    return V, Q


def quadriflow_quads(shape: str, quads: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A QuadriFlow quad mesh of a built-in shape with about ``quads`` quads (the project's
    call, :func:`layoutopt.layout.init.quadriflow_cage`: closed, oriented, genus kept)."""
    V, Q = _quadriflow_quads(shape, quads, seed)
    return V.copy(), Q.copy()


@cache
def _quadriflow_quads(shape: str, quads: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    V, F = builtin(shape, faces=3000) if shape == "genus2" else builtin(shape)
    Vq, polys = quadriflow_cage(V, F, quads, seed=seed, name=shape)
    return Vq, np.array(polys, dtype=np.int64)


#: QuadriFlow cases of the tests: (shape, quads, genus).
QUADRIFLOW_CASES = [("rounded_cube", 200, 0), ("genus2", 200, 2), ("torus", 150, 1)]
