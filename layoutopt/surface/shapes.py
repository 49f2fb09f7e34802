"""Procedural surfaces generated on demand (built-in data for defaults, tests and benchmarks).

Every generator returns ``(V, F)`` with faces oriented outward (counter-clockwise seen from
outside) so that :class:`~layoutopt.surface.mesh.TriMesh` accepts them as they are.
"""

from __future__ import annotations

import os

import numpy as np

from layoutopt.errors import MeshError
from layoutopt.surface.mesh import TriMesh, load_mesh
from layoutopt.surface.remesh import isotropic_remesh


def icosphere(subdivisions: int = 3, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Subdivided icosahedron projected to a sphere: ``20 * 4**subdivisions`` faces."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


def torus(
    major_segments: int = 48,
    minor_segments: int = 24,
    major_radius: float = 1.0,
    minor_radius: float = 0.4,
) -> tuple[np.ndarray, np.ndarray]:
    """Torus around the z axis from a regular (u, v) grid, two triangles per cell."""
    u = np.arange(major_segments) * (2 * np.pi / major_segments)
    v = np.arange(minor_segments) * (2 * np.pi / minor_segments)
    U, W = np.meshgrid(u, v, indexing="ij")
    r = major_radius + minor_radius * np.cos(W)
    V = np.stack([r * np.cos(U), r * np.sin(U), minor_radius * np.sin(W)], -1).reshape(-1, 3)
    return V, _grid_faces(major_segments, minor_segments, wrap_u=True, wrap_v=True)


def plane(
    nx: int = 10,
    ny: int = 10,
    size: tuple[float, float] = (1.0, 1.0),
    jitter: float = 0.0,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Flat rectangle ``[0, sx] x [0, sy]`` in z = 0, optionally with interior vertices jittered in-plane."""
    x = np.linspace(0.0, size[0], nx + 1)
    y = np.linspace(0.0, size[1], ny + 1)
    X, Y = np.meshgrid(x, y, indexing="ij")
    V = np.stack([X, Y, np.zeros_like(X)], -1).reshape(-1, 3)
    if jitter > 0:
        rng = np.random.default_rng(seed)
        inner = ((X > 0) & (X < size[0]) & (Y > 0) & (Y < size[1])).ravel()
        h = min(size[0] / nx, size[1] / ny)
        V[inner, :2] += rng.uniform(-jitter * h, jitter * h, (inner.sum(), 2))
    return V, _grid_faces(nx + 1, ny + 1, wrap_u=False, wrap_v=False)


def cylinder(
    segments: int = 32, rings: int = 16, radius: float = 1.0, height: float = 2.0
) -> tuple[np.ndarray, np.ndarray]:
    """Open cylinder (two boundary loops) around the z axis; developable, unrolls isometrically."""
    u = np.arange(segments) * (2 * np.pi / segments)
    z = np.linspace(0.0, height, rings + 1)
    U, Z = np.meshgrid(u, z, indexing="ij")
    V = np.stack([radius * np.cos(U), radius * np.sin(U), Z], -1).reshape(-1, 3)
    return V, _grid_faces(segments, rings + 1, wrap_u=True, wrap_v=False)


def polar_disk(rings: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Flat unit disk in z = 0: a centre vertex and ``rings`` rings of ``6 k`` vertices.

    Consecutive rings are joined by a strip of triangles chosen by angle, so every triangle has
    at most one edge on the outer circle (no boundary vertex has a single face) and the triangles
    are close to equilateral: ``6 rings^2`` faces.
    """
    pts = [np.zeros((1, 2))]
    faces = []
    start = [0]
    for k in range(1, rings + 1):
        a = 2 * np.pi * np.arange(6 * k) / (6 * k)
        pts.append(k / rings * np.stack([np.cos(a), np.sin(a)], axis=1))
        start.append(start[-1] + (1 if k == 1 else 6 * (k - 1)))
    for k in range(1, rings + 1):
        inner_n, outer_n = max(1, 6 * (k - 1)), 6 * k
        i0, o0 = start[k - 1], start[k]
        i, o = 0, 0
        # walk both rings by angle, always advancing the one whose next vertex comes first
        while i < (inner_n if k > 1 else 0) or o < outer_n:
            ai = (i + 1) / inner_n if k > 1 else np.inf
            ao = (o + 1) / outer_n
            if k > 1 and ai < ao and i < inner_n:
                faces.append([i0 + i % inner_n, o0 + o % outer_n, i0 + (i + 1) % inner_n])
                i += 1
            else:
                inner = i0 + (i % inner_n if k > 1 else 0)
                faces.append([inner, o0 + o % outer_n, o0 + (o + 1) % outer_n])
                o += 1
    P = np.concatenate(pts)
    return np.column_stack([P, np.zeros(len(P))]), np.asarray(faces, dtype=np.int64)


def hemisphere(rings: int = 16, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Upper unit hemisphere (a disk: one boundary loop, the equator), from :func:`polar_disk`
    with the disk radius ``r`` mapped to the polar angle ``r pi / 2``."""
    V, F = polar_disk(rings)
    r = np.linalg.norm(V[:, :2], axis=1)
    phi = 0.5 * np.pi * r
    scale = np.where(r > 0, np.sin(phi) / np.where(r > 0, r, 1.0), 0.0)
    return radius * np.column_stack([V[:, :2] * scale[:, None], np.cos(phi)]), F


def tube(
    segments: int = 32,
    rings: int = 16,
    radius: float = 1.0,
    height: float = 2.0,
    waist: float = 0.3,
) -> tuple[np.ndarray, np.ndarray]:
    """Open tube (two boundary loops) around the z axis, narrowed to ``1 - waist`` of its radius
    at mid-height: :func:`cylinder` with ``r(z) = radius (1 - waist sin(pi z / height))``, curved
    (negative Gaussian curvature) unlike the cylinder."""
    V, F = cylinder(segments, rings, radius, height)
    V = V.copy()
    V[:, :2] *= (1.0 - waist * np.sin(np.pi * V[:, 2] / height))[:, None]
    return V, F


def cube_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Integer lattice on the surface of the cube ``[0, n]^3``, shared by the six faces.

    Parameters
    ----------
    n : int
        Cells per cube edge.

    Returns
    -------
    L : (6 n^2 + 2, 3) int64
        Lattice coordinates of the distinct surface points.
    ids : (6, n + 1, n + 1) int64
        ``ids[s, u, v]`` is the point at parameter ``(u, v)`` of cube side ``s``. Each side is
        parametrized so that ``d/du x d/dv`` points outward; a walk ``u+, v+, u-, v-`` around a
        cell is therefore counter-clockwise seen from outside. Points on cube edges have one id
        shared by the sides that meet there.
    """
    t = np.arange(n + 1)
    U, W = np.meshgrid(t, t, indexing="ij")
    sides = []
    for axis in range(3):
        b, c = (axis + 1) % 3, (axis + 2) % 3
        for sign in (-1, 1):
            P = np.zeros((n + 1, n + 1, 3), np.int64)
            # e_b x e_c = e_axis: (u, v) -> (b, c) is outward on the + side, (c, b) on the - side.
            P[..., axis] = n if sign > 0 else 0
            P[..., b], P[..., c] = (U, W) if sign > 0 else (W, U)
            sides.append(P)
    P = np.stack(sides)
    L, inv = np.unique(P.reshape(-1, 3), axis=0, return_inverse=True)
    return L, inv.reshape(6, n + 1, n + 1)


def rounded_cube(
    subdivisions: int = 20, half_size: float = 1.0, radius: float = 0.3
) -> tuple[np.ndarray, np.ndarray]:
    """Cube ``[-h, h]^3`` with edges and corners rounded to a given radius.

    The surface is the set of points at distance ``radius`` from the box ``[-(h - r), h - r]^3``.
    A subdivided cube is mapped onto it: each cube point goes to the rounded surface along the
    direction from its closest point on the inner box. The grid coordinates are pre-warped with
    a tangent so that samples are spaced evenly in angle along the rounded parts, which keeps
    the triangles there close to the flat ones' shape.

    Parameters
    ----------
    subdivisions : int
        Grid cells per cube edge; the mesh has ``12 subdivisions^2`` faces.
    half_size : float
        Half the edge length of the bounding cube.
    radius : float
        Rounding radius, ``0 < radius <= half_size``.

    Returns
    -------
    V : (6 s^2 + 2, 3) float64
    F : (12 s^2, 3) int64
    """
    if not 0 < radius <= half_size:
        raise MeshError(f"rounded_cube: radius {radius} must lie in (0, half_size={half_size}]")
    n = subdivisions
    L, ids = cube_grid(n)
    X = (2.0 * L / n - 1.0) * half_size
    inner = half_size - radius
    excess = np.abs(X) - inner
    # An excess e in (0, r] maps to r tan(pi e / (4 r)): equal steps in e become equal angles.
    warped = inner + radius * np.tan(np.pi * np.clip(excess, 0.0, None) / (4.0 * radius))
    X = np.where(excess > 0, np.sign(X) * warped, X)
    Q = np.clip(X, -inner, inner)
    D = X - Q
    V = Q + radius * D / np.linalg.norm(D, axis=1, keepdims=True)
    return V, _cells_to_triangles(ids)


def genus2(
    target_faces: int = 6000,
    major_radius: float = 1.0,
    minor_radius: float = 0.4,
    separation: float = 1.1,
    blend: float = 0.2,
    grid_step: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Closed genus-2 surface: two tori side by side, fused by a smooth union, remeshed.

    The signed distance fields of two tori around axes parallel to z, centred at
    ``(+-separation, 0, 0)``, are combined with a polynomial smooth minimum, contoured with
    marching cubes (libigl) and remeshed isotropically (pymeshlab).

    Parameters
    ----------
    target_faces : int
        Face count after remeshing (within a few percent).
    major_radius, minor_radius : float
        Radii of each torus.
    separation : float
        Half the distance between the tori's centres; must be below ``major_radius +
        minor_radius`` (so they overlap) and above ``minor_radius`` (so each keeps its hole).
    blend : float
        Width of the smooth union.
    grid_step : float, optional
        Marching-cubes cell size; default a tenth of the minor radius.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    import igl

    R, r, d = major_radius, minor_radius, separation
    if not r < d < R + r or not 0 < r < R:
        raise MeshError(
            f"genus2: need 0 < minor_radius < major_radius and minor_radius < separation < "
            f"major_radius + minor_radius, got R={R}, r={r}, separation={d}"
        )
    h = grid_step if grid_step is not None else r / 10.0
    pad = 2.0 * h + blend
    axes = [
        np.arange(-d - R - r - pad, d + R + r + pad + h, h),
        np.arange(-R - r - pad, R + r + pad + h, h),
        np.arange(-r - pad, r + pad + h, h),
    ]
    G = np.meshgrid(*axes, indexing="ij")
    # libigl wants x to vary fastest: index x + y nx + z nx ny.
    P = np.stack([g.ravel(order="F") for g in G], axis=1)

    def torus_sdf(cx: float) -> np.ndarray:
        q = np.hypot(P[:, 0] - cx, P[:, 1]) - R
        return np.hypot(q, P[:, 2]) - r

    a, b = torus_sdf(-d), torus_sdf(d)
    mix = np.clip(0.5 + 0.5 * (b - a) / blend, 0.0, 1.0)
    S = b * (1.0 - mix) + a * mix - blend * mix * (1.0 - mix)
    V, F, _ = igl.marching_cubes(S, P, *(len(x) for x in axes), 0.0)
    V, F = np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)
    if _signed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
    return isotropic_remesh(V, F, target_faces=target_faces, name="genus2")


def noisy(
    V: np.ndarray, F: np.ndarray, amplitude: float, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Displace vertices along their normals by uniform noise (the paper's Section 7.1 setup).

    Parameters
    ----------
    V : (n, 3) array of float
    F : (m, 3) array of int
    amplitude : float
        Displacements are drawn from ``U(-amplitude, amplitude)`` times the mean edge length.
    seed : int
        Random seed.

    Returns
    -------
    V : (n, 3) float64
        Displaced positions.
    F : (m, 3) int64
        The faces, unchanged.
    """
    mesh = TriMesh(V, F, name="noisy input")
    N = np.zeros_like(mesh.V)
    # Area-weighted vertex normals: the unnormalized face normal has length 2 * area.
    for k in range(3):
        np.add.at(N, mesh.F[:, k], mesh.face_normals_unnormalized)
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    rng = np.random.default_rng(seed)
    h = rng.uniform(-amplitude, amplitude, len(mesh.V)) * mesh.mean_edge_length
    return mesh.V + h[:, None] * N, mesh.F.copy()


def bundled_bunny_path() -> str:
    """Path of the Stanford bunny shipped with pymeshlab (closed, genus 0, 56k faces)."""
    import pymeshlab

    return os.path.join(os.path.dirname(pymeshlab.__file__), "tests", "sample_meshes", "bunny.obj")


#: Normal-noise amplitude (times the mean edge length) of the ``noisy_*`` built-in shapes.
NOISE_AMPLITUDE = 0.25

_BASE_SHAPES = ("sphere", "rounded_cube", "torus", "genus2", "bunny", "hemisphere", "tube")


def builtin_names() -> list[str]:
    """Names accepted by :func:`builtin`: the base shapes and their ``noisy_`` variants."""
    return [*_BASE_SHAPES, *(f"noisy_{s}" for s in _BASE_SHAPES)]


def builtin(
    name: str, faces: int | None = None, noise: float = NOISE_AMPLITUDE, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """A built-in surface by name, for the CLI, the pipeline's defaults and tests.

    ``sphere`` (icosphere, 5120 faces), ``rounded_cube`` (4800), ``torus`` (R = 1, r = 0.4, 2304,
    the geometry :func:`layoutopt.layout.init.procedural.torus_grid_cage` matches), ``genus2`` (6000)
    and ``bunny`` (pymeshlab's bunny, 56k faces); with boundary, ``hemisphere`` (a disk, 1536
    faces) and ``tube`` (two boundary loops, 1024 faces), the geometries of
    :func:`~layoutopt.layout.init.procedural.hemisphere_grid_cage` and
    :func:`~layoutopt.layout.init.procedural.tube_grid_cage`; ``noisy_<shape>`` adds
    :func:`noisy` displacements to ``<shape>``. Coordinates are the generators' own (not
    normalized).

    Parameters
    ----------
    name : str
        One of :func:`builtin_names`.
    faces : int, optional
        Isotropically remesh to about this many faces (before adding noise).
    noise : float
        Noise amplitude of the ``noisy_`` variants, times the mean edge length.
    seed : int
        Noise seed.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64

    Raises
    ------
    MeshError
        Unknown name.
    """
    base = name.removeprefix("noisy_")
    if base not in _BASE_SHAPES:
        raise MeshError(
            f"unknown built-in shape {name!r}; choose one of {', '.join(builtin_names())}"
        )
    if base == "sphere":
        V, F = icosphere(4)
    elif base == "rounded_cube":
        V, F = rounded_cube()
    elif base == "torus":
        V, F = torus()
    elif base == "genus2":
        V, F = genus2(target_faces=faces or 6000)
    elif base == "hemisphere":
        V, F = hemisphere()
    elif base == "tube":
        V, F = tube()
    else:
        mesh = load_mesh(bundled_bunny_path(), normalize=False)
        V, F = mesh.V, mesh.F
    if faces is not None and base != "genus2":
        V, F = isotropic_remesh(V, F, target_faces=faces, name=name)
    if base != name:
        V, F = noisy(V, F, noise, seed)
    return V, F


def _signed_volume(V: np.ndarray, F: np.ndarray) -> float:
    """Volume enclosed by a closed mesh, positive when its faces are oriented outward."""
    return float(np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6.0)


def _cells_to_triangles(ids: np.ndarray) -> np.ndarray:
    """Two triangles per cell of every side of a :func:`cube_grid` id array ``(6, n+1, n+1)``."""
    a = ids[:, :-1, :-1].ravel()
    b = ids[:, 1:, :-1].ravel()
    c = ids[:, 1:, 1:].ravel()
    d = ids[:, :-1, 1:].ravel()
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def _grid_faces(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Two triangles per cell of an ``nu x nv`` vertex grid (vertex ``i * nv + j``)."""
    iu = np.arange(nu if wrap_u else nu - 1)
    iv = np.arange(nv if wrap_v else nv - 1)
    I, J = np.meshgrid(iu, iv, indexing="ij")
    I, J = I.ravel(), J.ravel()
    I1, J1 = (I + 1) % nu, (J + 1) % nv
    a, b, c, d = I * nv + J, I1 * nv + J, I1 * nv + J1, I * nv + J1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
