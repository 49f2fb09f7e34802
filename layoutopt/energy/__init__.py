"""Objective functions on the overlay (paper, Section 5) and their differentiable parts."""

from __future__ import annotations

import numpy as np

from layoutopt.energy.alignment import alignment_energy
from layoutopt.energy.distortion import distortion_energy
from layoutopt.energy.hencky import hencky, hencky_energy
from layoutopt.energy.objective import Evaluation, Objective, ObjectiveWeights
from layoutopt.energy.patches import HarmonicMap, PatchSystem
from layoutopt.energy.sparse_solve import SparsePattern, sparse_solve
from layoutopt.errors import EmbeddingError, SingularMatrixError


def distortion(mesh, layout, embedding, grad: bool = True) -> tuple[float, np.ndarray | None]:
    """Distortion energy of an embedding and its gradient w.r.t. the nodes' tangent displacements.

    Parameters
    ----------
    mesh : TriMesh
        Must be ``embedding.mesh``.
    layout : Layout
        Must be ``embedding.layout``.
    embedding : Embedding
    grad : bool
        Also return the gradient.

    Returns
    -------
    value : float
    grad : (num_nodes, 2) array or None
        In each node's face frame (``mesh.face_frames[face, :2]``).

    Raises
    ------
    EmbeddingError
        The embedding is invalid (the reason is in the message), or the arguments do not belong
        together.

    Examples
    --------
    >>> value, grad = distortion(emb.mesh, emb.layout, emb)
    """
    if mesh is not embedding.mesh:
        raise EmbeddingError("the mesh is not the embedding's mesh")
    if layout is not embedding.layout:
        raise EmbeddingError("the layout is not the embedding's layout")
    ev = Objective(mesh, ObjectiveWeights(w_align=0.0, w_corner=0.0)).evaluate(embedding, grad=grad)
    if not ev.valid:
        raise EmbeddingError(f"invalid embedding: {ev.reason}")
    return ev.energy, ev.grad


__all__ = [
    "Evaluation",
    "HarmonicMap",
    "Objective",
    "ObjectiveWeights",
    "PatchSystem",
    "SingularMatrixError",
    "SparsePattern",
    "alignment_energy",
    "distortion",
    "distortion_energy",
    "hencky",
    "hencky_energy",
    "sparse_solve",
]
