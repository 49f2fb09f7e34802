"""An embedding moved to another triangulation of its surface, checked (paper Section 7.3).

:func:`transfer_valid` is :func:`~layoutopt.embedding.transfer.transfer` (nodes to their closest
points, sleeves along the old paths, so every arc keeps its homotopy class) with the overlay's
validity check, which the embedding stage cannot run itself.
"""

from __future__ import annotations

from layoutopt.embedding.embedding import Embedding
from layoutopt.embedding.transfer import transfer
from layoutopt.errors import EmbeddingError
from layoutopt.overlay.overlay import build_overlay
from layoutopt.surface.mesh import TriMesh


def transfer_valid(embedding: Embedding, mesh: TriMesh) -> Embedding:
    """:func:`~layoutopt.embedding.transfer.transfer`, checked by the overlay.

    Raises
    ------
    EmbeddingError
        The transferred embedding is invalid; the one-line message is the overlay's reason
        (which arcs cross or touch, or where the cyclic order changed).
    MeshError
        The meshes are not one surface in one frame.
    """
    moved = transfer(embedding, mesh)
    overlay = build_overlay(moved)
    if not overlay.is_valid:
        raise EmbeddingError(
            f"transfer to {mesh.name} ({mesh.num_faces} faces) is invalid: {overlay.reason}"
        )
    return moved
