"""A scalar energy term whose value and exact gradient a kernel computed in one pass, joined to
torch's autograd (the alignment and corner terms)."""

from __future__ import annotations

import numpy as np
import torch
from torch.autograd.function import once_differentiable


def precomputed_term(X: torch.Tensor, value: float, grad: np.ndarray) -> torch.Tensor:
    """The term as a differentiable function of ``X``.

    Parameters
    ----------
    X : (nv, 3) float64 tensor
        The positions the term was evaluated at.
    value : float
        The term's value there.
    grad : (nv, 3) float64 array
        Its gradient w.r.t. ``X`` there.

    Returns
    -------
    torch.Tensor
        Scalar (float64) ``value``; its backward pass hands ``grad`` to ``X``.
    """
    return _Precomputed.apply(X, value, grad)


class _Precomputed(torch.autograd.Function):
    @staticmethod
    def forward(ctx, X, value, grad):
        ctx.grad = grad
        return torch.tensor(value, dtype=torch.float64)

    @staticmethod
    @once_differentiable
    def backward(ctx, g):
        return g * torch.from_numpy(ctx.grad), None, None
