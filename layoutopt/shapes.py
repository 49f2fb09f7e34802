"""Procedural surfaces generated on demand (built-in data for defaults, tests and benchmarks).

Every generator returns ``(V, F)`` with faces oriented outward (counter-clockwise seen from
outside) so that :class:`~layoutopt.mesh.TriMesh` accepts them as they are.
"""

from __future__ import annotations

import numpy as np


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


def _grid_faces(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Two triangles per cell of an ``nu x nv`` vertex grid (vertex ``i * nv + j``)."""
    iu = np.arange(nu if wrap_u else nu - 1)
    iv = np.arange(nv if wrap_v else nv - 1)
    I, J = np.meshgrid(iu, iv, indexing="ij")
    I, J = I.ravel(), J.ravel()
    I1, J1 = (I + 1) % nu, (J + 1) % nv
    a, b, c, d = I * nv + J, I1 * nv + J, I1 * nv + J1, I * nv + J1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)
