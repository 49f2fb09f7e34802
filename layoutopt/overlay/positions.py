"""Overlay vertex positions as a differentiable function of the nodes (paper, Sections 4.1 and 5).

The chain: node tangent displacements ``d (N, 2)`` in each node's face frame -> barycentrics ->
node positions and crossing parameters ``t`` -> overlay vertex positions. Everything
combinatorial (sleeves, crossed edges, the overlay's connectivity) is fixed at ``d = 0``; the
positions are exact functions of ``d`` for that combinatorics, so their transpose (the backward
pass, by hand: the chain is linear in ``d`` but for ``t``) gives the exact gradient of any energy
of the overlay. Numpy runs the chain and its transpose: as a torch graph of a few dozen small
operations it cost three times as much, most of it the autograd engine (``docs/measurements.md``).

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
from torch.autograd.function import once_differentiable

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


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]


def _dcross(u: np.ndarray) -> np.ndarray:
    """``(k, 2)`` gradient of ``cross(w, u)`` w.r.t. ``w``; ``-_dcross(w)`` is that of
    ``cross(w, u)`` w.r.t. ``u``."""
    return np.stack([u[:, 1], -u[:, 0]], axis=1)


def _scatter(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """``(n, c)`` sums of the rows ``values (k, c)`` by ``index (k,)``."""
    return np.stack([np.bincount(index, v, n) for v in values.T], axis=1)


class _Crossings:
    """Every crossing's ``t`` from its segment's end barycentrics, and the gradient of ``t``
    (the module docstring's formula; the backward pass is its derivative by hand)."""

    def __init__(self, paths: PathSet, bary_a: np.ndarray, bary_b: np.ndarray):
        self.paths = paths
        k_seg = paths.segment
        a2 = np.einsum("si,sij->sj", bary_a, paths.A2)
        b2 = np.einsum("si,sij->sj", bary_b, paths.B2)
        P = np.where(paths.from_a[:, None], a2[k_seg], paths.P)
        Q = np.where(paths.to_b[:, None], b2[k_seg], paths.Q)
        E0, E1 = paths.E2[:, 0], paths.E2[:, 1]
        self.D = Q - P
        self.u = P - E0
        self.e = E1 - E0
        self.den = _cross(self.e, self.D)
        self.free = paths.vertex < 0  # vertex passages keep their fixed t
        with np.errstate(divide="ignore", invalid="ignore"):
            t = _cross(self.u, self.D) / self.den
        self._t = t
        self.t = np.where(self.free, t, paths.t)

    def backward(self, g_t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gradients ``(S, 3)`` w.r.t. ``bary_a`` and ``bary_b`` from the gradient ``(K,)`` of
        ``t``."""
        paths, S = self.paths, len(self.paths.A2)
        g = np.where(self.free, g_t, 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(self.free, g / self.den, 0.0)[:, None]
        # t = cross(u, D) / cross(e, D) with u = P - E0, D = Q - P
        t = np.where(self.free, self._t, 0.0)[:, None]
        g_D = g * (-_dcross(self.u) + t * _dcross(self.e))
        g_P = g * _dcross(self.D) - g_D
        fa, tb = paths.from_a, paths.to_b
        g_a2 = _scatter(paths.segment[fa], g_P[fa], S)
        g_b2 = _scatter(paths.segment[tb], g_D[tb], S)
        return (
            np.einsum("sj,sij->si", g_a2, paths.A2),
            np.einsum("sj,sij->si", g_b2, paths.B2),
        )


class _CrossingParameters(torch.autograd.Function):
    """``(bary_a, bary_b) -> t`` by :class:`_Crossings`."""

    @staticmethod
    def forward(ctx, bary_a, bary_b, paths):
        ctx.crossings = _Crossings(paths, bary_a.detach().numpy(), bary_b.detach().numpy())
        return torch.from_numpy(ctx.crossings.t)

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        g_a, g_b = ctx.crossings.backward(g.numpy())
        return torch.from_numpy(g_a), torch.from_numpy(g_b), None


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
    return _CrossingParameters.apply(bary_a, bary_b, paths)


class _EndBarycentrics:
    """Barycentrics of the nodes ``ids`` in ``faces``: their own where ``faces`` is the node's
    face, else the node written in ``faces``, a face across its crease edge (a crease node whose
    path leaves on the other side; the coordinate opposite that edge is 0). A linear map of the
    nodes' barycentrics."""

    def __init__(self, mesh: TriMesh, node_face: np.ndarray, ids: np.ndarray, faces: np.ndarray):
        self.ids, self.num_nodes = ids, len(node_face)
        self.other = np.flatnonzero(faces != node_face[ids])
        Fn = mesh.F[node_face[ids[self.other]]]
        Fe = mesh.F[faces[self.other]]
        match = Fe[:, :, None] == Fn[:, None, :]  # (k, 3 corners of faces, 3 of the own face)
        self.col = np.argmax(match, axis=2)
        self.has = match.any(axis=2).astype(np.float64)

    def apply(self, bary: np.ndarray) -> np.ndarray:
        """``(len(ids), 3)`` end barycentrics from the nodes' ``bary (N, 3)``."""
        b = bary[self.ids]
        if len(self.other):
            b[self.other] = np.take_along_axis(b[self.other], self.col, 1) * self.has
        return b

    def transpose(self, g: np.ndarray) -> np.ndarray:
        """``(N, 3)`` gradient w.r.t. the nodes' barycentrics from that ``(len(ids), 3)`` of the
        end barycentrics."""
        g = g.copy()
        if len(self.other):
            moved = np.zeros((len(self.other), 3))
            rows = np.repeat(np.arange(len(self.other)), 3)
            np.add.at(moved, (rows, self.col.ravel()), (g[self.other] * self.has).ravel())
            g[self.other] = moved
        return _scatter(self.ids, g, self.num_nodes)


class _Positions:
    """The chain ``d -> X`` of :func:`overlay_positions` at one ``d``, with its transpose."""

    def __init__(self, emb: Embedding, overlay: Overlay, d: np.ndarray):
        mesh, paths, nodes = emb.mesh, emb.paths, emb.nodes
        self.constraint = None
        if len(emb.boundary_nodes) or emb.creases_attached:
            self.constraint = emb.constraint_tangents()
            d = self._project(d)
        self.M = bary_jacobians(mesh, nodes.face)
        bary = nodes.bary + np.einsum("nij,nj->ni", self.M, d)
        self.corners = mesh.V[mesh.F[nodes.face]]  # (N, 3, 3)
        node_pos = np.einsum("ni,nij->nj", bary, self.corners)
        seg = emb.layout.segments
        self.ends = (
            _EndBarycentrics(mesh, nodes.face, seg[:, 0], paths.a.face),
            _EndBarycentrics(mesh, nodes.face, seg[:, 1], paths.b.face),
        )
        self.crossings = _Crossings(paths, *(end.apply(bary) for end in self.ends))
        t = self.crossings.t
        e = mesh.E[paths.edges]
        V0, V1 = mesh.V[e[:, 0]], mesh.V[e[:, 1]]
        self.edge = V1 - V0
        cross_pos = (1 - t)[:, None] * V0 + t[:, None] * V1
        kind, ref = overlay.vkind, overlay.vref
        self.rows = [np.flatnonzero(kind == k) for k in (1, 2)]
        self.refs = [ref[r] for r in self.rows]
        X = np.empty((len(kind), 3))
        for r, src in zip(self.rows, (cross_pos, node_pos)):
            X[r] = src[ref[r]]
        sel = np.flatnonzero(kind == 0)
        X[sel] = mesh.V[ref[sel]]
        self.X = X

    def _project(self, d: np.ndarray) -> np.ndarray:
        """A boundary or crease node's component along its curve; a pinned node's zero (the
        projection is symmetric, so the same map serves the gradient)."""
        T, on, pinned = self.constraint
        d = np.where(on[:, None], (d * T).sum(axis=1, keepdims=True) * T, d)
        return np.where(pinned[:, None], 0.0, d)

    def transpose(self, gX: np.ndarray) -> np.ndarray:
        """``(N, 2)`` gradient w.r.t. ``d`` from the gradient ``(nv, 3)`` w.r.t. ``X``."""
        (r1, r2), (ref1, ref2) = self.rows, self.refs
        K, N = len(self.edge), len(self.M)
        g_t = np.bincount(ref1, np.einsum("kj,kj->k", gX[r1], self.edge[ref1]), K)
        g_node = _scatter(ref2, gX[r2], N)
        g_bary = np.einsum("nj,nij->ni", g_node, self.corners)
        for end, g in zip(self.ends, self.crossings.backward(g_t)):
            g_bary += end.transpose(g)
        g_d = np.einsum("ni,nij->nj", g_bary, self.M)
        return g_d if self.constraint is None else self._project(g_d)


class _OverlayPositions(torch.autograd.Function):
    """``d -> X`` by :class:`_Positions`."""

    @staticmethod
    def forward(ctx, d, emb, overlay):
        ctx.chain = _Positions(emb, overlay, d.detach().numpy())
        return torch.from_numpy(ctx.chain.X)

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        return torch.from_numpy(ctx.chain.transpose(g.numpy())), None, None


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
    return _OverlayPositions.apply(d, emb, overlay)
