"""Differentiable sparse solve against dense torch solves and finite differences."""

import numpy as np
import pytest
import scipy.sparse as sp
import torch

from layoutopt.energy import sparse_solver
from layoutopt.energy.sparse_solver import EnvelopeCholesky, SparsePattern, sparse_solve
from layoutopt.errors import SingularMatrixError


def grid_laplacian_pattern(k: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Pattern (with diagonal) of a 5-point Laplacian on a ``k x k`` grid."""
    T = sp.diags([1.0, 1.0, 1.0], [-1, 0, 1], shape=(k, k))
    A = (sp.kron(sp.identity(k), T) + sp.kron(T, sp.identity(k))).tocoo()
    return A.row.astype(np.int64), A.col.astype(np.int64), k * k


def spd_values(rows, cols, n, rng, symmetric=True):
    """Random values on the pattern: diagonally dominant, symmetric unless asked otherwise."""
    off = rng.uniform(0.2, 1.0, len(rows))
    if symmetric:
        key = np.minimum(rows, cols) * n + np.maximum(rows, cols)
        _, inv = np.unique(key, return_inverse=True)
        off = rng.uniform(0.2, 1.0, inv.max() + 1)[inv]
    vals = np.where(rows == cols, 0.0, -off)
    diag = np.zeros(n)
    np.add.at(diag, rows, off * (rows != cols))
    return np.where(rows == cols, diag[rows] + 0.5, vals)


def dense(values, rows, cols, n):
    A = torch.zeros(n, n, dtype=torch.float64)
    return A.index_put((torch.as_tensor(rows), torch.as_tensor(cols)), values)


@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("ncols", [None, 2])
def test_forward_and_gradients_match_dense_solve(symmetric, ncols):
    rng = np.random.default_rng(1)
    rows, cols, n = grid_laplacian_pattern(7)
    pattern = SparsePattern(rows, cols, n)
    vals0 = spd_values(rows, cols, n, rng, symmetric)
    shape = (n,) if ncols is None else (n, ncols)
    b0 = rng.normal(size=shape)
    weight = torch.tensor(rng.normal(size=shape))

    vals = torch.tensor(vals0, requires_grad=True)
    b = torch.tensor(b0, requires_grad=True)
    x = sparse_solve(vals, b, pattern)
    (x * weight).sum().backward()

    vals_d = torch.tensor(vals0, requires_grad=True)
    b_d = torch.tensor(b0, requires_grad=True)
    x_d = torch.linalg.solve(dense(vals_d, rows, cols, n), b_d)
    (x_d * weight).sum().backward()

    assert torch.allclose(x, x_d, rtol=1e-12, atol=1e-12)
    assert torch.allclose(b.grad, b_d.grad, rtol=1e-11, atol=1e-12)
    assert torch.allclose(vals.grad, vals_d.grad, rtol=1e-11, atol=1e-12)


def test_gradcheck_small_system():
    rng = np.random.default_rng(2)
    rows, cols, n = grid_laplacian_pattern(3)
    pattern = SparsePattern(rows, cols, n)
    vals = torch.tensor(spd_values(rows, cols, n, rng, symmetric=False), requires_grad=True)
    b = torch.tensor(rng.normal(size=(n, 2)), requires_grad=True)
    assert torch.autograd.gradcheck(lambda v, r: sparse_solve(v, r, pattern), (vals, b))


def test_pattern_in_any_order():
    # The values vector follows the caller's entry order, not the internal CSC order.
    rng = np.random.default_rng(3)
    rows, cols, n = grid_laplacian_pattern(4)
    perm = rng.permutation(len(rows))
    vals0 = spd_values(rows, cols, n, rng)
    A = sp.coo_matrix((vals0, (rows, cols)), shape=(n, n)).toarray()
    pattern = SparsePattern(rows[perm], cols[perm], n)
    b = rng.normal(size=n)
    x = sparse_solve(torch.tensor(vals0[perm]), torch.tensor(b), pattern)
    assert np.allclose(A @ x.numpy(), b, atol=1e-12)


def test_invalid_patterns_and_singular_matrix():
    with pytest.raises(ValueError, match="more than once"):
        SparsePattern(np.array([0, 1, 0]), np.array([0, 1, 0]), 2)
    with pytest.raises(ValueError, match="outside"):
        SparsePattern(np.array([0, 2]), np.array([0, 1]), 2)
    pattern = SparsePattern(np.array([0, 0, 1, 1]), np.array([0, 1, 0, 1]), 2)
    with pytest.raises(SingularMatrixError):
        sparse_solve(
            torch.tensor([1.0, 2.0, 2.0, 4.0], dtype=torch.float64),
            torch.ones(2, dtype=torch.float64),
            pattern,
        )


def test_empty_system():
    pattern = SparsePattern(np.zeros(0, np.int64), np.zeros(0, np.int64), 0)
    x = sparse_solve(
        torch.zeros(0, dtype=torch.float64), torch.zeros(0, 2, dtype=torch.float64), pattern
    )
    assert x.shape == (0, 2)


def test_symmetric_patterns_use_the_envelope_cholesky_and_fall_back_to_superlu():
    rng = np.random.default_rng(3)
    rows, cols, n = grid_laplacian_pattern(7)
    pattern = SparsePattern(rows, cols, n, symmetric=True)
    spd = spd_values(rows, cols, n, rng)
    b = rng.normal(size=(n, 2))
    A = dense(torch.as_tensor(spd), rows, cols, n).numpy()
    lu = pattern.solver(spd)
    assert isinstance(lu, EnvelopeCholesky)
    assert np.allclose(lu.solve(b), np.linalg.solve(A, b), rtol=0, atol=1e-12)
    assert np.allclose(lu.solve(b[:, 0], trans="T"), np.linalg.solve(A, b[:, 0]), atol=1e-12)
    # not positive definite, not symmetric, singular: SuperLU decides
    indefinite = np.where(rows == cols, -spd, spd)
    assert not isinstance(pattern.solver(indefinite), EnvelopeCholesky)
    unsymmetric = spd_values(rows, cols, n, rng, symmetric=False)
    assert not isinstance(pattern.solver(unsymmetric), EnvelopeCholesky)
    lap = np.where(rows == cols, spd - 0.5, spd)  # rows sum to zero: singular
    lap[rows == cols] = np.bincount(rows, -lap * (rows != cols), n)
    with pytest.raises(SingularMatrixError):
        pattern.solver(np.where(np.isin(rows, [0]) | np.isin(cols, [0]), 0.0, lap))
    with pytest.raises(ValueError, match="symmetric"):
        SparsePattern(np.array([0, 0, 1]), np.array([0, 1, 1]), 2, symmetric=True)


def test_solves_with_the_envelope_cholesky_are_bitwise_reproducible():
    rng = np.random.default_rng(4)
    rows, cols, n = grid_laplacian_pattern(9)
    values = spd_values(rows, cols, n, rng)
    b = rng.normal(size=(n, 2))
    x = [SparsePattern(rows, cols, n, symmetric=True).solver(values).solve(b) for _ in range(2)]
    assert np.array_equal(x[0], x[1])


def interleaved_blocks(sizes, rng):
    """Pattern of grid Laplacians of the given sizes on one matrix, their unknowns interleaved."""
    blocks = [grid_laplacian_pattern(k) for k in sizes]
    offsets = np.cumsum([0] + [n for _, _, n in blocks])
    rows = np.concatenate([r + o for (r, _, _), o in zip(blocks, offsets)])
    cols = np.concatenate([c + o for (_, c, _), o in zip(blocks, offsets)])
    n = int(offsets[-1])
    shuffle = rng.permutation(n)
    rows, cols = shuffle[rows], shuffle[cols]
    order = np.lexsort((cols, rows))
    return rows[order], cols[order], n


def test_block_diagonal_systems_factor_block_by_block_whatever_the_thread_count():
    import numba

    rng = np.random.default_rng(5)
    rows, cols, n = interleaved_blocks((6, 4, 9), rng)
    values = spd_values(rows, cols, n, rng)
    b = rng.normal(size=(n, 2))
    A = dense(torch.as_tensor(values), rows, cols, n).numpy()
    x = {}
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        lu = SparsePattern(rows, cols, n, symmetric=True).solver(values)
        assert isinstance(lu, EnvelopeCholesky)
        assert len(lu.envelope.block_lo) == 3 and not lu.large  # one block per component
        x[threads] = lu.solve(b)
    numba.set_num_threads(1)
    assert np.allclose(x[1], np.linalg.solve(A, b), rtol=0, atol=1e-12)
    assert np.array_equal(x[1], x[2])


def test_blocks_over_the_work_limit_go_to_superlu(monkeypatch):
    rng = np.random.default_rng(6)
    rows, cols, n = interleaved_blocks((3, 12, 5), rng)
    values = spd_values(rows, cols, n, rng)
    b = rng.normal(size=(n, 2))
    A = dense(torch.as_tensor(values), rows, cols, n).numpy()
    monkeypatch.setattr(sparse_solver, "ENVELOPE_MAX_WORK", 3000.0)  # the 12 x 12 grid's is more
    lu = SparsePattern(rows, cols, n, symmetric=True).solver(values)
    assert isinstance(lu, EnvelopeCholesky)
    assert len(lu.envelope.block_lo) == 2 and [len(u) for u, _, _ in lu.envelope.large] == [144]
    assert np.allclose(lu.solve(b), np.linalg.solve(A, b), rtol=0, atol=1e-12)
    assert np.allclose(lu.solve(b[:, 1], trans="T"), np.linalg.solve(A, b[:, 1]), atol=1e-12)


def test_serial_kernels_and_the_value_gradient_match_the_parallel_ones_bit_for_bit():
    from layoutopt.energy import _solver_kernels as kernels

    rng = np.random.default_rng(8)
    rows, cols, n = interleaved_blocks((5, 7, 3), rng)
    values = spd_values(rows, cols, n, rng)
    env = SparsePattern(rows, cols, n, symmetric=True)._symbolic()
    args = (values, env.lower, env.pos, env.first, env.ptr, env.block_lo, env.block_hi)
    L, bad = kernels.cholesky(*args)
    L1, bad1 = kernels.cholesky_serial(*args)
    assert bad == bad1 == -1 and np.array_equal(L, L1)
    b = rng.normal(size=(n, 2))
    solve_args = (L, env.first, env.ptr, env.perm, env.block_lo, env.block_hi, b)
    x = kernels.solve(*solve_args)
    assert np.array_equal(x, kernels.solve_serial(*solve_args))
    A = dense(torch.as_tensor(values), rows, cols, n).numpy()
    assert np.allclose(x, np.linalg.solve(A, b), rtol=0, atol=1e-12)
    lam = rng.normal(size=(n, 2))
    for c in (1, 2):  # the torch expression the backward pass used before
        ref = -(torch.from_numpy(lam[:, :c])[rows] * torch.from_numpy(x[:, :c])[cols]).sum(1)
        got = kernels.value_gradient(lam[:, :c].copy(), x[:, :c].copy(), rows, cols)
        assert np.array_equal(got, ref.numpy())
