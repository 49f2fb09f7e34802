"""The shape tests of the automatic layout's simplification (:mod:`~layoutopt.layout.init.auto`).

Every quad an operation changes must be convex with corners of at most :data:`MAX_CORNER_ANGLE`
seen along its normal and face the surface at every corner, and every changed edge must project
onto the surface as one curve: its midpoint near the surface (:data:`MAX_SAG`) and, between
surface parts facing apart, no jump from one side of a thin feature to the other
(:data:`JUMP_COS`). Without these, cage edges cut through fingers or across an ear's rims and
their projected arcs cross. A repair's edge-length caps (:func:`over_caps`) are tested the same
way, per changed quad.
"""

from __future__ import annotations

import numpy as np

from layoutopt.layout.init._auto_kernels import interpolated_normals, misshapen_quads
from layoutopt.surface.mesh import TriMesh

#: Widest corner angle (degrees) a collapse, rotation or smoothing move may leave in a quad it
#: changes; wider ones, and reflex or folded corners, make the projected arcs cross.
MAX_CORNER_ANGLE = 160.0

#: Smallest cosine between a corner's surface normal and its quad's normal in a changed quad.
MIN_NORMAL_COS = -0.3

#: Tests of every edge an operation changes, whose projection onto the surface must be one
#: unambiguous curve: its midpoint at most ``MAX_SAG`` times its length from the surface (a
#: cylinder's chord passes at about 106 degrees of arc: a chord through a finger fails), and,
#: when its ends' normals have a cosine below ``SUSPECT_COS``, no two consecutive of
#: ``EDGE_SAMPLES`` points along it projecting to normals with a cosine below ``JUMP_COS``
#: (an edge across a feature thinner than it, between an ear's two rims).
MAX_SAG = 0.25
SUSPECT_COS = 0.5
EDGE_SAMPLES = 7
JUMP_COS = -0.2


class ShapeTests:
    """Closest points on one surface, and the shape tests of quads against it.

    Parameters
    ----------
    mesh : TriMesh
        The surface.
    """

    def __init__(self, mesh: TriMesh):
        import igl

        self.mesh = mesh
        self.tree = igl.AABB()
        self.tree.init(mesh.V, mesh.F)
        vn = np.zeros_like(mesh.V)
        for k in range(3):
            np.add.at(vn, mesh.F[:, k], mesh.face_normals_unnormalized)
        self.vertex_normals = vn / np.linalg.norm(vn, axis=1, keepdims=True)

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Closest surface points of points ``X`` (k, 3) and the surface normals there,
        interpolated from area-weighted vertex normals: on a sharp rim a face normal would
        belong to either side."""
        mesh = self.mesh
        _, face, C = self.tree.squared_distance(mesh.V, mesh.F, X.reshape(-1, 3))
        return C, interpolated_normals(mesh.V, mesh.F, self.vertex_normals, face, C)

    def misshapen(
        self, X: np.ndarray, N: np.ndarray, Q: np.ndarray, changed: np.ndarray
    ) -> np.ndarray:
        """Per quad of ``Q`` (q, 4) on vertices ``X`` (n, 3) with surface normals ``N`` (n, 3):
        a corner that is reflex or wider than :data:`MAX_CORNER_ANGLE`, or whose surface normal
        is against the quad's (:data:`MIN_NORMAL_COS`), or an edge at a vertex marked in
        ``changed`` (n,) bool whose straight segment does not follow the surface (see
        :meth:`strays`). Corner tests:
        :func:`~layoutopt.layout.init._auto_kernels.misshapen_quads`."""
        bad = misshapen_quads(X, N, Q, MAX_CORNER_ANGLE, MIN_NORMAL_COS)
        rows, cols = np.nonzero((changed[Q] | changed[np.roll(Q, -1, axis=1)]) & ~bad[:, None])
        if len(rows):
            A, B = Q[rows, cols], Q[rows, (cols + 1) % 4]
            bad[rows[self.strays(X[A], X[B], N[A], N[B])]] = True
        return bad

    def strays(self, A: np.ndarray, B: np.ndarray, NA: np.ndarray, NB: np.ndarray) -> np.ndarray:
        """Per segment ``A[i] B[i]`` (surface normals ``NA[i]``, ``NB[i]`` at its ends): whether
        the straight segment strays from the surface, so that the arc projected from it would be
        ambiguous. Its midpoint farther from the surface than :data:`MAX_SAG` times its length
        (a chord through a finger, or across a gap), or, where the ends' normals differ by more
        than ``arccos(`` :data:`SUSPECT_COS` ``)``, two consecutive of :data:`EDGE_SAMPLES`
        points along it whose closest surface points have normals with a cosine below
        :data:`JUMP_COS` (a jump between two sides of a thin feature; going around a rounded
        rim turns the normal gradually)."""
        mid = 0.5 * (A + B)
        C, _ = self.project(mid)
        out = np.linalg.norm(C - mid, axis=1) > MAX_SAG * np.linalg.norm(B - A, axis=1)
        check = np.flatnonzero(~out & (np.einsum("ij,ij->i", NA, NB) < SUSPECT_COS))
        if len(check):
            t = np.linspace(0.0, 1.0, EDGE_SAMPLES)[None, :, None]
            S = (1.0 - t) * A[check, None] + t * B[check, None]
            _, N = self.project(S.reshape(-1, 3))
            N = N.reshape(S.shape)
            out[check] = (np.einsum("ksj,ksj->ks", N[:, 1:], N[:, :-1]) < JUMP_COS).any(axis=1)
        return out


def over_caps(X: np.ndarray, Q: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """Per quad of ``Q`` (q, 4) on vertices ``X`` (n, 3): an edge longer than a repair's cap
    with its midpoint within that cap's reach. ``caps`` (c, 5) rows: centre (3), reach, the
    largest edge length allowed there."""
    A, B = X[Q], X[np.roll(Q, -1, axis=1)]
    mid, length = 0.5 * (A + B), np.linalg.norm(A - B, axis=2)
    d = np.linalg.norm(mid[:, :, None] - caps[None, None, :, :3], axis=3)
    return ((d <= caps[:, 3]) & (length[..., None] > caps[:, 4])).any(axis=(1, 2))
