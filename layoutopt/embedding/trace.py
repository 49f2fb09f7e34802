"""Straightest geodesics with parallel transport: how nodes move on the surface (paper Section 6).

A node at a surface point moves along a tangent vector (a 2-vector in its face's frame,
``face_frames[f, :2]``) by walking the straight line of that length across faces, unfolding each
next face across the shared edge. The same unfolding rotates the vector into every next face's
frame, which is the discrete Levi-Civita parallel transport the optimizer uses for its moments.
The faces crossed are returned too: they extend the sleeves of the node's segments so their
homotopy class is kept (:func:`layoutopt.embedding.geodesic.update_paths`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding._trace_kernels import trace_batch
from layoutopt.errors import EmbeddingError
from layoutopt.surface.mesh import TriMesh
from layoutopt.surface.points import INSIDE_EPS, SurfacePoints, push_inside

#: A crossing closer than this (edge parameter) to a vertex is moved to this distance along the
#: edge: the deterministic perturbation that decides on which side of a vertex the curve goes.
VERTEX_EPS = INSIDE_EPS

#: Safety cap on the faces crossed by one trace (a trace crosses about ``length / altitude``
#: faces, a handful for a node move); a trace that reaches it stops there with ``stop == 2``.
MAX_STEPS = 1_000_000

STOP_DONE = 0
STOP_BOUNDARY = 1
STOP_MAX_STEPS = 2


@dataclass
class TraceSet:
    """Results of :func:`trace_many` for ``k`` points.

    Attributes
    ----------
    end : SurfacePoints
        End points, strictly inside their faces.
    faces : (n,) int64
        Faces crossed, per trace from the start face to the end face (CSR with ``offsets``).
    offsets : (k+1,) int64
    vectors : (k, 2) float64
        The input vectors parallel-transported into the end faces' frames.
    stop : (k,) int64
        0 done, 1 stopped at the boundary (shorter than asked), 2 hit :data:`MAX_STEPS`.
    rotation : (k, 2) float64
        ``(cos, sin)`` of the rotation from each start frame to its end frame that the transport
        applies (identity for a zero vector); see :meth:`transport`.
    """

    end: SurfacePoints
    faces: np.ndarray
    offsets: np.ndarray
    vectors: np.ndarray
    stop: np.ndarray
    rotation: np.ndarray

    def __len__(self) -> int:
        return len(self.offsets) - 1

    def walk(self, i: int) -> np.ndarray:
        """Faces crossed by trace ``i``, start face first, end face last."""
        return self.faces[self.offsets[i] : self.offsets[i + 1]]

    def transport(self, u: np.ndarray) -> np.ndarray:
        """Parallel-transport other tangent vectors along the same traces (e.g. optimizer moments).

        Parameters
        ----------
        u : (k, 2) array
            Vectors in the start faces' frames.

        Returns
        -------
        (k, 2) array
            The same vectors in the end faces' frames.
        """
        u = np.asarray(u, dtype=np.float64)
        c, s = self.rotation[:, 0], self.rotation[:, 1]
        return np.stack([c * u[:, 0] - s * u[:, 1], s * u[:, 0] + c * u[:, 1]], axis=1)

    def with_walks(
        self,
        ids: np.ndarray,
        moved: SurfacePoints,
        walk_faces: np.ndarray,
        walk_offsets: np.ndarray,
        tangents: tuple[np.ndarray, np.ndarray],
        deltas: np.ndarray,
    ) -> TraceSet:
        """These traces with the rows ``ids`` replaced by walks along a constraint curve (the
        surface boundary, a crease).

        Node ``ids[i]`` ends at ``moved[i]`` over the faces of walk ``i`` (CSR ``walk_faces``,
        ``walk_offsets``); its transport is the rotation from its curve's direction before the
        walk to the one after it (``tangents``, two (m, 2) arrays in the old and new faces'
        frames), so a moment along the curve stays along it; ``deltas`` are every node's
        updates, whose rows ``ids`` are transported so.
        """
        from layoutopt.embedding.geodesic import _ranges  # geodesic imports this module

        t0, t1 = tangents
        rot = self.rotation.copy()
        rot[ids] = np.stack(
            [np.einsum("ij,ij->i", t0, t1), t0[:, 0] * t1[:, 1] - t0[:, 1] * t1[:, 0]], axis=1
        )
        end = self.end.copy()
        end.face[ids] = moved.face
        end.bary[ids] = moved.bary
        cnt = np.diff(self.offsets)
        start = self.offsets[:-1].copy()
        cnt[ids] = np.diff(walk_offsets)
        start[ids] = len(self.faces) + walk_offsets[:-1]
        faces = np.concatenate([self.faces, walk_faces.astype(np.int64)])[_ranges(start, cnt)]
        offsets = np.concatenate([[0], np.cumsum(cnt)]).astype(np.int64)
        stop = self.stop.copy()
        stop[ids] = 0
        c, sn = rot[ids, 0], rot[ids, 1]
        vectors = self.vectors.copy()
        v = deltas[ids]
        vectors[ids] = np.stack([c * v[:, 0] - sn * v[:, 1], sn * v[:, 0] + c * v[:, 1]], axis=1)
        return TraceSet(end, faces, offsets, vectors, stop, rot)

    @property
    def hit_boundary(self) -> np.ndarray:
        """(k,) bool: the trace stopped at the surface boundary."""
        return self.stop == STOP_BOUNDARY


def trace_many(mesh: TriMesh, points: SurfacePoints, vectors: np.ndarray) -> TraceSet:
    """Trace straightest geodesics from ``k`` points along tangent vectors.

    Parameters
    ----------
    mesh : TriMesh
    points : SurfacePoints
        ``k`` start points.
    vectors : (k, 2) array
        Displacements in each start face's frame (``face_frames[f, :2]`` rows); the walked length
        is the vector's norm.

    Returns
    -------
    TraceSet
        On a surface with boundary a trace stops where it reaches the boundary.
    """
    if not isinstance(points, SurfacePoints):
        raise EmbeddingError(f"points must be SurfacePoints, got {type(points).__name__}")
    vec = np.ascontiguousarray(np.atleast_2d(vectors), dtype=np.float64)
    if vec.shape != (len(points), 2):
        raise EmbeddingError(f"vectors have shape {vec.shape}, expected ({len(points)}, 2)")
    if not np.isfinite(vec).all() or not np.isfinite(points.bary).all():
        raise EmbeddingError("trace got a non-finite point or vector")
    if len(points) and (points.face.min() < 0 or points.face.max() >= mesh.num_faces):
        raise EmbeddingError("trace got a face index outside the mesh")
    bary = np.ascontiguousarray(points.bary)
    face, end_bary, end_vec, walk, off, stop = trace_batch(
        points.face, bary, vec, mesh.F, mesh.FF, mesh.FFi, mesh.V2, VERTEX_EPS, MAX_STEPS
    )
    end = SurfacePoints(face, push_inside(np.clip(end_bary, 0.0, None)))
    # transport is a rotation per trace: recover it from the input and transported vectors
    n2 = (vec**2).sum(axis=1)
    safe = np.where(n2 > 0, n2, 1.0)
    rot = np.stack(
        [
            np.where(n2 > 0, (vec * end_vec).sum(axis=1) / safe, 1.0),
            np.where(n2 > 0, (vec[:, 0] * end_vec[:, 1] - vec[:, 1] * end_vec[:, 0]) / safe, 0.0),
        ],
        axis=1,
    )
    return TraceSet(end, walk, off, end_vec, stop, rot)


def trace(
    mesh: TriMesh, point: SurfacePoints, vector: np.ndarray
) -> tuple[SurfacePoints, np.ndarray, np.ndarray]:
    """Trace one straightest geodesic (see :func:`trace_many`).

    Parameters
    ----------
    mesh : TriMesh
    point : SurfacePoints
        One start point.
    vector : (2,) array
        Displacement in the start face's frame.

    Returns
    -------
    end : SurfacePoints
        The end point (length 1), strictly inside its face.
    faces : (w,) int64
        Faces crossed, start face first, end face last.
    vector : (2,) float64
        The input vector parallel-transported into the end face's frame.
    """
    if len(point) != 1:
        raise EmbeddingError(f"trace takes one point, got {len(point)}")
    res = trace_many(mesh, point, np.asarray(vector, dtype=np.float64).reshape(1, 2))
    return res.end, res.walk(0), res.vectors[0]
