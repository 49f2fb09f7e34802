"""Isotropic remeshing with pymeshlab, guarded against topology changes.

:func:`isotropic_remesh` takes and returns ``(V, F)`` arrays in the conventions of
:mod:`layoutopt.surface.mesh` and checks that the number of connected components, the genus and
the number of boundary loops of the result equal those of the input: remeshing a thin part or a
small handle away would silently change which layouts fit the surface, so it raises
:class:`~layoutopt.errors.MeshError` instead.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from layoutopt.errors import MeshError
from layoutopt.surface.mesh import TriMesh

#: Relative face-count error above which :func:`isotropic_remesh` retries with a corrected length.
FACE_COUNT_TOLERANCE = 0.05

#: Attempts of :func:`isotropic_remesh` to land near a requested face count.
MAX_ATTEMPTS = 3


def topology(V: np.ndarray, F: np.ndarray) -> dict[str, int]:
    """Connected components, Euler characteristic, boundary loops and genus of a triangle mesh.

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int

    Returns
    -------
    dict
        ``components``, ``euler``, ``boundary_loops`` and ``genus`` (summed over components:
        ``chi = 2 c - 2 g - b``).
    """
    F = np.asarray(F, dtype=np.int64)
    mesh = TriMesh(V, F, validate=False)
    n = len(mesh.V)
    used = np.unique(F)
    E = mesh.E
    A = sp.coo_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    _, label = connected_components(A, directed=False)
    components = len(np.unique(label[used]))
    # Unused vertices would count in V - E + F; the mesh conventions forbid them, so skip them.
    chi = len(used) - mesh.num_edges + mesh.num_faces
    b = mesh.boundary_loops
    return {
        "components": components,
        "euler": chi,
        "boundary_loops": b,
        "genus": (2 * components - chi - b) // 2,
    }


def isotropic_remesh(
    V: np.ndarray,
    F: np.ndarray,
    target_length: float | None = None,
    target_faces: int | None = None,
    iterations: int = 6,
    feature_angle: float = 30.0,
    name: str = "mesh",
) -> tuple[np.ndarray, np.ndarray]:
    """Isotropic explicit remeshing (pymeshlab) to an edge length or a face count.

    Parameters
    ----------
    V : (n, 3) array of float
        Vertex positions.
    F : (m, 3) array of int
        Triangles, consistently oriented.
    target_length : float, optional
        Target edge length in the units of ``V``.
    target_faces : int, optional
        Target number of faces, used when ``target_length`` is not given. The length is estimated
        from the area (an equilateral triangle of side ``l`` has area ``sqrt(3)/4 l^2``) and
        corrected up to :data:`MAX_ATTEMPTS` times until the count is within
        :data:`FACE_COUNT_TOLERANCE`; the closest result is returned.
    iterations : int
        Remeshing iterations (split, collapse, flip, smooth, reproject) per attempt.
    feature_angle : float
        Dihedral angle in degrees above which edges are kept as features.
    name : str
        Shown in error messages.

    Returns
    -------
    V : (n', 3) float64
    F : (m', 3) int64
        Oriented like the input, no unused vertices.

    Raises
    ------
    MeshError
        Neither or both targets given, a non-positive target, or the remeshed surface has a
        different number of components, genus or boundary loops than the input.

    Examples
    --------
    >>> V2, F2 = isotropic_remesh(V, F, target_faces=6000)
    """
    if (target_length is None) == (target_faces is None):
        raise MeshError(f"{name}: give exactly one of target_length and target_faces")
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    before = topology(V, F)
    if target_length is not None:
        if not target_length > 0:
            raise MeshError(f"{name}: target edge length must be positive, got {target_length}")
        Vr, Fr = _remesh_once(V, F, float(target_length), iterations, feature_angle)
    else:
        if target_faces < 4:
            raise MeshError(f"{name}: target face count must be at least 4, got {target_faces}")
        area = TriMesh(V, F, validate=False).total_area
        length = np.sqrt(4.0 * area / (np.sqrt(3.0) * target_faces))
        best = None
        for _ in range(MAX_ATTEMPTS):
            Vr, Fr = _remesh_once(V, F, length, iterations, feature_angle)
            err = abs(len(Fr) - target_faces) / target_faces
            if best is None or err < best[0]:
                best = (err, Vr, Fr)
            if err <= FACE_COUNT_TOLERANCE:
                break
            # The face count scales like 1 / length^2.
            length *= np.sqrt(len(Fr) / target_faces)
        _, Vr, Fr = best
    _check_same_topology(before, Vr, Fr, name, "isotropic remeshing")
    return Vr, Fr


def _meshset(V: np.ndarray, F: np.ndarray):
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    return ms


def _arrays(ms) -> tuple[np.ndarray, np.ndarray]:
    m = ms.current_mesh()
    V = np.ascontiguousarray(m.vertex_matrix(), dtype=np.float64)
    F = np.ascontiguousarray(m.face_matrix(), dtype=np.int64)
    return V, F


def _remesh_once(
    V: np.ndarray, F: np.ndarray, length: float, iterations: int, feature_angle: float
) -> tuple[np.ndarray, np.ndarray]:
    import pymeshlab

    ms = _meshset(V, F)
    ms.meshing_isotropic_explicit_remeshing(
        targetlen=pymeshlab.PureValue(length),
        iterations=int(iterations),
        featuredeg=float(feature_angle),
    )
    ms.meshing_remove_unreferenced_vertices()
    return _arrays(ms)


def _check_same_topology(before: dict, V: np.ndarray, F: np.ndarray, name: str, what: str) -> None:
    after = topology(V, F)
    for key in ("components", "genus", "boundary_loops"):
        if after[key] != before[key]:
            raise MeshError(
                f"{name}: {what} changed the {key.replace('_', ' ')} from {before[key]} to "
                f"{after[key]}; use a smaller target edge length (more faces)"
            )
    if before["components"] == 1:
        TriMesh(V, F, name=f"{name} after {what}")
