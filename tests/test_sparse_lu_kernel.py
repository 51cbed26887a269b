"""The compiled path's LU (``kernels._lu_factor``/``_lu_solve``): against LAPACK's pivots and a
dense solve, its threshold pivoting (a preferred pivot kept only when large enough), and the
ensemble's solve of many rows at once, bit for bit as each row's own solve."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

pytest.importorskip("numba")
from rom2fmu.solver import kernels  # noqa: E402


def sparse_matrix(n: int, seed: int) -> np.ndarray:
    """A well-conditioned sparse matrix with a network's look (a few entries a row, magnitudes
    over two decades) whose rows are shuffled, so that most of its diagonal is zero and
    partial pivoting has to swap."""
    rng = np.random.default_rng(seed)
    a = np.diag(10.0 ** rng.uniform(-1, 1, n))
    for i in range(n):
        cols = rng.choice(n, size=2, replace=False)
        a[i, cols] += rng.uniform(-0.3, 0.3, 2) * a[i, i]
    a = a[rng.permutation(n)]
    assert np.linalg.cond(a) < 1e4
    return a


def factor(a: np.ndarray, prefer: np.ndarray | None = None):
    """``_lu_factor`` of ``a`` (its workspace from the nonzero pattern): (lu, piv, ptr, idx)."""
    n = a.shape[0]
    rows, cols = np.nonzero(a)
    empty = np.zeros((0, 13), dtype=np.int64)
    e1 = np.zeros(0, dtype=np.int64)
    ws = kernels._structure(n, rows.astype(np.int64), cols.astype(np.int64), empty, np.zeros((0, 4), dtype=np.int64),
                            e1, e1, e1, e1)
    ws[0][:] = a
    lu, piv = np.zeros(n * (n + 1)), np.zeros(n, dtype=np.int64)
    ptr, idx = np.zeros(n + 1, dtype=np.int64), np.zeros(n * n, dtype=np.int64)
    kernels._lu_factor(ws, lu, piv, ptr, idx, piv[:0] if prefer is None else prefer)
    assert not ws[0].any()  # left zero for the next assembly
    return lu, piv, ptr, idx


def solve(factors, b: np.ndarray) -> np.ndarray:
    lu, piv, ptr, idx = factors
    x = b.copy()
    kernels._lu_solve(lu, piv, x, ptr, idx)
    return x


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_partial_pivoting_takes_lapacks_pivots_and_solves(seed):
    a = sparse_matrix(40, seed)
    b = np.random.default_rng(seed).standard_normal(40)
    factors = factor(a)
    np.testing.assert_array_equal(factors[1], scipy.linalg.lu_factor(a)[1])
    x = solve(factors, b)
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_a_preferred_pivot_is_kept_when_large_enough_and_refused_when_small():
    a = np.array([[1.0, 2.0, 0.0], [4.0, 1.0, 1.0], [0.0, 1.0, 3.0]])
    b = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(factor(a)[1], [1, 1, 2])  # partial pivoting swaps rows 0 and 1
    kept = factor(a, np.array([0, 1, 2]))  # |1| >= 0.1 |4|: the diagonal stays
    np.testing.assert_array_equal(kept[1], [0, 1, 2])
    np.testing.assert_allclose(a @ solve(kept, b), b, rtol=1e-14)
    a[0, 0] = 0.3  # now below PIVOT_TOLERANCE * 4
    refused = factor(a, np.array([0, 1, 2]))
    assert refused[1][0] == 1
    np.testing.assert_allclose(a @ solve(refused, b), b, rtol=1e-14)


def test_rows_solved_together_give_each_rows_own_bits():
    """A block of rows of one pattern (the same matrix scaled per row, as an ensemble's
    Jacobians differ in their values only), their factors column by column, solved by
    ``_lu_solve_block`` against ``_lu_solve`` one by one."""
    base = sparse_matrix(30, 7)
    rng = np.random.default_rng(8)
    mats = [base * rng.lognormal(0.0, 0.1, base.shape) for _ in range(5)]
    prefer = factor(base)[1]
    per_row = [factor(m, prefer) for m in mats]
    for f in per_row:  # one pivot sequence and pattern
        for mine, first in zip(f[1:], per_row[0][1:]):
            np.testing.assert_array_equal(mine, first)
    lu = np.stack([f[0] for f in per_row], axis=1)
    b = rng.standard_normal((5, 30))
    x = b.T.copy()
    kernels._lu_solve_block(lu, x, *per_row[0][1:])
    for k in range(5):
        np.testing.assert_array_equal(x[:, k], solve(per_row[k], b[k]))


def test_a_reordered_workspace_factorises_the_permuted_matrix():
    """With ``order`` (``compiled.fill_reducing_order``), equation and unknown k sit at row and
    column ``order[k]`` of the matrix factorised: its pattern must be the permuted one, or the
    elimination misses entries."""
    n = 40
    a = sparse_matrix(n, 4)
    b = np.random.default_rng(4).standard_normal(n)
    order = np.random.default_rng(5).permutation(n).astype(np.int64)
    rows, cols = np.nonzero(a)
    e1 = np.zeros(0, dtype=np.int64)
    ws = kernels._structure(n, rows.astype(np.int64), cols.astype(np.int64), np.zeros((0, 13), dtype=np.int64),
                            np.zeros((0, 4), dtype=np.int64), e1, e1, e1, order)
    ws[0][np.ix_(order, order)] = a
    lu, piv = np.zeros(n * (n + 1)), np.zeros(n, dtype=np.int64)
    ptr, idx = np.zeros(n + 1, dtype=np.int64), np.zeros(n * n, dtype=np.int64)
    kernels._lu_factor(ws, lu, piv, ptr, idx, piv[:0])
    z = np.empty(n)
    z[order] = b
    kernels._lu_solve(lu, piv, z, ptr, idx)
    x = z[order]
    np.testing.assert_allclose(a @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())


@pytest.mark.parametrize("n", [30, 150])
def test_packing_by_columns_gives_the_packing_by_rows(n):
    """Small networks' factors are packed row by row, large ones' column by column
    (``PACK_BY_COLUMNS_FROM``); from one elimination both give the same arrays, bit for bit,
    and leave the workspace's matrix zero."""
    a = sparse_matrix(n, 11)
    rows, cols = np.nonzero(a)
    e1 = np.zeros(0, dtype=np.int64)
    ws = kernels._structure(n, rows.astype(np.int64), cols.astype(np.int64), np.zeros((0, 13), dtype=np.int64),
                            np.zeros((0, 4), dtype=np.int64), e1, e1, e1, e1)
    ws[0][:] = a
    piv = np.zeros(n, dtype=np.int64)
    kernels._eliminate(ws, piv, piv[:0])
    packed = []
    for pack in (kernels._pack_by_rows, kernels._pack_by_columns):
        copy = tuple(x.copy() for x in ws)
        lu, ptr, idx = np.zeros(n * (n + 1)), np.zeros(n + 1, dtype=np.int64), np.zeros(n * n, dtype=np.int64)
        pack(copy, lu, ptr, idx)
        assert not copy[0].any()
        packed.append((lu, ptr, idx))
    (lu_r, ptr_r, idx_r), (lu_c, ptr_c, idx_c) = packed
    np.testing.assert_array_equal(ptr_r, ptr_c)
    np.testing.assert_array_equal(idx_r[:ptr_r[n]], idx_c[:ptr_c[n]])
    np.testing.assert_array_equal(lu_r[:n + ptr_r[n]], lu_c[:n + ptr_c[n]])
    assert ptr_r[n] > 2 * n  # the rows filled
    x = solve((lu_c, piv, ptr_c, idx_c), np.ones(n))
    np.testing.assert_allclose(a @ x, np.ones(n), rtol=0, atol=1e-10)
