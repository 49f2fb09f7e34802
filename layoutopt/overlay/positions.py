"""Overlay vertex positions as a differentiable function of the nodes (paper, Sections 4.1 and 5).

The chain: node tangent displacements ``d (N, 2)`` in each node's face frame -> barycentrics ->
node positions and crossing parameters ``t`` -> overlay vertex positions. Everything
combinatorial (sleeves, crossed edges, the overlay's connectivity) is fixed at ``d = 0``; the
positions are exact functions of ``d`` for that combinatorics, so autograd through them gives the
exact gradient of any energy of the overlay.

A crossing's ``t`` is a line-line intersection in the unfolded sleeve (paper Appendix A; the fields
are described in ``docs/contracts.md``, "Paths"): ``t = cross(P - E0, Q - P) / cross(E1 - E0, Q - P)``
where the piece's end ``P`` is the start node's unfolded position ``bary_a @ A2`` when the piece
leaves the start node (``from_a``), and ``Q`` is ``bary_b @ B2`` when it reaches the end node
(``to_b``); the other ends are bend vertices, fixed in the unfolding. Vertex passages keep their
fixed ``t``. This module holds the only implementation of that formula.
"""

from __future__ import annotations

import numpy as np
import torch

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.geodesic import PathSet
from layoutopt.overlay.record import Overlay
from layoutopt.surface.mesh import TriMesh


def bary_jacobians(mesh: TriMesh, faces: np.ndarray) -> np.ndarray:
    """Derivative of a point's barycentrics w.r.t. a displacement in its face frame.

    Parameters
    ----------
    mesh : TriMesh
    faces : (k,) int array

    Returns
    -------
    (k, 3, 2) array
        ``d bary / d (x, y)`` in the frame of each face (:attr:`TriMesh.V2`).
    """
    V2 = mesh.V2[faces]
    A = np.stack([V2[:, 1], V2[:, 2]], axis=2)  # columns p1, p2 (corner 0 at the origin)
    Ainv = np.linalg.inv(A)
    return np.concatenate([-Ainv.sum(axis=1, keepdims=True), Ainv], axis=1)


def _cross(u: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    return u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]


def crossing_parameters(paths: PathSet, bary_a: torch.Tensor, bary_b: torch.Tensor) -> torch.Tensor:
    """Every crossing's ``t`` as a differentiable function of its segment's end barycentrics.

    Parameters
    ----------
    paths : PathSet
        ``S`` segments with ``K`` crossings in total.
    bary_a, bary_b : (S, 3) float64 tensors
        Barycentrics of each segment's start and end point in its first / last sleeve face.

    Returns
    -------
    (K,) float64 tensor
        At the paths' own barycentrics this reproduces ``paths.t`` (to round-off).

    Examples
    --------
    >>> t = crossing_parameters(paths, torch.as_tensor(paths.a.bary), torch.as_tensor(paths.b.bary))
    """
    k_seg = torch.as_tensor(paths.segment)
    a2 = torch.einsum("si,sij->sj", bary_a, torch.as_tensor(paths.A2))
    b2 = torch.einsum("si,sij->sj", bary_b, torch.as_tensor(paths.B2))
    P = torch.where(torch.as_tensor(paths.from_a)[:, None], a2[k_seg], torch.as_tensor(paths.P))
    Q = torch.where(torch.as_tensor(paths.to_b)[:, None], b2[k_seg], torch.as_tensor(paths.Q))
    E2 = torch.as_tensor(paths.E2)
    E0, E1 = E2[:, 0], E2[:, 1]
    D = Q - P
    t = _cross(P - E0, D) / _cross(E1 - E0, D)
    return torch.where(torch.as_tensor(paths.vertex >= 0), torch.as_tensor(paths.t), t)


def end_barycentrics(
    mesh: TriMesh, bary: torch.Tensor, node_face: np.ndarray, ids: np.ndarray, faces: np.ndarray
) -> torch.Tensor:
    """Barycentrics of the nodes ``ids`` in ``faces``: their own (``bary[ids]``) where ``faces``
    is the node's face, else the node written in ``faces``, a face across its crease edge (a
    crease node whose path leaves on the other side; the coordinate opposite that edge is 0)."""
    b = bary[torch.as_tensor(ids)]
    other = np.flatnonzero(faces != node_face[ids])
    if not len(other):
        return b
    Fn = mesh.F[node_face[ids[other]]]
    Fe = mesh.F[faces[other]]
    match = Fe[:, :, None] == Fn[:, None, :]  # (k, 3 corners of faces, 3 corners of own face)
    col = torch.as_tensor(np.argmax(match, axis=2))
    has = torch.as_tensor(match.any(axis=2), dtype=torch.float64)
    rows = torch.as_tensor(other)
    moved = torch.gather(b[rows], 1, col) * has
    return b.index_copy(0, rows, moved)


def overlay_positions(emb: Embedding, overlay: Overlay, d: torch.Tensor) -> torch.Tensor:
    """Overlay vertex positions as a differentiable function of node displacements.

    Parameters
    ----------
    emb : Embedding
        The embedding the overlay was built from.
    overlay : Overlay
        Its overlay (provenance ``vkind``/``vref`` of every vertex).
    d : (N, 2) float64 tensor
        Displacement of each node in its face frame (zeros give the current positions). A
        boundary node moves by the component of its displacement along the boundary only, as in
        :meth:`Embedding.moved_with_transport`, so its gradient is tangent to the boundary.

    Returns
    -------
    (nv, 3) float64 tensor
    """
    mesh, paths = emb.mesh, emb.paths
    nodes = emb.nodes
    if len(emb.boundary_nodes) or emb.creases_attached:
        T, on, pinned = (torch.as_tensor(x) for x in emb.constraint_tangents())
        d = torch.where(on[:, None], (d * T).sum(dim=1, keepdim=True) * T, d)
        d = torch.where(pinned[:, None], torch.zeros_like(d), d)
    V = torch.tensor(mesh.V)  # a copy: mesh arrays are read-only, torch wants writable memory
    M = torch.as_tensor(bary_jacobians(mesh, nodes.face))
    bary = torch.as_tensor(nodes.bary) + torch.einsum("nij,nj->ni", M, d)
    corners = V[torch.as_tensor(mesh.F[nodes.face])]  # (N, 3, 3)
    node_pos = torch.einsum("ni,nij->nj", bary, corners)

    seg = emb.layout.segments
    t = crossing_parameters(
        paths,
        end_barycentrics(mesh, bary, nodes.face, seg[:, 0], paths.a.face),
        end_barycentrics(mesh, bary, nodes.face, seg[:, 1], paths.b.face),
    )
    e = mesh.E[paths.edges]
    cross_pos = (1 - t)[:, None] * V[e[:, 0]] + t[:, None] * V[e[:, 1]]

    kind, ref = overlay.vkind, overlay.vref
    X = torch.empty((len(kind), 3), dtype=torch.float64)
    for k, src in ((0, V), (1, cross_pos), (2, node_pos)):
        sel = np.flatnonzero(kind == k)
        X = X.index_copy(0, torch.as_tensor(sel), src[torch.as_tensor(ref[sel])])
    return X
