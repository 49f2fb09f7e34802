"""Differentiable sparse linear solve for torch on the CPU (the harmonic maps of paper Section 5.1).

torch has no sparse factorization on the CPU, so :func:`sparse_solve` wraps scipy's SuperLU in a
:class:`torch.autograd.Function`. The matrix is given by its nonzero values on a fixed sparsity
pattern (:class:`SparsePattern`, built once per pattern); one factorization per call serves the
forward solve of all right-hand sides together (u and v of the harmonic map, Section 5.1) and the
adjoint solve of the backward pass. With ``A x = b`` and upstream gradient ``g = dL/dx``:

* ``lam = A^{-T} g`` (the same factorization, transposed solve) is ``dL/db``;
* ``dL/dA[i, j] = -sum_c lam[i, c] x[j, c]``, gathered at the pattern's entries only, so the
  gradient of the values is a vector of length ``nnz``, never a dense ``n x n`` matrix (which is
  what ``torch.sparse.mm`` over the values would build).

The solver does not need symmetry or definiteness, only a nonsingular matrix; the fill-reducing
ordering is chosen for symmetric patterns (``MMD_AT_PLUS_A``), which is what the cotangent
Laplacians of the energies produce.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
import torch
from torch.autograd.function import once_differentiable

from layoutopt.errors import SingularMatrixError


class SparsePattern:
    """Fixed sparsity pattern of an ``n x n`` matrix, with its CSC layout precomputed.

    Parameters
    ----------
    rows, cols : (nnz,) array of int
        Entry positions; each ``(row, col)`` pair must occur once. Entry ``k`` of a values vector
        belongs to position ``(rows[k], cols[k])``.
    n : int
        Matrix size.
    csc_order : (nnz,) array of int, optional
        The entries in column-major order (by column, then row), when the caller has it; checked
        in linear time instead of sorted.

    Raises
    ------
    ValueError
        Out-of-range or repeated positions, or a ``csc_order`` that is not column-major.
    """

    def __init__(self, rows: np.ndarray, cols: np.ndarray, n: int, csc_order=None):
        rows = np.asarray(rows, dtype=np.int64).ravel()
        cols = np.asarray(cols, dtype=np.int64).ravel()
        if rows.shape != cols.shape:
            raise ValueError(f"rows {rows.shape} and cols {cols.shape} differ in length")
        if len(rows) and (min(rows.min(), cols.min()) < 0 or max(rows.max(), cols.max()) >= n):
            raise ValueError(f"a pattern position is outside the {n} x {n} matrix")
        # CSC stores column by column with increasing rows inside a column.
        if csc_order is None:
            order = np.lexsort((rows, cols))
        else:
            order = np.asarray(csc_order, dtype=np.int64).ravel()
            nnz = len(rows)
            if order.shape != rows.shape or (
                nnz
                and (
                    order.min() < 0
                    or order.max() >= nnz
                    or (np.bincount(order, minlength=nnz) != 1).any()
                )
            ):
                raise ValueError("csc_order is not a permutation of the entries")
        key = cols[order] * n + rows[order]
        if len(key) > 1 and (np.diff(key) <= 0).any():
            i = int(np.flatnonzero(np.diff(key) <= 0)[0])
            if key[i + 1] < key[i]:
                raise ValueError("csc_order does not list the entries by column, then row")
            k = int(order[i])
            raise ValueError(f"pattern position ({rows[k]}, {cols[k]}) occurs more than once")
        self.n = int(n)
        self.nnz = len(rows)
        self.rows = rows
        self.cols = cols
        self._order = order
        self._indices = rows[order].astype(np.int32)
        self._indptr = np.searchsorted(cols[order], np.arange(n + 1)).astype(np.int32)
        self._rows_t = torch.from_numpy(rows)
        self._cols_t = torch.from_numpy(cols)

    def to_scipy(self, values: np.ndarray) -> sp.csc_matrix:
        """The matrix with the given ``(nnz,)`` values as a scipy CSC matrix."""
        data = np.asarray(values, dtype=np.float64)[self._order]
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))

    def factorize(self, values: np.ndarray) -> sla.SuperLU:
        """SuperLU factorization of the matrix; raises :class:`SingularMatrixError` if singular."""
        try:
            return sla.splu(self.to_scipy(values), permc_spec="MMD_AT_PLUS_A")
        except RuntimeError as exc:  # SuperLU reports "Factor is exactly singular"
            raise SingularMatrixError(f"sparse {self.n} x {self.n} system: {exc}") from None


class _SparseSolve(torch.autograd.Function):
    @staticmethod
    def forward(ctx, values: torch.Tensor, rhs: torch.Tensor, pattern: SparsePattern):
        lu = pattern.factorize(values.detach().numpy())
        b = rhs.detach().numpy()
        x = torch.from_numpy(lu.solve(np.ascontiguousarray(b)))
        ctx.lu = lu
        ctx.pattern = pattern
        ctx.save_for_backward(x)
        return x

    @staticmethod
    @once_differentiable
    def backward(ctx, grad_x: torch.Tensor):
        (x,) = ctx.saved_tensors
        pattern = ctx.pattern
        lam = torch.from_numpy(ctx.lu.solve(np.ascontiguousarray(grad_x.numpy()), trans="T"))
        grad_values = None
        if ctx.needs_input_grad[0]:
            prod = lam[pattern._rows_t] * x[pattern._cols_t]
            grad_values = -(prod.sum(1) if prod.ndim == 2 else prod)
        grad_rhs = lam if ctx.needs_input_grad[1] else None
        return grad_values, grad_rhs, None


def sparse_solve(values: torch.Tensor, rhs: torch.Tensor, pattern: SparsePattern) -> torch.Tensor:
    """Solve ``A x = rhs`` for ``A`` given by ``values`` on ``pattern``, differentiably.

    Parameters
    ----------
    values : (nnz,) float64 tensor
        Matrix entries, ``A[pattern.rows[k], pattern.cols[k]] = values[k]``.
    rhs : (n,) or (n, c) float64 tensor
        Right-hand side(s); all columns share one factorization.
    pattern : SparsePattern
        The fixed sparsity pattern.

    Returns
    -------
    (n,) or (n, c) float64 tensor
        The solution, differentiable in ``values`` and ``rhs`` (first order).

    Raises
    ------
    SingularMatrixError
        The matrix is exactly singular.
    """
    if values.dtype != torch.float64 or rhs.dtype != torch.float64:
        raise TypeError("sparse_solve works in float64")
    if values.shape != (pattern.nnz,):
        raise ValueError(f"values has shape {tuple(values.shape)}, expected ({pattern.nnz},)")
    if rhs.shape[0] != pattern.n or rhs.ndim not in (1, 2):
        raise ValueError(
            f"rhs has shape {tuple(rhs.shape)}, expected ({pattern.n},) or ({pattern.n}, c)"
        )
    if pattern.n == 0:
        return rhs.clone()
    return _SparseSolve.apply(values, rhs, pattern)
