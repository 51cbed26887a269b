"""A sparse LU factorisation for many solves: SuperLU's factors, compiled triangular sweeps.

Newton keeps one factorisation for many iterations and time steps, so the solves, not the
factorisations, dominate. SuperLU (``scipy.sparse.linalg.splu``) factorises well, but its
own solve walks the supernodes with one small BLAS call each: 3.8 ms on the 30k unknowns
of 14_AortoFem (310k factor entries, about 0.6 Mflop), 40 us on 309 unknowns. The factors
taken out once per factorisation and swept in a compiled loop cost a tenth of that.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from numba import njit
from scipy.sparse.linalg import splu


class SparseLU:
    """LU factors of a sparse square matrix ``a`` (SuperLU, partial pivoting); :meth:`solve`
    returns a^-1 b. The network Jacobian's pattern is structurally symmetric (element blocks,
    joint rows and columns in pairs), so the columns are ordered by minimum degree on
    A^T + A: half the factor entries of SuperLU's default COLAMD on 05_bifurcation_RCR
    (2762 against 5098), 12 % fewer on 14_AortoFem."""

    def __init__(self, a: sp.csc_matrix) -> None:
        lu = splu(a, permc_spec="MMD_AT_PLUS_A")
        # SuperLU: Pr a Pc = L U with (Pr b)[perm_r[i]] = b[i] and (Pc z)[i] = z[perm_c[i]]
        self.perm_r = lu.perm_r.astype(np.int64)
        self.perm_c = lu.perm_c.astype(np.int64)
        lower, upper = lu.L, lu.U
        *self.l_parts, l_diag = _off_diagonal(lower.indptr, lower.indices, lower.data, True)
        *self.u_parts, u_diag = _off_diagonal(upper.indptr, upper.indices, upper.data, False)
        if not np.all(l_diag == 1.0):
            raise ValueError("SuperLU returned an L without unit diagonal")
        self.u_inv_diag = 1.0 / u_diag
        self.nnz = lower.nnz + upper.nnz
        self._work = np.empty(a.shape[0])

    def solve(self, b: np.ndarray) -> np.ndarray:
        x = np.empty_like(self._work)
        _sweeps(self.perm_r, self.perm_c, *self.l_parts, *self.u_parts, self.u_inv_diag, b, self._work, x)
        return x


@njit(cache=True, error_model="numpy")
def _sweeps(perm_r, perm_c, l_ptr, l_idx, l_val, u_ptr, u_idx, u_val, u_inv_diag, b, w, x):
    """x = Pc U^-1 L^-1 Pr b, column-oriented forward (unit L) and backward substitution."""
    n = b.size
    for i in range(n):
        w[perm_r[i]] = b[i]
    for j in range(n):
        wj = w[j]
        for p in range(l_ptr[j], l_ptr[j + 1]):
            w[l_idx[p]] -= l_val[p] * wj
    for j in range(n - 1, -1, -1):
        wj = w[j] * u_inv_diag[j]
        w[j] = wj
        for p in range(u_ptr[j], u_ptr[j + 1]):
            w[u_idx[p]] -= u_val[p] * wj
    for i in range(n):
        x[i] = w[perm_c[i]]


@njit(cache=True, error_model="numpy")
def _off_diagonal(indptr, indices, data, lower):
    """A triangular CSC factor's entries below (``lower``) or above its diagonal, as
    (indptr, indices, data), and the diagonal (scipy's tril/triu cost 0.2 ms each here)."""
    n = indptr.size - 1
    ptr = np.zeros(n + 1, np.int64)
    idx = np.empty(data.size, np.int64)
    val = np.empty(data.size)
    diag = np.zeros(n)
    k = 0
    for j in range(n):
        for p in range(indptr[j], indptr[j + 1]):
            i = indices[p]
            if i == j:
                diag[j] = data[p]
            elif (i > j) == lower:
                idx[k] = i
                val[k] = data[p]
                k += 1
        ptr[j + 1] = k
    return ptr, idx[:k], val[:k], diag
