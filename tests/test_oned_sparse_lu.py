"""The 1D solver's sparse LU (SuperLU factors, compiled sweeps) against dense solves."""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from rom2fmu.oned.sparse_lu import SparseLU


def _saddle_matrix(n: int, m: int, seed: int) -> sp.csc_matrix:
    """A banded unsymmetric block with m constraint rows/columns and a zero diagonal block,
    the structure of a network Jacobian with joint multipliers (pivoting needed)."""
    rng = np.random.default_rng(seed)
    band = sp.diags([rng.normal(size=n - 2), rng.normal(size=n - 1), 4.0 + rng.random(n),
                     rng.normal(size=n - 1), rng.normal(size=n - 2)], [-2, -1, 0, 1, 2])
    b = sp.random(m, n, density=3.0 / n, random_state=seed) + sp.eye(m, n)
    return sp.bmat([[band, b.T], [b, None]], format="csc")


def test_solves_match_dense_lu_with_pivoting():
    a = _saddle_matrix(300, 12, seed=1)
    lu = SparseLU(a)
    dense = a.toarray()
    rng = np.random.default_rng(2)
    for _ in range(3):
        rhs = rng.normal(size=a.shape[0])
        x = lu.solve(rhs)
        assert np.allclose(x, np.linalg.solve(dense, rhs), rtol=1e-10, atol=1e-12)
        assert np.linalg.norm(a @ x - rhs) < 1e-11 * np.linalg.norm(rhs)


def test_repeated_solves_do_not_share_results():
    a = _saddle_matrix(50, 3, seed=3)
    lu = SparseLU(a)
    x1 = lu.solve(np.ones(a.shape[0]))
    x2 = lu.solve(2.0 * np.ones(a.shape[0]))
    assert np.allclose(x2, 2.0 * x1, rtol=1e-12)
