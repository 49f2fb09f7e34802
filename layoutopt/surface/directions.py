"""Smooth face-based 4-RoSy direction fields aligned with principal curvature (paper, Section 5.2).

The representation follows Knoeppel, Crane, Pinkall and Schroeder 2013 ("Globally optimal direction
fields", [KCPS13] in the paper): a field is one complex number ``z[f]`` per face, expressed in the
face's frame (:attr:`TriMesh.face_frames`; angle 0 is local edge 0, angle pi/2 is ``y = n x x``).
A set of four directions ``{theta + k pi / 2}`` is stored as its 4th power ``exp(4 i theta)``, so
the four directions of a cross are one number and the field is an ordinary section that can be
smoothed by a linear solve.

Discretization
--------------
* Connection. Across an interior edge ``e`` with faces ``f = EF[e, 0]`` and ``g = EF[e, 1]``, the
  discrete Levi-Civita transport unfolds ``g`` into the plane of ``f`` about the shared edge: a
  vector making angle ``alpha`` with the edge in ``f`` makes the same angle with it in ``g``. With
  ``theta_f``, ``theta_g`` the edge's angle in each frame, transport adds
  ``rho_e = theta_g - theta_f``, and on 4th powers it multiplies by ``r_e = exp(4 i rho_e)``.
  Boundary edges carry no connection (natural boundary conditions).
* Smoothness energy ``E_s(z) = sum_e w_e |z_g - r_e z_f|^2 = z^H A z`` with the Hermitian positive
  semi-definite connection Laplacian ``A``. The weight is the two-point flux ratio between the two
  face centroids, ``w_e = l_e / d_e = 3 l_e^2 / (2 (a_f + a_g))``, where ``d_e = (h_f + h_g) / 3``
  is the centroid distance across the edge measured perpendicular to it (``h`` the heights on
  ``e``). It is positive (unlike cotan dual weights on obtuse faces) and scale invariant, like
  the Dirichlet energy it discretizes.
* Mass ``M = diag(a_f) / total_area``: the data term is an area average, so the alignment weight
  does not depend on the mesh's scale.
* Data term (guidance) ``q[f]``: the principal curvature directions of the corners' vertices
  (``igl.principal_curvature``), taken to the 4th power in the face's frame, weighted by the
  vertex's curvature anisotropy ``|k1 - k2|`` and averaged over the three corners. Taking the
  4th power before averaging makes the max and min directions, and either sign, agree. The
  anisotropy is made dimensionless by multiplying with ``sqrt(total_area)`` (on the paper's
  unit-area meshes it is ``|k1 - k2|`` itself). Flat or umbilic regions get ``q ~ 0`` and follow
  the smoothness term, as [KCPS13] intend: the magnitude of ``q`` is the confidence in its
  direction.
* Solve: minimize ``E_s(z) + lambda sum_f M_f |z_f - q_f|^2``, i.e.
  ``(A + lambda M) z = lambda M q`` (one sparse LU factorization), and normalize ``z`` per face.
  ``lambda`` (``w_curvature``) sets a smoothing length of about ``sqrt(total_area / lambda)``.
  With ``lambda = 0`` (or no guidance at all, e.g. a plane) the result is the smoothest field:
  the eigenvector of ``A z = sigma M z`` with the smallest eigenvalue ([KCPS13], Section 5).

Singularities live at vertices (the dual cells of a face-based field). Around an interior vertex
the index is ``(sum of wrapped 4th-power angle jumps across its edges + 4 K_v) / (2 pi)``
quarters, ``K_v`` the angle defect (the holonomy of the connection around the vertex); summed
over a closed surface it is the Euler characteristic (Poincare-Hopf).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from layoutopt.errors import MeshError
from layoutopt.surface.mesh import TriMesh

#: Symmetry order of the field: four directions, 90 degrees apart.
N_SYM = 4

#: Default alignment weight ``lambda``: a smoothing length of about a tenth of ``sqrt(area)``.
DEFAULT_W_CURVATURE = 100.0

# A shift slightly below zero keeps ``A - sigma M`` invertible when ``A`` is singular (surfaces
# with a parallel 4-field, e.g. a plane or a flat torus), for the shift-invert eigen-solve.
_EIG_SHIFT = -1e-8

# Guidance weaker than this everywhere counts as none (e.g. a plane in general position, whose
# curvature fit returns rounding noise): its directions would be noise.
_GUIDE_TOL = 1e-9

#: Without guidance a constrained field is pulled this faintly (a smoothing length of about
#: 1000 sqrt(area)) towards the smoothest field, only so that free faces no constraint reaches
#: are determined.
_UNGUIDED_PULL = 1e-6


def connection_angles(mesh: TriMesh) -> tuple[np.ndarray, np.ndarray]:
    """Levi-Civita transport angle across every interior edge.

    Parameters
    ----------
    mesh : TriMesh

    Returns
    -------
    edges : (k,) int64
        The interior edges.
    rho : (k,) float64
        Angle added to a tangent direction transported from face ``EF[e, 0]`` to ``EF[e, 1]``
        (both angles measured in the faces' own frames), in ``(-pi, pi]``.
    """
    edges = np.flatnonzero(~mesh.is_boundary_edge)
    f, g = mesh.EF[edges, 0], mesh.EF[edges, 1]
    d = mesh.V[mesh.E[edges, 1]] - mesh.V[mesh.E[edges, 0]]
    R = mesh.face_frames

    def edge_angle(face: np.ndarray) -> np.ndarray:
        return np.arctan2(
            np.einsum("ij,ij->i", d, R[face, 1]), np.einsum("ij,ij->i", d, R[face, 0])
        )

    rho = edge_angle(g) - edge_angle(f)
    return edges, np.angle(np.exp(1j * rho))


def connection_laplacian(mesh: TriMesh) -> sp.csr_matrix:
    """Hermitian positive semi-definite connection Laplacian ``A`` on 4th-power face fields.

    ``z^H A z = sum_e w_e |z[EF[e, 1]] - exp(4 i rho_e) z[EF[e, 0]]|^2`` over interior edges, with
    ``w_e = 3 l_e^2 / (2 (a_f + a_g))`` (see the module docstring).

    Parameters
    ----------
    mesh : TriMesh

    Returns
    -------
    A : (m, m) complex128 sparse matrix
    """
    edges, rho = connection_angles(mesh)
    f, g = mesh.EF[edges, 0], mesh.EF[edges, 1]
    a = mesh.face_areas
    w = 1.5 * mesh.edge_lengths[edges] ** 2 / (a[f] + a[g])
    r = np.exp(1j * N_SYM * rho)
    rows = np.concatenate([f, g, g, f])
    cols = np.concatenate([f, g, f, g])
    vals = np.concatenate([w, w, -w * r, -w * np.conj(r)]).astype(np.complex128)
    m = mesh.num_faces
    return sp.coo_matrix((vals, (rows, cols)), shape=(m, m)).tocsr()


def _mass(mesh: TriMesh) -> np.ndarray:
    """(m,) face areas over the total area: the data term's area weights."""
    return mesh.face_areas / mesh.total_area


def curvature_guide(mesh: TriMesh, radius: int = 5) -> np.ndarray:
    """Per-face 4th-power principal curvature direction, weighted by curvature anisotropy.

    Parameters
    ----------
    mesh : TriMesh
    radius : int
        Neighbourhood size (in rings) of ``igl.principal_curvature``'s quadric fit.

    Returns
    -------
    q : (m,) complex128
        ``mean over corners v of |k1(v) - k2(v)| sqrt(total_area) exp(4 i theta_v)``, with
        ``theta_v`` the angle of the maximal curvature direction at ``v`` projected into the
        face's plane. Vertices libigl reports as bad contribute zero.
    """
    import igl

    pd1, _, k1, k2, bad = igl.principal_curvature(mesh.V, mesh.F, radius)
    aniso = np.abs(k1 - k2) * np.sqrt(mesh.total_area)
    aniso[np.asarray(bad, dtype=np.int64)] = 0.0
    R = mesh.face_frames
    D = pd1[mesh.F]  # (m, 3, 3): corner, xyz
    c = np.einsum("fkj,fj->fk", D, R[:, 0])
    s = np.einsum("fkj,fj->fk", D, R[:, 1])
    # The 4th power of the projected unit direction; a direction normal to the face (c = s = 0)
    # carries no information and contributes zero.
    u = c + 1j * s
    mag = np.abs(u)
    u4 = np.where(mag > 0, (u / np.where(mag > 0, mag, 1.0)) ** N_SYM, 0.0)
    return (aniso[mesh.F] * u4).mean(axis=1)


def _normalize(z: np.ndarray) -> np.ndarray:
    """Unit-modulus copy of a field; a face with an exactly zero value gets angle 0."""
    mag = np.abs(z)
    if (mag == 0).any():
        # Only a field that vanishes identically on a face can get here; angle 0 is as good as any.
        z = np.where(mag == 0, 1.0, z)
        mag = np.abs(z)
    return z / mag


def _fix_phase(z: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Remove the arbitrary global phase of an eigenvector, reproducibly.

    The phase is chosen so that the area-weighted sum of ``z^2`` is real positive (falling back to
    face 0 being real positive when that sum vanishes). Both choices only use intrinsic, frame
    consistent quantities, so a rigidly moved mesh gets the same ``z``.
    """
    s = np.sum(M * z**2)
    if abs(s) > 1e-9 * np.sum(M * np.abs(z) ** 2):
        return z * np.exp(-0.5j * np.angle(s))
    return z * np.exp(-1j * np.angle(z[0]))


@dataclass
class Rosy4Field:
    """A face-based 4-RoSy field on a mesh.

    Attributes
    ----------
    mesh : TriMesh
    z : (m,) complex128
        Unit 4th powers ``exp(4 i theta)``, ``theta`` measured in each face's frame.
    magnitude : (m,) float64
        ``|z|`` of the solution before normalization (for :func:`smoothest_field`, scaled to an
        area-weighted root mean square of 1): small values mark low confidence, near
        singularities and where the guidance disagrees with itself ([KCPS13]).
    """

    mesh: TriMesh
    z: np.ndarray
    magnitude: np.ndarray

    def angles(self) -> np.ndarray:
        """(m,) one representative direction angle per face, ``arg(z) / 4`` in ``(-pi/4, pi/4]``."""
        return np.angle(self.z) / N_SYM

    def directions(self) -> np.ndarray:
        """(m, 3) unit 3D vector of the representative direction of each face."""
        t = self.angles()
        R = self.mesh.face_frames
        return np.cos(t)[:, None] * R[:, 0] + np.sin(t)[:, None] * R[:, 1]

    def smoothness_energy(self) -> float:
        """``z^H A z`` of the unit field (see :func:`connection_laplacian`)."""
        return smoothness_energy(self.mesh, self.z)

    def singularities(self) -> tuple[np.ndarray, np.ndarray]:
        """Singular vertices and their indices; see :func:`singularities`."""
        return singularities(self.mesh, self.z)


def smoothness_energy(mesh: TriMesh, z: np.ndarray) -> float:
    """``z^H A z`` with ``A`` the connection Laplacian.

    Parameters
    ----------
    mesh : TriMesh
    z : (m,) complex
        A 4th-power face field.

    Returns
    -------
    float
    """
    z = np.asarray(z, dtype=np.complex128)
    return float(np.real(np.vdot(z, connection_laplacian(mesh) @ z)))


def smoothest_field(mesh: TriMesh) -> Rosy4Field:
    """The smoothest unit 4-RoSy field, without a data term ([KCPS13], Section 5).

    The eigenvector of ``A z = sigma M z`` with the smallest eigenvalue, normalized per face. Its
    global phase is arbitrary (rotating every cross by the same angle keeps the energy) and is fixed
    reproducibly (see :func:`_fix_phase`); on symmetric shapes the smallest eigenvalue may be
    repeated, and the field is then one member of that eigenspace.

    Parameters
    ----------
    mesh : TriMesh

    Returns
    -------
    Rosy4Field
    """
    A = connection_laplacian(mesh)
    M = _mass(mesh)
    # A fixed start vector keeps ARPACK deterministic.
    v0 = np.ones(mesh.num_faces, dtype=np.complex128)
    _, vec = spla.eigsh(A, k=1, M=sp.diags(M).tocsc(), sigma=_EIG_SHIFT, which="LM", v0=v0)
    z = _fix_phase(vec[:, 0], M)
    return Rosy4Field(mesh, _normalize(z), np.abs(z) / np.sqrt(np.sum(M * np.abs(z) ** 2)))


def edge_directions(mesh: TriMesh, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hard constraints that align a field with mesh edges (creases, a boundary).

    Every face of an edge gets the edge's direction as one of its four; a face with several such
    edges (at a feature corner) the normalized mean of their 4th powers.

    Parameters
    ----------
    mesh : TriMesh
    edges : (k,) int
        Edge ids.

    Returns
    -------
    faces : (c,) int64
        The constrained faces, sorted.
    z : (c,) complex128
        Their unit 4th powers, in the faces' frames.
    """
    edges = np.asarray(edges, dtype=np.int64)
    sides = mesh.EF[edges]
    e = np.repeat(edges, 2)[sides.ravel() >= 0]
    f = sides.ravel()[sides.ravel() >= 0]
    d = mesh.V[mesh.E[e, 1]] - mesh.V[mesh.E[e, 0]]
    R = mesh.face_frames
    u = np.einsum("ij,ij->i", d, R[f, 0]) + 1j * np.einsum("ij,ij->i", d, R[f, 1])
    faces, inverse = np.unique(f, return_inverse=True)
    z = np.zeros(len(faces), np.complex128)
    np.add.at(z, inverse, (u / np.abs(u)) ** N_SYM)
    return faces, _normalize(z)


def rosy4_field(
    mesh: TriMesh,
    w_curvature: float = DEFAULT_W_CURVATURE,
    guide: np.ndarray | None = None,
    curvature_radius: int = 5,
    constraints: tuple[np.ndarray, np.ndarray] | None = None,
) -> Rosy4Field:
    """Smooth 4-RoSy field pulled towards principal curvature directions.

    Minimizes ``z^H A z + w_curvature * sum_f M_f |z_f - q_f|^2`` (see the module docstring) with
    one sparse solve, then normalizes ``z`` per face. With ``constraints`` the constrained faces
    keep their values and the free ones solve the same system with those as Dirichlet data
    (``K_ff z_f = w M_f q_f - K_fc z_c``): a field along creases, where a quad mesh's edges must
    run (issue 22).

    Parameters
    ----------
    mesh : TriMesh
    w_curvature : float
        Alignment weight ``lambda >= 0``; larger follows the guidance more closely. ``0`` gives
        :func:`smoothest_field`.
    guide : (m,) complex, optional
        Guidance 4th powers ``q`` in face frames, weighted by confidence; defaults to
        :func:`curvature_guide`.
    curvature_radius : int
        Passed to :func:`curvature_guide`.
    constraints : ((c,) int, (c,) complex), optional
        Faces and their fixed unit 4th powers (:func:`edge_directions`).

    Returns
    -------
    Rosy4Field
        The constrained faces' magnitude is 1. When the guidance vanishes (``|q| <= 1e-9`` on every face: a plane, or ``guide`` all zero)
        the solution would be ``z = 0``; the smoothest field is returned instead.

    Raises
    ------
    MeshError
        ``guide`` of the wrong shape, or a negative or non-finite weight.

    Examples
    --------
    >>> field = rosy4_field(mesh)
    >>> vertices, indices = field.singularities()  # indices sum to the Euler characteristic
    """
    if not (np.isfinite(w_curvature) and w_curvature >= 0):
        raise MeshError(f"{mesh.name}: w_curvature must be finite and >= 0, got {w_curvature}")
    if guide is None:
        q = curvature_guide(mesh, curvature_radius)
    else:
        q = np.asarray(guide, dtype=np.complex128)
        if q.shape != (mesh.num_faces,):
            raise MeshError(
                f"{mesh.name}: guide has shape {q.shape}, expected ({mesh.num_faces},) complex"
            )
    M = _mass(mesh)
    unguided = w_curvature == 0 or not np.any(np.abs(q) > _GUIDE_TOL)
    if constraints is not None and len(constraints[0]):
        if unguided:  # the constraints decide; a faint pull to the smoothest field elsewhere
            w_curvature, q = _UNGUIDED_PULL, smoothest_field(mesh).z
        return _constrained_field(mesh, w_curvature, q, M, *constraints)
    if unguided:
        return smoothest_field(mesh)
    A = connection_laplacian(mesh)
    K = (A + sp.diags(w_curvature * M)).tocsc()
    z = spla.splu(K).solve(w_curvature * M * q)
    return Rosy4Field(mesh, _normalize(z), np.abs(z))


def _constrained_field(
    mesh: TriMesh, w: float, q: np.ndarray, M: np.ndarray, faces: np.ndarray, zc: np.ndarray
) -> Rosy4Field:
    """:func:`rosy4_field`'s solve with ``z[faces] = zc`` fixed (``w > 0`` keeps ``K_ff``
    positive definite even for free faces that no constraint reaches)."""
    free = np.ones(mesh.num_faces, bool)
    free[faces] = False
    K = (connection_laplacian(mesh) + sp.diags(w * M)).tocsr()
    z = np.zeros(mesh.num_faces, np.complex128)
    z[faces] = zc
    if free.any():
        rhs = w * M[free] * q[free] - K[free][:, ~free] @ zc
        z[free] = spla.splu(K[free][:, free].tocsc()).solve(rhs)
    magnitude = np.abs(z)
    magnitude[faces] = 1.0
    return Rosy4Field(mesh, _normalize(z), magnitude)


def singularities(mesh: TriMesh, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Singular vertices of a face-based 4-RoSy field and their indices.

    Around each interior vertex, sum the jumps ``wrap(arg z_g - arg z_f - 4 rho_e)`` across its
    edges, taken counter-clockwise, add the holonomy ``4 K_v`` (``K_v`` the angle defect), and
    divide by ``2 pi``: an integer number of quarter turns ([KCPS13], Section 4). Boundary vertices
    are skipped (the index of a free boundary is not defined); on a closed surface the indices
    sum to the Euler characteristic.

    Parameters
    ----------
    mesh : TriMesh
    z : (m,) complex
        4th-power field in face frames (need not be normalized; must not vanish).

    Returns
    -------
    vertices : (k,) int64
        Interior vertices with a non-zero index.
    indices : (k,) float64
        Their indices, multiples of 1/4 (+1/4 for a 3-valent cross singularity, -1/4 for a
        5-valent one).
    """
    z = np.asarray(z, dtype=np.complex128)
    edges, rho = connection_angles(mesh)
    f, g = mesh.EF[edges, 0], mesh.EF[edges, 1]
    jump = np.angle(z[g] * np.conj(z[f] * np.exp(1j * N_SYM * rho)))
    # Face EF[e, 0] holds e as E[e, 0] -> E[e, 1]; with counter-clockwise faces, circling E[e, 1]
    # counter-clockwise crosses e from EF[e, 0] to EF[e, 1], circling E[e, 0] crosses it backwards.
    n = mesh.num_vertices
    total = np.bincount(mesh.E[edges, 1], jump, n) - np.bincount(mesh.E[edges, 0], jump, n)
    quarters = np.rint((total + N_SYM * mesh.angle_defects) / (2 * np.pi)).astype(np.int64)
    quarters[mesh.is_boundary_vertex] = 0
    vertices = np.flatnonzero(quarters)
    return vertices, quarters[vertices] / N_SYM
