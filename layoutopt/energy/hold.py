"""A soft hold of the layout's corners near given points: the tie between the surfaces of a pair.

The paper embeds one layout on two surfaces and optimizes each for its own distortion (Section
7.6): the layout is the only tie between them, so on a non-isometric pair the corners of B drift
away from the images of A's as both runs go on (a blob stretched 1.5x: the map's p95 error
0.005 at the warped projection, 0.041 after 40 iterations of each; ``docs/evaluation.md``,
"Non-isometric pairs"). Correspondence asks for the opposite trade: B's patches as
undistorted as they can be *while* its corners stay where the evidence of the correspondence
puts them (the warp of A onto B, :mod:`layoutopt.correspond.warp`). The hold is that evidence
as a term of B's objective,

    E_hold = w * mean_c |x_c - a_c|^2 / s^2,    s^2 = area / num_patches,

over the corners ``c`` (nodes of valence >= 3: T-junctions included, arc samples not, so arcs
still straighten between them), ``a_c`` their anchor points, ``s`` the size of a mean patch.
Like the distortion term, which integrates over the surface of unit area, the hold is a mean,
so the balance of the two does not depend on the number of patches: every corner one patch size
off its anchor costs ``w``, as much as a distortion of 1 everywhere. Its gradient is exact and
closed-form: a node moves with its tangent displacement ``d`` along its face's frame,
``x = x0 + d_0 e_0 + d_1 e_1``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.errors import EmbeddingError


@dataclass(frozen=True)
class CornerHold:
    """Anchor points of a layout's corners and the weight that holds them there.

    Attributes
    ----------
    anchors : (num_corners, 3) float64
        One point per corner, in the order of ``numpy.flatnonzero(layout.is_corner)`` (the order
        resampling keeps), in the mesh's coordinates.
    weight : float
        ``w`` of the module docstring.
    """

    anchors: np.ndarray
    weight: float = 1.0

    def __post_init__(self) -> None:
        a = np.asarray(self.anchors, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != 3 or not np.isfinite(a).all():
            raise ValueError(f"hold anchors must be finite (k, 3) points, got shape {a.shape}")
        if not (np.isfinite(self.weight) and self.weight >= 0):
            raise ValueError(f"hold weight must be finite and >= 0, got {self.weight}")
        object.__setattr__(self, "anchors", a)

    @classmethod
    def at_corners(cls, emb: Embedding, weight: float = 1.0) -> CornerHold:
        """A hold whose anchors are ``emb``'s own corner positions."""
        corners = np.flatnonzero(emb.layout.is_corner)
        return cls(emb.nodes[corners].positions(emb.mesh), weight)

    def energy(self, emb: Embedding) -> tuple[float, np.ndarray]:
        """The term and its gradient w.r.t. every node's tangent displacement.

        Parameters
        ----------
        emb : Embedding
            An embedding of the layout the anchors belong to.

        Returns
        -------
        value : float
            ``E_hold`` (weight included).
        grad : (num_nodes, 2) float64
            ``d E_hold / d d`` in each node's face frame (zero at arc samples).
        """
        lay, mesh = emb.layout, emb.mesh
        corners = np.flatnonzero(lay.is_corner)
        if len(corners) != len(self.anchors):
            raise EmbeddingError(
                f"the hold has {len(self.anchors)} anchors for a layout of {len(corners)} corners"
            )
        scale2 = mesh.total_area / max(lay.num_patches, 1)
        points = emb.nodes[corners]
        r = points.positions(mesh) - self.anchors
        k = len(corners)
        value = self.weight * float((r * r).sum()) / (k * scale2)
        frames = mesh.face_frames[points.face, :2]  # (k, 2, 3): the rows e_0, e_1
        grad = np.zeros((lay.num_nodes, 2))
        grad[corners] = (2.0 * self.weight / (k * scale2)) * np.einsum("kij,kj->ki", frames, r)
        return value, grad
