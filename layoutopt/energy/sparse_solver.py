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

A pattern declared ``symmetric`` (the interior cotangent Laplacians, which are symmetric positive
definite: each face adds a Gram matrix of its edge vectors over its positive double area) is
factored by :class:`EnvelopeCholesky` instead: a reverse Cuthill-McKee ordering computed once per
pattern and a Cholesky factorization in the envelope of the reordered matrix, block by block.
The patch systems are block-diagonal (one block per patch), and the blocks are factored and
solved in parallel with ``--threads`` threads; on the 6k and 17k bunnies (a few hundred unknowns
per patch) this needs a fraction of SuperLU's time, most of which goes to the ordering and
bookkeeping rather than to arithmetic. A block whose envelope would be too large (a patch of many
thousands of unknowns: :data:`ENVELOPE_MAX_WORK`) is factored by SuperLU on its own, with the
COLAMD ordering (on a 9,600-unknown patch 36 ms against 540 ms with ``MMD_AT_PLUS_A``, whose
ordering dominates). SuperLU of the whole matrix remains the fallback, used whenever the values
are not exactly symmetric or a pivot is not positive (a matrix that round-off or degenerate faces
made indefinite, or a singular one, which SuperLU then reports).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla
import torch
from torch.autograd.function import once_differentiable

from layoutopt.energy import _solver_kernels as solver_kernels
from layoutopt.errors import SingularMatrixError

#: Largest factorization work (multiply-adds) of one diagonal block (a patch) of an
#: :class:`EnvelopeCholesky`; a larger envelope (a patch of many thousands of unknowns, whose
#: bandwidth grows with its diameter) is left to SuperLU, whose fill-reducing ordering wins there.
#: The blocks are independent, so the work of the whole system does not matter: a 300k-face
#: surface with 150 patches has about 1,000 unknowns and 1e6 multiply-adds per patch.
ENVELOPE_MAX_WORK = 2e7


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
    symmetric : bool
        The pattern is symmetric and every matrix on it is meant to be symmetric positive
        definite: :meth:`solver` tries :class:`EnvelopeCholesky` first (module docstring).

    Raises
    ------
    ValueError
        Out-of-range or repeated positions, a ``csc_order`` that is not column-major, or a
        ``symmetric`` pattern that is not.
    """

    def __init__(
        self, rows: np.ndarray, cols: np.ndarray, n: int, csc_order=None, symmetric: bool = False
    ):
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
        self.symmetric = bool(symmetric)
        self._transpose = None
        self._envelope = None
        if self.symmetric:
            # Row-major rank p and column-major rank p name transposed positions.
            rkey = rows * n + cols
            if len(rkey) > 1 and (rkey[1:] < rkey[:-1]).any():
                csr = np.lexsort((cols, rows))
            else:
                csr = np.arange(self.nnz)  # already row-major (the Laplacians' patterns)
            transpose = np.empty(self.nnz, np.int64)
            transpose[csr] = order
            if (rows[transpose] != cols).any() or (cols[transpose] != rows).any():
                raise ValueError("a pattern declared symmetric is not")
            self._transpose = transpose

    def to_scipy(self, values: np.ndarray) -> sp.csc_matrix:
        """The matrix with the given ``(nnz,)`` values as a scipy CSC matrix."""
        data = np.asarray(values, dtype=np.float64)[self._order]
        return sp.csc_matrix((data, self._indices, self._indptr), shape=(self.n, self.n))

    def factorize(self, values: np.ndarray, permc_spec: str = "MMD_AT_PLUS_A") -> sla.SuperLU:
        """SuperLU factorization of the matrix (column ordering ``permc_spec``); raises
        :class:`SingularMatrixError` if singular."""
        try:
            return sla.splu(self.to_scipy(values), permc_spec=permc_spec)
        except RuntimeError as exc:  # SuperLU reports "Factor is exactly singular"
            raise SingularMatrixError(f"sparse {self.n} x {self.n} system: {exc}") from None

    def solver(self, values: np.ndarray):
        """A factorization of the matrix with an ``lu.solve(b, trans=...)`` method:
        :class:`EnvelopeCholesky` for a symmetric pattern when it applies (module docstring),
        :meth:`factorize` otherwise; raises :class:`SingularMatrixError` if singular."""
        values = np.ascontiguousarray(values, dtype=np.float64)
        if self.symmetric and self.n > 0:
            env = self._symbolic()
            if env is not None and np.array_equal(values, values[self._transpose]):
                cholesky = (
                    solver_kernels.cholesky if _parallel() else solver_kernels.cholesky_serial
                )
                L, bad = cholesky(
                    values, env.lower, env.pos, env.first, env.ptr, env.block_lo, env.block_hi
                )
                if bad < 0:
                    # the large blocks are SPD as well; SuperLU reports a singular one
                    large = [sub.factorize(values[k], "COLAMD") for _, k, sub in env.large]
                    return EnvelopeCholesky(env, L, large)
        return self.factorize(values)

    def _symbolic(self) -> Envelope | None:
        """The :class:`Envelope` of the pattern, ``None`` when a row has no diagonal entry
        (computed once)."""
        if self._envelope is None:
            from scipy.sparse.csgraph import reverse_cuthill_mckee

            # The structure in CSR (rows of the transposed CSC arrays: the pattern is symmetric).
            A = sp.csr_matrix(
                (np.ones(self.nnz), self._indices, self._indptr), shape=(self.n, self.n)
            )
            perm = np.asarray(reverse_cuthill_mckee(A, symmetric_mode=True), dtype=np.int64)
            iperm = np.empty(self.n, np.int64)
            iperm[perm] = np.arange(self.n)
            r, c = iperm[self.rows], iperm[self.cols]
            first = solver_kernels.profile(r, c, self.n)
            self._envelope = False
            if (first <= np.arange(self.n)).all():
                self._envelope = Envelope.of(r, c, first, perm)
        return self._envelope or None


class Envelope:
    """Symbolic part of an :class:`EnvelopeCholesky`: a reverse Cuthill-McKee ordering and the
    envelope of the reordered lower triangle, split into its diagonal blocks.

    Reverse Cuthill-McKee numbers each connected component (a patch's interior) in one run, so a
    block-diagonal matrix keeps its blocks apart. A block whose envelope work exceeds
    :data:`ENVELOPE_MAX_WORK` is left out of the envelope and factored by SuperLU on its own
    (``large``).

    Attributes
    ----------
    first, ptr, lower, pos : int64 arrays
        :func:`~layoutopt.energy._solver_kernels.envelope` of the small blocks.
    perm : (n,) int64 array
        Unknown of each reordered row.
    block_lo, block_hi : (b,) int64 arrays
        Reordered rows of the small blocks.
    large : list of ((m,) int64 array, (k,) int64 array, SparsePattern)
        Per large block: its unknowns, the pattern entries among them and their pattern.
    """

    def __init__(self, first, ptr, lower, pos, perm, block_lo, block_hi, large):
        self.first, self.ptr, self.lower, self.pos = first, ptr, lower, pos
        self.perm, self.block_lo, self.block_hi, self.large = perm, block_lo, block_hi, large

    @classmethod
    def of(cls, r: np.ndarray, c: np.ndarray, first: np.ndarray, perm: np.ndarray) -> Envelope:
        """The envelope of the pattern with reordered entry rows ``r`` and columns ``c``, row
        profile ``first`` (:func:`~layoutopt.energy._solver_kernels.profile`) and ordering
        ``perm``."""
        start = solver_kernels.blocks(first)
        small = solver_kernels.block_work(first, start) <= ENVELOPE_MAX_WORK
        lo, hi = start[:-1], start[1:]
        block_of_row = np.repeat(np.arange(len(lo)), hi - lo)
        ptr, lower, pos = solver_kernels.envelope(r, c, first, small[block_of_row])
        large = []
        for b in np.flatnonzero(~small):
            entries = np.flatnonzero(block_of_row[r] == b)
            sub = SparsePattern(r[entries] - lo[b], c[entries] - lo[b], int(hi[b] - lo[b]))
            large.append((perm[lo[b] : hi[b]], entries, sub))
        return cls(first, ptr, lower, pos, perm, lo[small], hi[small], large)


class EnvelopeCholesky:
    """``A = P^T L L^T P`` of a symmetric positive definite matrix, ``L`` in envelope storage
    (:mod:`layoutopt.energy._solver_kernels`) on the small blocks of ``envelope`` and SuperLU
    factorizations ``large`` of the others; :meth:`solve` mirrors ``SuperLU.solve``."""

    def __init__(self, envelope: Envelope, L: np.ndarray, large: list[sla.SuperLU]):
        self.envelope, self.L, self.large = envelope, L, large

    def solve(self, rhs: np.ndarray, trans: str = "N") -> np.ndarray:
        """``A^{-1} rhs`` for ``(n,)`` or ``(n, c)`` right-hand sides (``trans`` is accepted
        and ignored: ``A`` is symmetric)."""
        b = np.asarray(rhs, dtype=np.float64)
        b2 = np.ascontiguousarray(b.reshape(len(b), -1))
        e = self.envelope
        solve = solver_kernels.solve if _parallel() else solver_kernels.solve_serial
        x = solve(self.L, e.first, e.ptr, e.perm, e.block_lo, e.block_hi, b2)
        for (unknowns, _, _), lu in zip(e.large, self.large):
            x[unknowns] = lu.solve(np.ascontiguousarray(b2[unknowns]))
        return x.reshape(b.shape)


def _parallel() -> bool:
    """Whether numba runs more than one thread: at one, the solver's kernels run their blocks in
    the calling thread, which spares a parallel launch per call (the results are the same bit
    for bit)."""
    return numba.get_num_threads() > 1


class _SparseSolve(torch.autograd.Function):
    @staticmethod
    def forward(ctx, values: torch.Tensor, rhs: torch.Tensor, pattern: SparsePattern):
        lu = pattern.solver(values.detach().numpy())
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
            n = pattern.n
            grad_values = torch.from_numpy(
                solver_kernels.value_gradient(
                    lam.numpy().reshape(n, -1), x.numpy().reshape(n, -1), pattern.rows, pattern.cols
                )
            )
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
