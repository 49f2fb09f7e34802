"""Per-face 3D geometry of the overlay shared by the distortion, Hencky and harmonic-map code:
double areas, corner dot products and cotangents, differentiable in the positions.

Degenerate faces (twice the 3D area below ``DEGENERATE_TOL`` times the squared longest edge) are
kept: their double area is floored at that value for the cotangent weights, the Jacobian and the
area weight, which keeps everything finite (and large), and they are counted in the stats. A face
whose three vertices coincide raises :class:`~layoutopt.errors.EmbeddingError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.autograd.function import once_differentiable

from layoutopt.energy._face_kernels import geometry_backward, geometry_forward
from layoutopt.errors import EmbeddingError

#: A face is degenerate when twice its area is at most this times its squared longest edge.
DEGENERATE_TOL = 1e-12


@dataclass
class FaceGeometry:
    """Per-face 3D quantities shared by the distortion and Hencky energies.

    Attributes
    ----------
    double_area : (nf,) float64 tensor
        Twice the face area, floored for degenerate faces (see the module docstring).
    dots : (nf, 3) float64 tensor
        At corner ``k``, the dot product of the two edges leaving it.
    cot : (nf, 3) float64 tensor
        Cotangent of the angle at corner ``k``, ``dots / double_area``.
    degenerate : (nf,) bool array
        Faces whose area was floored.
    """

    double_area: torch.Tensor
    dots: torch.Tensor
    cot: torch.Tensor
    degenerate: np.ndarray


def safe_norm(v: torch.Tensor) -> torch.Tensor:
    """Euclidean norm over the last axis with a zero (not NaN) gradient at the zero vector."""
    sq = (v * v).sum(-1)
    pos = sq > 0
    return torch.where(
        pos, torch.sqrt(torch.where(pos, sq, torch.ones_like(sq))), torch.zeros_like(sq)
    )


def face_geometry(X: torch.Tensor, F: np.ndarray | torch.Tensor) -> FaceGeometry:
    """Double areas, corner dot products and cotangents of the faces ``F (nf, 3)`` of ``X (nv, 3)``.

    Differentiable in ``X``; values and derivatives come from numba kernels
    (:mod:`layoutopt.energy._face_kernels`).

    Raises
    ------
    EmbeddingError
        A face whose three vertices coincide (nothing finite can be computed for it).
    """
    Xn = np.ascontiguousarray(X.detach().numpy())
    Fn = np.ascontiguousarray(F.numpy() if isinstance(F, torch.Tensor) else F, dtype=np.int64)
    A2, dots, degenerate, lmax2 = geometry_forward(Xn, Fn, DEGENERATE_TOL)
    if (lmax2 == 0).any():
        raise EmbeddingError(
            f"overlay face {int(np.flatnonzero(lmax2 == 0)[0])} has three coincident vertices"
        )
    A2_t, dots_t, cot_t = _FaceGeometry.apply(X, (Xn, Fn, A2, dots, degenerate))
    return FaceGeometry(A2_t, dots_t, cot_t, degenerate)


class _FaceGeometry(torch.autograd.Function):
    """``X -> (A2, dots, cot)`` with the kernel's values (computed by :func:`face_geometry`)."""

    @staticmethod
    def forward(ctx, X, arrays):
        ctx.arrays = arrays
        _, _, A2, dots, _ = arrays
        return torch.from_numpy(A2), torch.from_numpy(dots), torch.from_numpy(dots / A2[:, None])

    @staticmethod
    @once_differentiable
    def backward(ctx, gA2, gdots, gcot):
        Xn, Fn, A2, dots, degenerate = ctx.arrays

        def arr(g, shape):
            return np.zeros(shape) if g is None else np.ascontiguousarray(g.numpy())

        gX = geometry_backward(
            Xn,
            Fn,
            A2,
            dots,
            degenerate,
            DEGENERATE_TOL,
            arr(gA2, A2.shape),
            arr(gdots, dots.shape),
            arr(gcot, dots.shape),
        )
        return torch.from_numpy(gX), None
