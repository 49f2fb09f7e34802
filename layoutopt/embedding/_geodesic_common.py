"""Data layout and small helpers shared by the geodesic kernels (flat arrays, no Python objects):
path shortening (:mod:`layoutopt.embedding._shorten_kernels`), sleeve search
(:mod:`layoutopt.embedding._search_kernels`) and tracing (:mod:`layoutopt.embedding._trace_kernels`).

The public wrappers live in :mod:`layoutopt.embedding.geodesic` and :mod:`layoutopt.embedding.trace`; the conventions
(local edges, ``FF``/``FFi``, ``V2`` face frames) are those of :mod:`layoutopt.surface.mesh`.

A sleeve of ``k + 1`` faces has ``k`` *portals* (the shared edges). Unfolded into the plane of its
first face, portal ``i`` has a left end ``L_i`` and a right end ``R_i`` seen by a traveller going
from ``faces[0]`` to ``faces[-1]``; consecutive portals share exactly one end. The left (right)
chain of the strip is numbered by *slots*: a slot is a maximal run of portals with the same left
(right) end, i.e. one visit of the strip to a mesh vertex. A bend of the shortest path is
identified by its side (1 left, 2 right) and slot, never by the vertex id, because a strip may
visit one vertex several times.

Data are packed into few 2D arrays (column layouts below), because every array a numba function
handles costs atomic reference-count updates: with a dozen separate work arrays they dominated the
per-segment time (``docs/measurements.md``).

* mesh ``MI (m, 12) int64``: ``F``, ``FF``, ``FFi``, ``FE``; ``MF (m, 9) float64``: ``V2``
  (corner ``c`` at columns ``2c, 2c+1``), corner angles; ``VD (n, 3) float64``: total angle,
  boundary flag, valence;
* work ``WF (cap, 10) float64``: the unfolded corners of face ``i`` (as ``MF``'s ``V2``), then
  ``Lx, Ly, Rx, Ry`` of portal ``i``; ``WI (cap, 10) int64``: portal local edge, ``Lv, Rv``, left and
  right slot, then per bend ``j`` its side and portal, its run of portals ``s, e``, re-route marks;
* output ``OF (K, 9) float64``: ``t``, ``E2`` (4), ``P`` (2), ``Q`` (2); ``OI (K, 4) int64``: edge,
  vertex, ``from_a``, ``to_b``; ``SF (S, 13) float64``: ``A2`` (6), ``B2`` (6), length.
"""

from __future__ import annotations

import numpy as np
from numba import njit

SIDE_A = 0
SIDE_LEFT = 1
SIDE_RIGHT = 2
SIDE_B = 3

STATUS_OK = 0
STATUS_MAX_ROUNDS = 1
STATUS_NOT_ADJACENT = 2
STATUS_WALK_FAILED = 3

# column layouts (see the module docstring)
MI_F, MI_FF, MI_FFI, MI_FE = 0, 3, 6, 9
MF_CA = 6
VD_THETA, VD_BOUNDARY, VD_VALENCE = 0, 1, 2
WF_LX, WF_LY, WF_RX, WF_RY = 6, 7, 8, 9
WI_PLE, WI_LV, WI_RV, WI_LSLOT, WI_RSLOT = 0, 1, 2, 3, 4
WI_PSIDE, WI_PPORT, WI_RUNS, WI_RUNE, WI_FLIP = 5, 6, 7, 8, 9
OF_T, OF_E2, OF_P, OF_Q = 0, 1, 5, 7
OI_EDGE, OI_VERTEX, OI_FROM_A, OI_TO_B = 0, 1, 2, 3


def pack_mesh(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(MI, MF, VD)`` of a :class:`~layoutopt.surface.mesh.TriMesh` (layouts in the module docstring)."""
    MI = np.ascontiguousarray(np.concatenate([mesh.F, mesh.FF, mesh.FFi, mesh.FE], axis=1))
    MF = np.ascontiguousarray(
        np.concatenate([mesh.V2.reshape(-1, 6), mesh.corner_angles], axis=1), dtype=np.float64
    )
    valence = np.bincount(mesh.F.ravel(), minlength=mesh.num_vertices)
    VD = np.stack([mesh.angle_sums, mesh.is_boundary_vertex.astype(np.float64), valence], axis=1)
    return MI, MF, np.ascontiguousarray(VD, dtype=np.float64)


@njit(cache=True)
def cross2(ax, ay, bx, by):
    return ax * by - ay * bx


@njit(cache=True)
def angle2(ax, ay, bx, by):
    """Unsigned angle in [0, pi] between two plane vectors."""
    return np.arctan2(abs(ax * by - ay * bx), ax * bx + ay * by)


@njit(cache=True)
def grow1(a, n):
    """Copy of the 1D array ``a`` with room for ``n`` entries."""
    out = np.empty(n, a.dtype)
    out[: len(a)] = a
    return out


@njit(cache=True)
def grow_rows(a, n):
    """Copy of the nD array ``a`` with room for ``n`` rows."""
    out = np.empty((n,) + a.shape[1:], a.dtype)
    out[: len(a)] = a
    return out


@njit(cache=True)
def corner_of(MI, f, v):
    for c in range(3):
        if MI[f, c] == v:
            return c
    return -1
