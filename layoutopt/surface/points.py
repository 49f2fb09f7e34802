"""Vectorized surface points: a face index and barycentric coordinates per point.

Points are kept strictly inside their face: a point that lands on an edge or a vertex is pushed
inward by a tiny epsilon (as the reference implementation does), so that every node has one
well-defined face and tangent plane and a path leaving it never starts on an edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.surface.mesh import TriMesh

#: Minimum barycentric coordinate of a point kept inside its face.
INSIDE_EPS = 1e-9

#: Minimum barycentric coordinate of a node *placed* by the library (cage projection,
#: resampling). A node 1e-9 from an edge makes overlay needles whose cotangent weights (~1e8) pin
#: interior vertices onto patch boundaries; 1e-3 keeps the harmonic map well conditioned and
#: moves the node by at most a thousandth of an edge.
NODE_MARGIN = 1e-3


@dataclass
class SurfacePoints:
    """``k`` points on a mesh.

    Attributes
    ----------
    face : (k,) int64
        Face of each point.
    bary : (k, 3) float64
        Barycentric coordinates with respect to ``F[face]``; rows sum to one.

    Examples
    --------
    >>> pts = SurfacePoints([0, 5], [[1 / 3, 1 / 3, 1 / 3], [0.2, 0.3, 0.5]])
    >>> pts.positions(mesh)  # (2, 3)
    """

    face: np.ndarray
    bary: np.ndarray

    def __post_init__(self) -> None:
        self.face = np.atleast_1d(np.asarray(self.face, dtype=np.int64))
        self.bary = np.atleast_2d(np.asarray(self.bary, dtype=np.float64))

    def __len__(self) -> int:
        return len(self.face)

    def __getitem__(self, idx) -> SurfacePoints:
        return SurfacePoints(self.face[idx], self.bary[idx])

    def copy(self) -> SurfacePoints:
        return SurfacePoints(self.face.copy(), self.bary.copy())

    def positions(self, mesh: TriMesh) -> np.ndarray:
        """(k, 3) positions in space."""
        return np.einsum("ki,kij->kj", self.bary, mesh.V[mesh.F[self.face]])

    def local2d(self, mesh: TriMesh) -> np.ndarray:
        """(k, 2) positions in each point's face frame (see :attr:`TriMesh.V2`)."""
        return np.einsum("ki,kij->kj", self.bary, mesh.V2[self.face])

    def pushed_inside(self, eps: float = INSIDE_EPS) -> SurfacePoints:
        """Copy with every barycentric coordinate at least ``eps`` (rows renormalized)."""
        return SurfacePoints(self.face.copy(), push_inside(self.bary, eps))

    @staticmethod
    def concatenate(parts: list[SurfacePoints]) -> SurfacePoints:
        return SurfacePoints(
            np.concatenate([p.face for p in parts]), np.concatenate([p.bary for p in parts])
        )


def push_inside(bary: np.ndarray, eps: float = INSIDE_EPS) -> np.ndarray:
    """Clamp barycentric rows to ``>= eps`` and renormalize, moving the point towards the centroid."""
    b = np.asarray(bary, dtype=np.float64)
    low = b.min(axis=1, keepdims=True)
    # Blend with the centroid just enough that the smallest coordinate becomes eps.
    w = np.clip((eps - low) / (1.0 / 3.0 - low + 1e-300), 0.0, 1.0)
    out = (1.0 - w) * b + w / 3.0
    return out / out.sum(axis=1, keepdims=True)


def barycentric(mesh: TriMesh, face: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(k, 3) barycentric coordinates of points ``X`` (k, 3) projected onto the planes of ``face``."""
    return triangle_barycentric(mesh.V[mesh.F[face]], X)


#: Floor of the Gram determinant in :func:`triangle_barycentric` (squared double area): only a
#: triangle of (numerically) zero area reaches it, which then gets large finite coordinates
#: instead of a division by zero. A validated mesh's faces never do.
GRAM_FLOOR = 1e-300


def triangle_barycentric(T: np.ndarray, X: np.ndarray) -> np.ndarray:
    """(k, 3) barycentric coordinates of points ``X`` (k, 3) projected onto the planes of the
    triangles ``T`` (k, 3, 3), by the normal equations of ``X - T[:, 0]`` in the edge basis."""
    v0, v1 = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]
    v2 = X - T[:, 0]
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    den = np.where(den > GRAM_FLOOR, den, GRAM_FLOOR)
    b1 = (d11 * d20 - d01 * d21) / den
    b2 = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - b1 - b2, b1, b2], axis=1)


def locate(
    mesh: TriMesh, X: np.ndarray, eps: float = INSIDE_EPS
) -> tuple[SurfacePoints, np.ndarray]:
    """Closest surface point of each query point.

    Parameters
    ----------
    mesh : TriMesh
    X : (k, 3) array
        Query points in the mesh's (current) coordinates.
    eps : float
        Points closer than this (in barycentric terms) to an edge are pushed inside.

    Returns
    -------
    points : SurfacePoints
        The closest points, strictly inside their faces.
    distance : (k,) array
        Distance from each query to its closest point.

    Examples
    --------
    >>> points, distance = locate(mesh, np.array([[0.0, 0.0, 1.0]]))
    """
    X = np.ascontiguousarray(np.atleast_2d(X), dtype=np.float64)
    sqd, face, closest = mesh.aabb.squared_distance(mesh.V, mesh.F, X)
    face = np.asarray(face, dtype=np.int64).ravel()
    bary = np.clip(barycentric(mesh, face, np.asarray(closest)), 0.0, 1.0)
    bary /= bary.sum(axis=1, keepdims=True)
    return SurfacePoints(face, push_inside(bary, eps)), np.sqrt(np.asarray(sqd).ravel())
