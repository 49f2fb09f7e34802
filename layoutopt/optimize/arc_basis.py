"""Optimization variables in which corners carry the samples of their arcs.

The paper's optimizer (Section 6) moves every node by its own VectorAdam step. With densely sampled
arcs that stalls: a corner that moves alone bends the first segment of each of its arcs, a stiff
mode whose gradient dominates and flips sign from one iteration to the next, so the corner's
normalized step averages out and it crawls (on a cube layout on a rounded cube at spacing 0.03,
a third of the step on average). :class:`ArcBasis` changes variables so that moving a corner
moves its arcs with it: a sample ``s`` at arc-length fraction ``t_s`` on the arc from corner
``a`` to corner ``b`` is displaced by its own offset ``e_s`` plus the hat-function blend of the
corners' displacements,

    ``d_s = e_s + (1 - t_s) T_sa d_a + t_s T_sb d_b``,      ``d_c = e_c`` at corners,

where ``T_sc`` (2 x 2) carries a tangent vector from corner ``c``'s face frame into sample ``s``'s
(the rotation taking one face normal to the other; any fixed invertible choice makes this an exact
change of variables, this one keeps directions tangent and lengths unchanged). In matrix form
``d = B e`` with ``B`` unit lower-triangular (samples depend on corners, corners on nothing), so
the gradient in the new variables is exactly ``B^T g``: a corner feels the pull of its arcs.
"Corner" means a layout node of valence >= 3 (``Layout.is_corner``), an arc end; a T-junction
(paper, Appendix B) is one, so it carries the two arcs of its bar like those of its stem.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from layoutopt.embedding.embedding import Embedding
from layoutopt.optimize import _arc_basis_kernels as kernels


@dataclass
class ArcBasis:
    """``B`` of the module docstring for one embedding.

    Attributes
    ----------
    sample : (k,) int64 array
        The samples (every node of valence 2), each once.
    corner : (k, 2) int64 array
        The first and last corner of each sample's arc.
    T : (k, 2, 2, 2) float64 array
        ``T[i, j]``: hat weight of corner ``j`` at sample ``i`` times the transport from the
        corner's face frame to the sample's.
    """

    sample: np.ndarray
    corner: np.ndarray
    T: np.ndarray

    @classmethod
    def of(cls, emb: Embedding) -> ArcBasis:
        """The basis of ``emb``, with hat weights from the current lengths of its segments.

        Examples
        --------
        >>> B = ArcBasis.of(emb)
        >>> d = B.apply(e)        # node displacements from the variables
        >>> g_e = B.transpose(g)  # gradient w.r.t. the variables
        """
        lay = emb.layout
        seg, arc, lengths = lay.segments, lay.segment_arc, emb.paths.lengths
        # Segments come grouped by arc, in order along it: a sample ends one segment, and its arc
        # runs from the start of the arc's first segment to the end of its last one.
        first = np.searchsorted(arc, np.arange(lay.num_arcs))
        last = np.append(first[1:], len(seg)) - 1
        total = np.cumsum(lengths)
        upto = total - (total[first] - lengths[first])[arc]  # arc length up to each segment's end
        inner = np.flatnonzero(~lay.is_corner[seg[:, 1]])
        a = arc[inner]
        t = upto[inner] / upto[last[a]]
        sample = seg[inner, 1]
        corner = np.stack([seg[first[a], 0], seg[last[a], 1]], axis=1)
        frames = emb.mesh.face_frames[emb.nodes.face]
        # both corners' transports in one call: (2k, 2, 2), first corners then last corners
        k = len(sample)
        T = frame_transport(frames[corner.T.ravel()], frames[np.tile(sample, 2)])
        T = np.ascontiguousarray(T.reshape(2, k, 2, 2).transpose(1, 0, 2, 3))
        T *= np.stack([1.0 - t, t], axis=1)[:, :, None, None]
        return cls(sample, corner, T)

    def apply(self, e: np.ndarray) -> np.ndarray:
        """``B e``: node displacements (N, 2) from the variables ``e`` (N, 2)."""
        return kernels.apply(self.T, self.sample, self.corner, np.ascontiguousarray(e, np.float64))

    def transpose(self, g: np.ndarray) -> np.ndarray:
        """``B^T g``: the gradient w.r.t. the variables from the gradient ``g`` (N, 2) w.r.t. the
        node displacements."""
        return kernels.transpose(
            self.T, self.sample, self.corner, np.ascontiguousarray(g, np.float64)
        )


def frame_transport(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(k, 2, 2) maps of tangent coordinates from the frames ``src`` to the frames ``dst``.

    Parameters
    ----------
    src, dst : (k, 3, 3) arrays
        Face frames (rows ``x``, ``y``, normal; :attr:`TriMesh.face_frames`).

    Returns
    -------
    (k, 2, 2) array
        ``dst[:, :2] R src[:, :2]^T`` with ``R`` the smallest rotation taking the ``src`` normal
        to the ``dst`` normal (a rotation in the plane for equal normals). Opposite normals have
        no smallest rotation; they get the half turn about ``src``'s ``x`` axis.
    """
    n, m = src[:, 2], dst[:, 2]
    v = np.cross(n, m)
    c = np.einsum("ij,ij->i", n, m)
    K = np.zeros((len(n), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    # Rodrigues with sin and 1 - cos folded in: R = I + K + K^2 / (1 + c).
    opposite = c <= -1.0 + 1e-9
    scale = np.where(opposite, 0.0, 1.0 / np.where(opposite, 1.0, 1.0 + c))
    R = np.eye(3) + K + (K @ K) * scale[:, None, None]
    x = src[:, 0]
    R[opposite] = 2.0 * np.einsum("ki,kj->kij", x[opposite], x[opposite]) - np.eye(3)
    return kernels.transport(
        np.ascontiguousarray(dst[:, :2]), np.ascontiguousarray(R), np.ascontiguousarray(src[:, :2])
    )
