"""Taubin smoothing of a mesh's vertex positions, connectivity kept (issue 23, heavy noise).

The smoothed copy has the same faces in the same order, so an embedding (nodes as face and
barycentric coordinates, sleeves as face walks) means the same thing on both meshes: moving it
from one to the other is an identity on its combinatorial data, only the geodesics inside the
sleeves are shortened anew on the other geometry.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from layoutopt.surface.mesh import TriMesh

#: Taubin's two factors (Taubin 1995, "A signal processing approach to fair surface design"):
#: a shrinking step ``lam`` and an inflating step ``mu``, ``mu < -lam``, so that a round removes
#: high frequencies without shrinking the surface.
TAUBIN_LAMBDA = 0.5
TAUBIN_MU = -0.53


def taubin_smoothed(
    mesh: TriMesh, rounds: int, lam: float = TAUBIN_LAMBDA, mu: float = TAUBIN_MU
) -> TriMesh:
    """``mesh`` after ``rounds`` rounds of Taubin smoothing with the uniform Laplacian.

    The uniform (umbrella) Laplacian has no cotangent weights, so the obtuse triangles of a
    noisy surface do not disturb it. Boundary vertices stay in place. The result has
    ``mesh``'s faces, split and transform (it is in ``mesh``'s frame), its name with
    ``" smoothed"`` appended.

    Parameters
    ----------
    mesh : TriMesh
        Closed, or with boundary loops (then smoothed with its boundary vertices fixed).
    rounds : int
        Rounds of one ``lam`` and one ``mu`` step each; 0 returns a copy.
    """
    V, F = mesh.V.copy(), mesh.F
    n = len(V)
    i = F[:, [0, 1, 2, 1, 2, 0]].T.ravel()
    j = F[:, [1, 2, 0, 0, 1, 2]].T.ravel()
    A = sp.csr_matrix((np.ones(len(i)), (i, j)), shape=(n, n))
    A.data[:] = 1.0  # each edge once, however many faces share it
    W = sp.diags(1.0 / np.asarray(A.sum(axis=1)).ravel()) @ A
    free = ~mesh.is_boundary_vertex[:, None] if mesh.boundary_loops else True
    for _ in range(rounds):
        for f in (lam, mu):
            V = V + np.where(free, f * (W @ V - V), 0.0)
    return TriMesh(V, F, name=f"{mesh.name} smoothed", transform=mesh.transform, split=mesh.split)
