"""The compiled Newton step of the 0D solver (numba): the network's residual and Jacobian
from the blocks' tapes (``trace.py``) fused with the constant part, an LU over the nonzeros
(packed, reused while Newton converges), and the generalized-alpha update, all in one call
per time step; and an ensemble's rows side by side (``rows_steps``).

It follows ``GeneralizedAlpha._newton`` line by line (same predictor, same stopping rule,
same refactorisation rule, same post-solve zeroing), so both paths give the same steps.

Packed network (arrays built by ``compiled.py``); per group g a row of ``meta``:
``n, n_local, n_eq, tape_start, tape_len, const_start, cols_start, rows_start, outs_start,
zero_start, n_zero, param_start, offset`` (offset 1: a constant group whose additive terms
vary, evaluated once per step at y = ydot = 0 into c; 0: evaluated at every iterate); ``tapes``
(op, a, b, c) rows; ``consts[const_start + k n + i]`` and ``params[param_start + k n + i]`` constant and value k of instance i;
``cols[cols_start + j n + i]`` the global unknown of local j of instance i;
``eq_rows[rows_start + k n + i]`` the global equation; ``outs[outs_start + k]`` the register
of equation k; ``zeros[zero_start + 2 z]`` a local unknown zeroed after each linear solve
where the switch register ``zeros[zero_start + 2 z + 1]`` is below 0.5; ``s_idx``, ``s_f``,
``s_data`` the series and input ramps written into ``params`` at the step's time first
(``fill_series``; the blocks with time values, activations, fill theirs from Python).

Per iteration: one pass over the tapes gives the residual, and the Jacobian too when the
step factorises anyway (exact Newton, a new step size); the dense LU eliminates over the
pivot row's nonzeros only.

Why one module: numba's on-disk cache is keyed on the source file of each function and does
not see changes in the functions it calls from other files (as in ``oned/kernels.py``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .newton_status import CONVERGED, DIVERGED

# op codes, as trace.py numbers them
CONST, Y, YDOT, ADD, SUB, MUL, DIV, POW, NEG, ABS, SQRT, TANH, EXP, LOG, COS, SIN, SIGN, \
    MAX, MIN, LT, LE, GT, GE, AND, OR, WHERE, DETACH, PARAM = range(28)

#: a preferred pivot is kept when its |a| is at least this fraction of the column's largest
#: (``_lu_factor``; UMFPACK's default threshold for unsymmetric matrices)
PIVOT_TOLERANCE = 0.1
#: above this many unknowns ``_lu_factor`` packs its factors column by column (``_pack_by_columns``):
#: 25 % faster on a 200-unknown matrix whose rows fill, 5-10 % slower on the heart's 23 to 44
PACK_BY_COLUMNS_FROM = 96
#: ``_newton``'s status when it must factorise and was given no workspace (never returned by
#: the entry points: ``newton_step`` takes the step again with one)
_NO_WORKSPACE = 2


@njit(cache=True, error_model="numpy")
def _run_tape(tape, consts, cbase, params, pbase, n, i, yl, ydl, val, grad, span, has, want_grad):
    """Evaluate one instance's tape: values in ``val``, derivatives in ``grad`` where ``has``
    says a register depends on the unknowns: slot 2 j is d/dy of local j, 2 j + 1 d/dydot,
    held over the slots ``span[m, 0]``..``span[m, 1] - 1`` (those of the unknowns the register
    reads, the rest zero; a register reads few of a block's unknowns)."""
    for m in range(tape.shape[0]):
        op, a, b, c = tape[m, 0], tape[m, 1], tape[m, 2], tape[m, 3]
        has[m] = False
        if op == CONST:
            val[m] = consts[cbase + a * n + i]
            continue
        if op == PARAM:
            val[m] = params[pbase + a * n + i]
            continue
        if op == Y or op == YDOT:
            val[m] = yl[a] if op == Y else ydl[a]
            if want_grad:
                s = 2 * a if op == Y else 2 * a + 1
                grad[m, s] = 1.0
                span[m, 0], span[m, 1] = s, s + 1
            has[m] = True
            continue
        va, vb = val[a], val[b]
        fa, fb = 0.0, 0.0   # d result / d a, d result / d b
        if op == ADD:
            v, fa, fb = va + vb, 1.0, 1.0
        elif op == SUB:
            v, fa, fb = va - vb, 1.0, -1.0
        elif op == MUL:
            v, fa, fb = va * vb, vb, va
        elif op == DIV:
            v = va / vb
            inv = 1.0 / vb
            fa, fb = inv, -(va * inv) * inv
        elif op == POW:
            v = va ** vb
            if has[a]:
                fa = vb * va ** (vb - 1.0)
            if has[b]:
                fb = v * math.log(va)
        elif op == NEG:
            v, fa = -va, -1.0
        elif op == ABS:
            v, fa = abs(va), (1.0 if va > 0.0 else (-1.0 if va < 0.0 else 0.0))
        elif op == SQRT:
            v = math.sqrt(va)
            fa = 0.5 / v
        elif op == TANH:
            v = math.tanh(va)
            fa = 1.0 - v * v
        elif op == EXP:
            v = math.exp(va)
            fa = v
        elif op == LOG:
            v, fa = math.log(va), 1.0 / va
        elif op == COS:
            v, fa = math.cos(va), -math.sin(va)
        elif op == SIN:
            v, fa = math.sin(va), math.cos(va)
        elif op == SIGN:
            v = 1.0 if va > 0.0 else (-1.0 if va < 0.0 else 0.0)
        elif op == MAX:
            if va >= vb:
                v, fa = va, 1.0
            else:
                v, fb = vb, 1.0
        elif op == MIN:
            if va <= vb:
                v, fa = va, 1.0
            else:
                v, fb = vb, 1.0
        elif op == LT:
            v = 1.0 if va < vb else 0.0
        elif op == LE:
            v = 1.0 if va <= vb else 0.0
        elif op == GT:
            v = 1.0 if va > vb else 0.0
        elif op == GE:
            v = 1.0 if va >= vb else 0.0
        elif op == AND:
            v = 1.0 if (va != 0.0 and vb != 0.0) else 0.0
        elif op == OR:
            v = 1.0 if (va != 0.0 or vb != 0.0) else 0.0
        elif op == WHERE:
            v = vb if va != 0.0 else val[c]
            if want_grad:
                src = b if va != 0.0 else c
                has[m] = has[src]
                if has[m]:
                    span[m, 0], span[m, 1] = span[src, 0], span[src, 1]
                    for s in range(span[src, 0], span[src, 1]):
                        grad[m, s] = grad[src, s]
            val[m] = v
            continue
        else:  # DETACH
            v = va
        val[m] = v
        if op >= LT or op == SIGN or op == DETACH:
            continue
        ha = has[a] and fa != 0.0
        hb = has[b] and fb != 0.0  # unary operations leave fb zero
        has[m] = ha or hb
        if want_grad and has[m]:
            # the slots of either argument; a term outside its argument's slots is a zero
            # the dense sum would add, which changes no bit
            lo_a, hi_a = (span[a, 0], span[a, 1]) if ha else (grad.shape[1], 0)
            lo_b, hi_b = (span[b, 0], span[b, 1]) if hb else (grad.shape[1], 0)
            lo, hi = min(lo_a, lo_b), max(hi_a, hi_b)
            span[m, 0], span[m, 1] = lo, hi
            for s in range(lo, hi):
                g = 0.0
                if lo_a <= s < hi_a:
                    g += fa * grad[a, s]
                if lo_b <= s < hi_b:
                    g += fb * grad[b, s]
                grad[m, s] = g


@njit(cache=True, error_model="numpy")
def _group(meta, tapes, g):
    """Group g's row of ``meta`` by name (see the module docstring): (instances, locals,
    equations, its tape, const_start, cols_start, rows_start, outs_start, zero_start, n_zero,
    param_start)."""
    m = meta[g]
    return m[0], m[1], m[2], tapes[m[3]:m[3] + m[4]], m[5], m[6], m[7], m[8], m[9], m[10], m[11]


@njit(cache=True, error_model="numpy")
def evaluate(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, jac, order, c_rate, c_value,
             want_jac, zero_out, offset, tw):
    """Add the residuals of the groups whose offset flag is ``offset`` to ``r`` (and
    c_rate dr/dydot + c_value dr/dy to ``jac``, at row and column ``order[k]`` for equation
    and unknown k when ``order`` is not empty: see ``_structure``); ``zero_out[k]`` is set
    True for each unknown a switch zeroes after the linear solve. ``tw``: the buffers
    (``_scratch``)."""
    val, has, grad, span, yl, ydl = tw[0], tw[1], tw[2], tw[3], tw[4], tw[5]
    for g in range(meta.shape[0]):
        if meta[g, 12] != offset:
            continue
        n, nl, neq, tape, cb, colb, rowb, outb, zb, nz, pb = _group(meta, tapes, g)
        for i in range(n):
            for j in range(nl):
                k = cols[colb + j * n + i]
                yl[j] = y[k]
                ydl[j] = ydot[k]
            _run_tape(tape, consts, cb, params, pb, n, i, yl, ydl, val, grad, span, has, want_jac)
            for e in range(neq):
                reg = outs[outb + e]
                row = eq_rows[rowb + e * n + i]
                r[row] += val[reg]
                if want_jac and has[reg]:
                    lo, hi = span[reg, 0], span[reg, 1]
                    at = order[row] if order.size else row
                    for j in range(lo // 2, (hi + 1) // 2):
                        col = cols[colb + j * n + i]
                        dy = grad[reg, 2 * j] if lo <= 2 * j else 0.0
                        dyd = grad[reg, 2 * j + 1] if 2 * j + 1 < hi else 0.0
                        jac[at, order[col] if order.size else col] += c_value * dy + c_rate * dyd
            for z in range(nz):
                if val[zeros[zb + 2 * z + 1]] < 0.5:
                    zero_out[cols[colb + zeros[zb + 2 * z] * n + i]] = True


@njit(cache=True, error_model="numpy")
def evaluate_values(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, zero_out, offset, val):
    """``evaluate`` without the Jacobian, each group's tape run over all its instances at once
    (``_run_tape_instances``, ``val``: registers by instances); the residuals are added in
    ``evaluate``'s order, so ``r`` gets the same bits."""
    for g in range(meta.shape[0]):
        if meta[g, 12] != offset:
            continue
        n, _, neq, tape, cb, colb, rowb, outb, zb, nz, pb = _group(meta, tapes, g)
        _run_tape_instances(tape, consts, cb, params, pb, n, y, ydot, cols, colb, val)
        for i in range(n):
            for e in range(neq):
                r[eq_rows[rowb + e * n + i]] += val[outs[outb + e], i]
            for z in range(nz):
                if val[zeros[zb + 2 * z + 1], i] < 0.5:
                    zero_out[cols[colb + zeros[zb + 2 * z] * n + i]] = True


@njit(cache=True, error_model="numpy")
def _static_spans(tape, n_slots):
    """The derivative slots each register of ``tape`` can hold (``_run_tape``'s spans for
    every value: the union over the arguments a derivative can come from)."""
    span = np.empty((tape.shape[0], 2), dtype=np.int64)
    for m in range(tape.shape[0]):
        op, a, b, c = tape[m, 0], tape[m, 1], tape[m, 2], tape[m, 3]
        lo, hi = n_slots, 0
        if op == Y or op == YDOT:
            lo = 2 * a if op == Y else 2 * a + 1
            hi = lo + 1
        elif op == WHERE:
            lo, hi = min(span[b, 0], span[c, 0]), max(span[b, 1], span[c, 1])
        elif op == CONST or op == PARAM or op == SIGN or op == DETACH or (op >= LT and op <= OR):
            pass
        elif op >= NEG and op <= SIN:
            lo, hi = span[a, 0], span[a, 1]
        else:
            lo, hi = min(span[a, 0], span[b, 0]), max(span[a, 1], span[b, 1])
        span[m, 0], span[m, 1] = lo, hi
    return span


@njit(cache=True, error_model="numpy")
def _structure(n, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, order):
    """The factorisation's workspace: a zero Jacobian to assemble into, the entries it can
    hold (each row's columns: the constant part's, and those of the unknowns each equation
    of a block evaluated at every iterate can have derivatives in), and the lists, marks and
    row positions the factorisation keeps, and ``order``.

    With ``order`` (not empty; ``compiled.fill_reducing_order``) the matrix factorised is the
    Jacobian with equation and unknown k at row and column ``order[k]``: a large network's
    natural numbering fills its factors (a 255-vessel tree: 78,000 nonzeros, 9,200 reordered)."""
    jac = np.zeros((n, n))
    base_cols = np.empty((n, n), dtype=np.int64)
    base_len = np.zeros(n, dtype=np.int64)
    mark = np.zeros((n, n), dtype=np.int64)
    pos = order if order.size else np.arange(n)
    for k in range(lin_rows.size):
        i, j = pos[lin_rows[k]], pos[lin_cols[k]]
        if mark[i, j] == 0:
            mark[i, j] = 1
            base_cols[i, base_len[i]] = j
            base_len[i] += 1
    for g in range(meta.shape[0]):
        if meta[g, 12]:
            continue  # evaluated at zero for the offsets only: its Jacobian is in the constant part
        ng, nl, neq, tape, _, colb, rowb, outb, _, _, _ = _group(meta, tapes, g)
        span = _static_spans(tape, 2 * nl)
        for e in range(neq):
            reg = outs[outb + e]
            for i in range(ng):
                row = pos[eq_rows[rowb + e * ng + i]]
                for j in range(span[reg, 0] // 2, (span[reg, 1] + 1) // 2):
                    col = pos[cols[colb + j * ng + i]]
                    if mark[row, col] == 0:
                        mark[row, col] = 1
                        base_cols[row, base_len[row]] = col
                        base_len[row] += 1
    return (jac, base_cols, base_len, np.empty((n, n), dtype=np.int64), np.zeros(n, dtype=np.int64),
            np.empty((n, n), dtype=np.int64), np.zeros(n, dtype=np.int64), mark, np.ones(1, dtype=np.int64),
            np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64), order)


@njit(cache=True, error_model="numpy")
def _no_structure():
    """``_structure``'s types with nothing in them (built at the first factorisation)."""
    e2, e1 = np.zeros((0, 0), dtype=np.int64), np.zeros(0, dtype=np.int64)
    return (np.zeros((0, 0)), e2, e1, e2, e1, e2, e1, e2, np.ones(1, dtype=np.int64), e1, e1, e1)


@njit(cache=True, error_model="numpy")
def _lu_factor(ws, lu, piv, pat_ptr, pat_idx, prefer):
    """LU with partial pivoting (P L U, L unit lower) of the Jacobian assembled in ``ws[0]``
    (left zero), packed: ``piv`` the row swaps as LAPACK's getrf gives them, ``lu[:n]`` U's
    diagonal, and each row's other nonzeros of the factors (L's left of the diagonal, U's
    right of it) in ascending columns: row i's p-th, for p in ``pat_ptr[i]``..
    ``pat_ptr[i + 1] - 1``, in column ``pat_idx[p]`` with value ``lu[n + p]`` (so the solves
    stream through memory: ``lu`` holds n (n + 1) values, of which the nonzeros are used).

    It is the dense elimination with partial pivoting over the nonzeros only: the rows keep
    their storage and their positions are swapped; the pivot of column k is the largest
    |a| among the rows at positions k.. (the first in position order on ties), each row
    below with a nonzero in column k subtracts f times the pivot row's nonzeros right of
    k; a network's Jacobian is sparse, and subtracting f * 0 changes no bit of a finite
    entry, so this gives the dense elimination's bits at the cost of its nonzeros.

    ``prefer`` (empty: none) is a pivot sequence to keep where it is good enough: at column
    k the row at position ``prefer[k]`` is the pivot if its |a| is at least
    ``PIVOT_TOLERANCE`` times the largest (threshold pivoting). An ensemble's rows, whose
    Jacobians differ in their values only, all prefer the pivots of the network's own
    Jacobian: their choices then depend on no other row, and rarely differ, so their
    factors share one pattern."""
    _eliminate(ws, piv, prefer)
    if piv.size > PACK_BY_COLUMNS_FROM:
        _pack_by_columns(ws, lu, pat_ptr, pat_idx)
    else:
        _pack_by_rows(ws, lu, pat_ptr, pat_idx)


@njit(cache=True, error_model="numpy")
def _eliminate(ws, piv, prefer):
    """``_lu_factor``'s elimination in ``ws[0]``, its lists of each row's and column's
    nonzeros and the rows' positions in the workspace; then packed (``_pack_by_rows``,
    ``_pack_by_columns``)."""
    a, base_cols, base_len, row_cols, row_len, col_rows, col_len, mark, gen, row_at, pos_of, _ = ws
    n = a.shape[0]
    gen[0] += 1
    g = gen[0]
    for i in range(n):
        col_len[i] = 0
    for i in range(n):
        row_len[i] = 0
        for q in range(base_len[i]):
            j = base_cols[i, q]
            if a[i, j] != 0.0:
                mark[i, j] = g
                row_cols[i, row_len[i]] = j
                row_len[i] += 1
                col_rows[j, col_len[j]] = i
                col_len[j] += 1
        row_at[i] = i
        pos_of[i] = i
    for k in range(n):
        r = row_at[k]
        best = abs(a[r, k])
        p = k
        for q in range(col_len[k]):
            i = col_rows[k, q]
            at = pos_of[i]
            if at > k:
                v = abs(a[i, k])
                if v > best or (p != k and v == best and at < p):
                    best, p = v, at
        if prefer.size and prefer[k] != p and prefer[k] >= k and abs(a[row_at[prefer[k]], k]) >= PIVOT_TOLERANCE * best:
            p = prefer[k]
        piv[k] = p
        if p != k:
            rp = row_at[p]
            row_at[p], row_at[k] = r, rp
            pos_of[r], pos_of[rp] = p, k
        pr = row_at[k]
        d = a[pr, k]
        if d == 0.0:
            continue  # a zero pivot: the solve gives non-finite values and Newton reports it
        for q in range(col_len[k]):
            i = col_rows[k, q]
            if pos_of[i] <= k or a[i, k] == 0.0:
                continue
            f = a[i, k] / d
            a[i, k] = f
            for s in range(row_len[pr]):
                j = row_cols[pr, s]
                u = a[pr, j]
                if j <= k or u == 0.0:
                    continue
                if mark[i, j] != g:  # fill-in
                    mark[i, j] = g
                    row_cols[i, row_len[i]] = j
                    row_len[i] += 1
                    col_rows[j, col_len[j]] = i
                    col_len[j] += 1
                a[i, j] -= f * u


@njit(cache=True, error_model="numpy")
def _pack_by_rows(ws, lu, pat_ptr, pat_idx):
    """``_lu_factor``'s packing of the eliminated ``ws[0]`` (left zero): row by row in
    position order, each entry inserted at its place among the row's (short rows)."""
    a, _, _, row_cols, row_len, _, _, _, _, row_at, _, _ = ws
    n = a.shape[0]
    at = 0
    for pos in range(n):
        r = row_at[pos]
        pat_ptr[pos] = at
        lu[pos] = a[r, pos]
        for s in range(row_len[r]):
            j = row_cols[r, s]
            v = a[r, j]
            a[r, j] = 0.0
            if j != pos and v != 0.0:
                m = at
                while m > pat_ptr[pos] and pat_idx[m - 1] > j:
                    pat_idx[m] = pat_idx[m - 1]
                    lu[n + m] = lu[n + m - 1]
                    m -= 1
                pat_idx[m] = j
                lu[n + m] = v
                at += 1
    pat_ptr[n] = at


@njit(cache=True, error_model="numpy")
def _pack_by_columns(ws, lu, pat_ptr, pat_idx):
    """``_pack_by_rows``'s result another way, for long rows: each row's count first, then the
    columns in ascending order with their rows (the column lists hold the same entries as the
    rows'), so that every row's entries arrive in order. A large network's rows gather their
    fill out of order, and inserting each entry at its place costs the row's length."""
    a, _, _, row_cols, row_len, col_rows, col_len, _, _, row_at, pos_of, _ = ws
    n = a.shape[0]
    at = 0
    for pos in range(n):
        r = row_at[pos]
        pat_ptr[pos] = at
        lu[pos] = a[r, pos]
        for s in range(row_len[r]):
            j = row_cols[r, s]
            if j != pos and a[r, j] != 0.0:
                at += 1
        row_len[r] = pat_ptr[pos]  # from here: where row r's next entry goes
    pat_ptr[n] = at
    for j in range(n):
        for q in range(col_len[j]):
            i = col_rows[j, q]
            v = a[i, j]
            a[i, j] = 0.0
            if pos_of[i] != j and v != 0.0:
                pat_idx[row_len[i]] = j
                lu[n + row_len[i]] = v
                row_len[i] += 1


@njit(cache=True, error_model="numpy")
def _lu_solve(lu, piv, x, ptr, idx):
    """x = A^-1 x from ``_lu_factor``'s factors, over their nonzeros (skipping exact zeros
    changes no bit)."""
    n = x.size
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    for i in range(n):
        s = x[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            if j >= i:
                break
            s -= lu[n + k] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            if j > i:
                s -= lu[n + k] * x[j]
        x[i] = s / lu[i]


@njit(cache=True, error_model="numpy")
def fill_series(t, params, s_idx, s_f, s_data):
    """Write the series and input ramps at time ``t`` [s] into ``params`` (tables as
    ``compiled._SeriesTables``), evaluated as ``Series.at`` and ``Ramp.at`` do."""
    fill_series_of_row(t, params.reshape((1, params.size)), 0, s_idx, s_f.reshape((1,) + s_f.shape),
                       s_data.reshape((1, s_data.size)))


@njit(cache=True, error_model="numpy")
def fill_series_of_row(t, params, k, s_idx, s_f, s_data):
    """``fill_series`` for row k of stacked (row-first) ``params``, ``s_f``, ``s_data``.
    Indexed rather than given the row's views: an ensemble fills each row at every step, and
    each view costs two atomic reference counts."""
    for m in range(s_idx.shape[0]):
        slot, periodic, start, size = s_idx[m, 0], s_idx[m, 1], s_idx[m, 2], s_idx[m, 3]
        if size == 0:
            params[k, slot] = s_f[k, m, 0] + s_f[k, m, 1] * (t - s_f[k, m, 2])
            continue
        rt = np.fmod(t, s_f[k, m, 0]) if periodic else t  # exact, as math.fmod
        at_values = start + size  # the times at s_data[k, start:start + size], the values after them
        lo, hi = 0, size  # the first i with times[i] >= rt (searchsorted, side="left")
        while lo < hi:
            mid = (lo + hi) // 2
            if s_data[k, start + mid] < rt:
                lo = mid + 1
            else:
                hi = mid
        i = lo
        if i < size and s_data[k, start + i] == rt:
            params[k, slot] = s_data[k, at_values + i]
            continue
        if i >= size:
            i = size - 1
        j = i - 1 if i else 1
        t_j, t_i = s_data[k, start + j], s_data[k, start + i]
        v_j, v_i = s_data[k, at_values + j], s_data[k, at_values + i]
        params[k, slot] = v_j + (v_i - v_j) / (t_i - t_j) * (rt - t_j)


@njit(cache=True, error_model="numpy")
def _with_offsets(c_static, meta, tapes, consts, params, cols, eq_rows, outs, zeros, t, s_idx, s_f, s_data, tw):
    """c(t) (into ``tw[8]``): the static offsets plus the varying constant groups' residuals
    at zero (with the series written into ``params`` first)."""
    fill_series(t, params, s_idx, s_f, s_data)
    c, zero = tw[8], tw[9]
    c[:] = c_static
    evaluate_values(zero, zero, meta, tapes, consts, params, cols, eq_rows, outs, zeros, c, tw[10], 1, tw[14])
    return c


# "contract" lets the product's multiply-adds fuse (FMA, as BLAS's kernels do; no reordering):
# with separate roundings, svZeroDSolver's pulsatileFlow_R_coronary_cycle_error (tolerance
# 1e-9) stalled at a residual of 2.6e-9 where the fused product converges
@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _residual(y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs, zeros,
              zero_out, jac, order, c_rate, c_value, want_jac, tw):
    """The residual at (y_af, ydot_am) into ``tw[6]`` (and its Jacobian into ``jac``, ordered
    by ``order``: ``evaluate``)."""
    n = y_af.size
    r = tw[6]
    r[:] = c
    for row in range(n):  # [E | F] @ [ydot; y] row by row as scipy's CSR product (no BLAS: compiled._csr)
        s = 0.0
        for k in range(lin_ptr[row], lin_ptr[row + 1]):
            col = lin_idx[k]
            s += lin_val[k] * (ydot_am[col] if col < n else y_af[col - n])
        r[row] += s
    for k in range(n):
        zero_out[k] = False
    if want_jac:
        evaluate(y_af, ydot_am, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, jac, order, c_rate, c_value,
                 True, zero_out, 0, tw)
    else:
        evaluate_values(y_af, ydot_am, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, zero_out, 0, tw[14])
    return r


@njit(cache=True, error_model="numpy")
def _start_jacobian(ws, rows, cols, dE, dF, c_rate, c_value):
    """``ws[0]`` = the constant part's c_rate dr/dydot + c_value dr/dy (the tapes add the
    rest); only the entries it can hold are cleared (``_lu_factor`` leaves the rest zero)."""
    jac, base_cols, base_len, order = ws[0], ws[1], ws[2], ws[11]
    for i in range(jac.shape[0]):
        for q in range(base_len[i]):
            jac[i, base_cols[i, q]] = 0.0
    for k in range(rows.size):
        i, j = (order[rows[k]], order[cols[k]]) if order.size else (rows[k], cols[k])
        jac[i, j] += c_rate * dE[k] + c_value * dF[k]


@njit(cache=True, error_model="numpy")
def _scratch(n, max_regs, max_local, meta):
    """The buffers of a Newton solve, kept from step to step: a tape's registers, which
    depend on the unknowns, their derivatives and slots (``_run_tape``), one instance's
    unknowns and rates, the residual, the right-hand side and increment, c(t),
    zeros, the unknowns zeroed after the solve, y_af, ydot_am, no Jacobian, and the
    registers of a group's instances at once (``evaluate_values``)."""
    instances = 1
    for g in range(meta.shape[0]):
        instances = max(instances, meta[g, 0])
    return (np.empty(max_regs), np.empty(max_regs, dtype=np.bool_), np.empty((max_regs, 2 * max_local)),
            np.empty((max_regs, 2), dtype=np.int64), np.empty(max_local), np.empty(max_local),
            np.empty(n), np.empty(n), np.empty(n), np.zeros(n), np.zeros(n, dtype=np.bool_), np.empty(n), np.empty(n),
            np.zeros((1, 1)), np.empty((max_regs, instances)))


@njit(cache=True, error_model="numpy")
def _jacobian_pass(ws, y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta,
                   tapes, consts, params, cols, eq_rows, outs, zeros, zero_out, c_rate, c_value, tw):
    """The residual at (y_af, ydot_am) (into ``tw[6]``, returned) with its Jacobian
    c_rate dr/dydot + c_value dr/dy assembled into ``ws[0]``, the factorisation's workspace
    (``_structure``, built)."""
    _start_jacobian(ws, lin_rows, lin_cols, lin_dE, lin_dF, c_rate, c_value)
    return _residual(y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs,
                     zeros, zero_out, ws[0], ws[11], c_rate, c_value, True, tw)


@njit(cache=True, error_model="numpy")
def _newton(y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
                am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step,
                general, lu, piv, pat_ptr, pat_idx, order, y_out, ydot_out, r_out, factor_y, factor_ydot, ws, tw):
    """``newton_step`` with the factorisation's workspace ``ws`` (``_structure``) and the
    buffers ``tw`` (``_scratch``): (status, iterations, factorisations).

    ``ws`` may be empty (``_no_structure``) if this step is not bound to factorise (neither
    ``exact`` nor ``stale``); if it then must (slow convergence), it returns ``_NO_WORKSPACE``
    before changing ``lu``, and the caller runs the step again with a workspace: the same
    bits. ``ws`` is never reassigned here: numba's copy of a loop-carried tuple at each
    iteration increfs and decrefs each of its 12 arrays (atomic operations), which was a
    third of an ensemble's kernel time when its rows' loop carried it."""
    n = y_n.size
    if (exact or stale) and ws[0].shape[0] == 0:
        return _NO_WORKSPACE, 0, 0
    c = _with_offsets(c, meta, tapes, consts, params, cols, eq_rows, outs, zeros, t, s_idx, s_f, s_data, tw)
    if exact:
        for k in range(n):
            ydot_out[k] = ydot_n[k] * (1.0 - 1.0 / gamma)
            y_out[k] = y_n[k]
    else:
        for k in range(n):
            ydot_out[k] = ydot_n[k]
            y_out[k] = y_n[k] + dt * ydot_n[k]
    zero_out, y_af, ydot_am, no_jac, dydot = tw[10], tw[11], tw[12], tw[13], tw[7]
    c_rate, c_value = am, af * gamma * dt
    previous = np.inf
    factorisations = 0
    for i in range(max_iter):
        for k in range(n):
            y_af[k] = y_n[k] + (y_out[k] - y_n[k]) * af
            ydot_am[k] = ydot_n[k] + (ydot_out[k] - ydot_n[k]) * am
        # a step that factorises anyway (exact Newton, a new step size) takes the Jacobian from
        # the same pass over the tapes as the residual, into ``ws[0]`` (``lu`` keeps the factors
        # in use until a new one is taken); but not at the iterate the last step's count of
        # iterations says converges (if it does not, the pass is redone with the Jacobian)
        must_factor = exact or stale
        with_jac = must_factor and not (exact and i == last_iterations)
        if with_jac:
            r = _jacobian_pass(ws, y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                               meta, tapes, consts, params, cols, eq_rows, outs, zeros, zero_out, c_rate, c_value, tw)
        else:
            r = _residual(y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols,
                          eq_rows, outs, zeros, zero_out, no_jac, order, c_rate, c_value, False, tw)
        norm = 0.0
        finite = True
        for k in range(n):
            a = abs(r[k])
            if not a < np.inf:
                finite = False
            elif a > norm:
                norm = a
        r_out[:] = r
        if finite and norm < atol:
            return CONVERGED, i, factorisations
        if not finite or i == max_iter - 1:
            return DIVERGED, i + 1, factorisations
        slow = general and (norm > stall_ratio * previous or (i == 0 and last_iterations > slow_step))
        if must_factor or slow:
            if not with_jac:
                if ws[0].shape[0] == 0:
                    return _NO_WORKSPACE, i, factorisations
                _jacobian_pass(ws, y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                               meta, tapes, consts, params, cols, eq_rows, outs, zeros, zero_out, c_rate, c_value, tw)
            _lu_factor(ws, lu, piv, pat_ptr, pat_idx, piv[:0])
            factor_y[:] = y_af
            factor_ydot[:] = ydot_am
            factorisations += 1
            stale = False
        previous = norm
        if order.size:  # factors of the reordered Jacobian (_structure): b and x in its order
            for k in range(n):
                dydot[order[k]] = -r[k]
            _lu_solve(lu, piv, dydot, pat_ptr, pat_idx)
            for k in range(n):
                r[k] = dydot[order[k]]
            dydot[:] = r
        else:
            for k in range(n):
                dydot[k] = -r[k]
            _lu_solve(lu, piv, dydot, pat_ptr, pat_idx)
        for k in range(n):
            if zero_out[k]:
                y_out[k] = 0.0
        for k in range(n):
            ydot_out[k] += dydot[k]
            y_out[k] += dydot[k] * (gamma * dt)
    return DIVERGED, max_iter, factorisations


@njit(cache=True, error_model="numpy")
def newton_step(y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
                am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step,
                general, lu, piv, pat_ptr, pat_idx, order, y_out, ydot_out, r_out, factor_y, factor_ydot):
    """One generalized-alpha step (see ``GeneralizedAlpha._newton``).

    Returns (status, iterations, factorisations); the new state in ``y_out``/``ydot_out``,
    the last residual in ``r_out``, the LU in ``lu``/``piv`` (its nonzeros in ``pat_ptr``/
    ``pat_idx``; of the Jacobian reordered by ``order`` if not empty, ``_structure``) and the
    point of the last factorisation in ``factor_y``/``factor_ydot``.

    It makes its factorisation's workspace and buffers, which costs a small network less
    than taking them as arguments (numba unboxes each array of an argument at every call:
    the heart's step, 23 unknowns, took 5-15 % longer); a large network's single step keeps
    them (``newton_step_kept``). The workspace is built when the step is bound to factorise,
    or when it turns out to (``_newton``'s ``_NO_WORKSPACE``: the step is then taken again)."""
    tw = _scratch(y_n.size, max_regs, max_local, meta)
    ws = _structure(y_n.size, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, order) if exact or stale \
        else _no_structure()
    while True:  # at most twice
        status, iterations, factorisations = newton_step_kept(
            y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta, tapes, consts,
            params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data, am, af, gamma, dt, atol,
            max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general, lu, piv, pat_ptr, pat_idx, order,
            y_out, ydot_out, r_out, factor_y, factor_ydot, ws, tw)
        if status != _NO_WORKSPACE:
            return status, iterations, factorisations
        ws = _structure(y_n.size, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, order)


@njit(cache=True, error_model="numpy")
def newton_step_kept(y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                     meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f,
                     s_data, am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step,
                     general, lu, piv, pat_ptr, pat_idx, order, y_out, ydot_out, r_out, factor_y, factor_ydot, ws, tw):
    """``newton_step`` with the network's factorisation workspace and buffers ``ws``, ``tw``
    (``workspace``), kept from call to call: a large network's (over ``compiled.ORDERED_FROM``
    unknowns, whose workspace takes milliseconds to assemble: 5 ms at 1,162). ``ws`` empty:
    see ``_newton``."""
    return _newton(
        y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta, tapes, consts,
        params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data, am, af, gamma, dt, atol,
        max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general, lu, piv, pat_ptr, pat_idx, order, y_out,
        ydot_out, r_out, factor_y, factor_ydot, ws, tw)


@njit(cache=True, error_model="numpy")
def workspace(n, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, max_regs, max_local, order):
    """The factorisation's workspace (``_structure``) and a Newton solve's buffers
    (``_scratch``) of a network of ``n`` unknowns, for ``newton_step_kept``, ``newton_steps`` and
    ``factorise``: made once for a network's packed tapes and constant part, and kept. A
    large network's single step (an FMU's) would otherwise make them at every call, and
    assembling the workspace's n x n arrays costs more than the step (1,162 unknowns: about
    5 ms)."""
    return (_structure(n, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, order),
            _scratch(n, max_regs, max_local, meta))


@njit(cache=True, error_model="numpy")
def newton_steps(y_0, ydot_0, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                 meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t_evals, s_idx, s_f,
                 s_data, time_slots, time_table, am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations,
                 stall_ratio, slow_step, general, lu, piv, pat_ptr, pat_idx, order, ys, ydots, r_out, factor_y,
                 factor_ydot, ws, tw):
    """Time steps of ``dt`` from (y_0, ydot_0) in one call, step m evaluated at ``t_evals[m]``
    with ``params[time_slots]`` = ``time_table[m]`` (the values Python gives at that time),
    each as ``GeneralizedAlpha._step_on`` runs ``newton_step``: a step that diverges without
    exact Newton (``exact`` False) is redone with it.

    The state after step m goes to ``ys[m]``/``ydots[m]``. Returns (steps done, status,
    iterations of the last step, the last step that factorised or -1); on DIVERGED the
    steps done are those before the failing one and ``r_out`` holds its last residual.
    ``ws``, ``tw``: as ``newton_step_kept``'s."""
    y_n, ydot_n = y_0, ydot_0
    last_factor = -1
    for m in range(t_evals.size):
        for j in range(time_slots.size):
            params[time_slots[j]] = time_table[m, j]
        for attempt in (exact, True):
            status, iterations, factorisations = _newton(
                y_n, ydot_n, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta, tapes,
                consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t_evals[m], s_idx, s_f, s_data, am,
                af, gamma, dt, atol, max_iter, attempt, stale, last_iterations, stall_ratio, slow_step, general, lu,
                piv, pat_ptr, pat_idx, order, ys[m], ydots[m], r_out, factor_y, factor_ydot, ws, tw)
            if factorisations:
                stale = False
                last_factor = m
            if status == CONVERGED or exact:
                break
        if status == DIVERGED:
            return m, status, iterations, last_factor
        last_iterations = iterations
        y_n, ydot_n = ys[m], ydots[m]
    return t_evals.size, CONVERGED, last_iterations, last_factor


@njit(cache=True, error_model="numpy")
def factorise(y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
              meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
              c_rate, c_value, lu, piv, pat_ptr, pat_idx, order, ws, tw):
    """The LU of the Jacobian at (y_af, ydot_am) (to restore a saved factorisation); ``ws``,
    ``tw``: as ``newton_step_kept``'s."""
    c = _with_offsets(c, meta, tapes, consts, params, cols, eq_rows, outs, zeros, t, s_idx, s_f, s_data, tw)
    _jacobian_pass(ws, y_af, ydot_am, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta, tapes,
                   consts, params, cols, eq_rows, outs, zeros, tw[10], c_rate, c_value, tw)
    _lu_factor(ws, lu, piv, pat_ptr, pat_idx, piv[:0])


# -- an ensemble's rows, one step each (rom2fmu/ensemble/compiled_rows.py) ------------------------
#
# The rows iterate in blocks held column-wise: entry [j, w] of a block's array (unknowns or
# registers or slots, rows) belongs to the block's row w, so that every loop over the rows runs
# over contiguous memory and vectorises. Rows that have converged or failed stay in their
# columns, masked, rather than compacted.

@njit(cache=True, error_model="numpy")
def _run_tape_block(tape, consts, cbase, params, pbase, n, i, y, ydot, cols, colb, val):
    """``_run_tape``'s values, without derivatives, of instance ``i`` for a block of rows:
    ``y``, ``ydot`` (unknowns, rows), ``params`` (slots, rows), ``val`` (registers, rows);
    local j of the instance is unknown ``cols[colb + j n + i]``. Each operation is decoded
    once for the block and computed as ``_run_tape`` computes it, so every row gets the bits
    of its own pass."""
    width = val.shape[1]
    for m in range(tape.shape[0]):
        op, a, b, c = tape[m, 0], tape[m, 1], tape[m, 2], tape[m, 3]
        # a loop over the rows per operation, the branch outside it: each loop vectorises
        if op == CONST:
            v = consts[cbase + a * n + i]
            for w in range(width):
                val[m, w] = v
        elif op == PARAM:
            s = pbase + a * n + i
            for w in range(width):
                val[m, w] = params[s, w]
        elif op == Y:
            s = cols[colb + a * n + i]
            for w in range(width):
                val[m, w] = y[s, w]
        elif op == YDOT:
            s = cols[colb + a * n + i]
            for w in range(width):
                val[m, w] = ydot[s, w]
        else:
            _operation_block(op, a, b, c, m, val, width)


@njit(cache=True, error_model="numpy")
def _run_tape_instances(tape, consts, cbase, params, pbase, n, y, ydot, cols, colb, val):
    """``_run_tape``'s values, without derivatives, of all ``n`` instances of a group at once:
    ``val[m, i]`` register m of instance i. Each operation is decoded once for the group and
    computed as ``_run_tape`` computes it (``_operation_block``), so every instance gets the
    bits of its own pass."""
    for m in range(tape.shape[0]):
        op, a, b, c = tape[m, 0], tape[m, 1], tape[m, 2], tape[m, 3]
        if op == CONST:
            for i in range(n):
                val[m, i] = consts[cbase + a * n + i]
        elif op == PARAM:
            for i in range(n):
                val[m, i] = params[pbase + a * n + i]
        elif op == Y:
            for i in range(n):
                val[m, i] = y[cols[colb + a * n + i]]
        elif op == YDOT:
            for i in range(n):
                val[m, i] = ydot[cols[colb + a * n + i]]
        else:
            _operation_block(op, a, b, c, m, val, n)


@njit(cache=True, error_model="numpy")
def _operation_block(op, a, b, c, m, val, width):
    """Register m = operation ``op`` of registers a, b (c: WHERE's other branch) for columns
    0..width-1 of ``val``, as ``_run_tape`` computes one value: a loop per operation, the
    branch outside it, so each loop vectorises."""
    if op == ADD:
        for w in range(width):
            val[m, w] = val[a, w] + val[b, w]
    elif op == SUB:
        for w in range(width):
            val[m, w] = val[a, w] - val[b, w]
    elif op == MUL:
        for w in range(width):
            val[m, w] = val[a, w] * val[b, w]
    elif op == DIV:
        for w in range(width):
            val[m, w] = val[a, w] / val[b, w]
    elif op == POW:
        for w in range(width):
            val[m, w] = val[a, w] ** val[b, w]
    elif op == NEG:
        for w in range(width):
            val[m, w] = -val[a, w]
    elif op == ABS:
        for w in range(width):
            val[m, w] = abs(val[a, w])
    elif op == SQRT:
        for w in range(width):
            val[m, w] = math.sqrt(val[a, w])
    elif op == TANH:
        for w in range(width):
            val[m, w] = math.tanh(val[a, w])
    elif op == EXP:
        for w in range(width):
            val[m, w] = math.exp(val[a, w])
    elif op == LOG:
        for w in range(width):
            val[m, w] = math.log(val[a, w])
    elif op == COS:
        for w in range(width):
            val[m, w] = math.cos(val[a, w])
    elif op == SIN:
        for w in range(width):
            val[m, w] = math.sin(val[a, w])
    elif op == SIGN:
        for w in range(width):
            val[m, w] = 1.0 if val[a, w] > 0.0 else (-1.0 if val[a, w] < 0.0 else 0.0)
    elif op == MAX:
        for w in range(width):
            val[m, w] = val[a, w] if val[a, w] >= val[b, w] else val[b, w]
    elif op == MIN:
        for w in range(width):
            val[m, w] = val[a, w] if val[a, w] <= val[b, w] else val[b, w]
    elif op == LT:
        for w in range(width):
            val[m, w] = 1.0 if val[a, w] < val[b, w] else 0.0
    elif op == LE:
        for w in range(width):
            val[m, w] = 1.0 if val[a, w] <= val[b, w] else 0.0
    elif op == GT:
        for w in range(width):
            val[m, w] = 1.0 if val[a, w] > val[b, w] else 0.0
    elif op == GE:
        for w in range(width):
            val[m, w] = 1.0 if val[a, w] >= val[b, w] else 0.0
    elif op == AND:
        for w in range(width):
            val[m, w] = 1.0 if (val[a, w] != 0.0 and val[b, w] != 0.0) else 0.0
    elif op == OR:
        for w in range(width):
            val[m, w] = 1.0 if (val[a, w] != 0.0 or val[b, w] != 0.0) else 0.0
    elif op == WHERE:
        for w in range(width):
            val[m, w] = val[b, w] if val[a, w] != 0.0 else val[c, w]
    else:  # DETACH
        for w in range(width):
            val[m, w] = val[a, w]


@njit(cache=True, error_model="numpy")
def _tapes_block(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, offset, r, zero_out, val):
    """``evaluate`` without the Jacobian for a block of rows (``_run_tape_block``'s layout):
    the residuals of the groups whose offset flag is ``offset`` added to ``r``, ``zero_out``
    set as ``evaluate`` sets it."""
    width = val.shape[1]
    for g in range(meta.shape[0]):
        if meta[g, 12] != offset:
            continue
        ng, _, neq, tape, cb, colb, rowb, outb, zb, nz, pb = _group(meta, tapes, g)
        for i in range(ng):
            _run_tape_block(tape, consts, cb, params, pb, ng, i, y, ydot, cols, colb, val)
            for e in range(neq):
                row, reg = eq_rows[rowb + e * ng + i], outs[outb + e]
                for w in range(width):
                    r[row, w] += val[reg, w]
            for q in range(nz):
                reg, col = zeros[zb + 2 * q + 1], cols[colb + zeros[zb + 2 * q] * ng + i]
                for w in range(width):
                    if val[reg, w] < 0.5:
                        zero_out[col, w] = True


@njit(cache=True, error_model="numpy")
def _residual_block(y_af, ydot_am, cs, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs, zeros,
                    zero_out, r, val, acc):
    """``_residual`` without the Jacobian for a block of rows (``_run_tape_block``'s layout;
    ``cs`` c(t), ``lin_val`` (nonzeros, rows) the constant part's CSR values) into ``r``."""
    n, width = y_af.shape
    for row in range(n):
        for w in range(width):
            acc[w] = 0.0
        for e in range(lin_ptr[row], lin_ptr[row + 1]):
            col = lin_idx[e]
            if col < n:
                for w in range(width):
                    acc[w] += lin_val[e, w] * ydot_am[col, w]
            else:
                for w in range(width):
                    acc[w] += lin_val[e, w] * y_af[col - n, w]
        for w in range(width):
            r[row, w] = cs[row, w] + acc[w]
            zero_out[row, w] = False
    _tapes_block(y_af, ydot_am, meta, tapes, consts, params, cols, eq_rows, outs, zeros, 0, r, zero_out, val)


@njit(cache=True, error_model="numpy")
def _lu_solve_block(lu, x, piv, ptr, idx):
    """``_lu_solve`` for a block of rows whose factors have one pattern (``piv``, ``ptr``,
    ``idx``): column w of ``x`` (unknowns, rows) is row w's right-hand side, column w of
    ``lu`` (packed values, rows) its factors. Each row's operations are ``_lu_solve``'s, in
    its order."""
    n, width = x.shape
    for k in range(n):
        p = piv[k]
        if p != k:
            for w in range(width):
                x[k, w], x[p, w] = x[p, w], x[k, w]
    for i in range(n):
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if j >= i:
                break
            for w in range(width):
                x[i, w] -= lu[n + q, w] * x[j, w]
    for i in range(n - 1, -1, -1):
        for q in range(ptr[i], ptr[i + 1]):
            j = idx[q]
            if j > i:
                for w in range(width):
                    x[i, w] -= lu[n + q, w] * x[j, w]
        _divide(x[i], lu[i])


@njit(cache=True, error_model="numpy")
def _divide(x, d):
    """x /= d, elementwise. Its own function for the vectoriser: inline in ``_lu_solve_block``'s
    loop over decreasing rows, LLVM's overlap check for it, hoisted out of that loop, gave up
    on the negative stride and ran the scalar loop (a quarter of VMR 0104's block solve)."""
    for w in range(x.size):
        x[w] = x[w] / d[w]


@njit(cache=True, error_model="numpy")
def _factors_to_column(lu_k, lu, w, ptr):
    """Row w's packed factors ``lu_k`` (pattern ``ptr``) into column w of a block's ``lu``: the
    values in use only (n + ptr[n] of n (n + 1); each goes to its own cache line)."""
    for q in range(ptr.size - 1 + ptr[-1]):
        lu[q, w] = lu_k[q]


@njit(cache=True, error_model="numpy")
def _factors_of_column(lu, w, lu_k, ptr):
    """``_factors_to_column`` the other way."""
    for q in range(ptr.size - 1 + ptr[-1]):
        lu_k[q] = lu[q, w]


@njit(cache=True, error_model="numpy")
def _same_pattern(piv, ptr, idx, ref_piv, ref_ptr, ref_idx):
    """Whether factors of pattern (piv, ptr, idx) have the reference's; the first pattern
    given becomes the reference (``ref_ptr[-1]`` < 0: none yet)."""
    n = piv.size
    if ref_ptr[n] < 0:
        ref_piv[:] = piv
        ref_ptr[:] = ptr
        ref_idx[:ptr[n]] = idx[:ptr[n]]
        return True
    for i in range(n):
        if piv[i] != ref_piv[i]:
            return False
    for i in range(n + 1):
        if ptr[i] != ref_ptr[i]:
            return False
    for q in range(ptr[n]):
        if idx[q] != ref_idx[q]:
            return False
    return True


@njit(cache=True, error_model="numpy")
def _max_norms(r, n, w0, w1, norm, finite):
    """Columns w0 <= w < w1 of a block's residuals ``r`` (n, B): the largest finite |r[j, w]|
    into ``norm[w]`` and whether all are finite into ``finite[w]``. The rows' loop is innermost,
    over contiguous memory, into arrays made here: LLVM then knows that they overlap no
    argument and keeps the loop vectorised without masked stores (3x faster than into
    ``norm`` at 77 x 128)."""
    largest, bad = np.zeros(w1 - w0), np.zeros(w1 - w0)
    for j in range(n):
        rj = r[j, w0:w1]  # a row's view: 40 % faster than indexing r (7 us against 12)
        for w in range(w1 - w0):
            a = abs(rj[w])
            fin = a < np.inf
            largest[w] = max(largest[w], a if fin else 0.0)
            bad[w] += 0.0 if fin else 1.0
    for w in range(w1 - w0):
        norm[w0 + w], finite[w0 + w] = largest[w], bad[w] == 0.0


@njit(cache=True, error_model="numpy", nogil=True)  # a Dask worker's event loop runs on meanwhile
def rows_steps(active, y, ydot, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
               meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t_evals, s_idx, s_f, s_data,
               am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general,
               blocks, piv, pat_ptr, pat_idx, prefer, shared, ref_piv, ref_ptr, ref_idx, failure, failed_step,
               keep_from, keep_cols, kept):
    """Generalized-alpha steps of ``dt`` of every active row k of an ensemble of one network,
    step m evaluated at ``t_evals[m]``.

    Row k's arrays are index k of the stacked ones (``y``, ``ydot``, ``c``, ``lin_val``,
    ``lin_dE``, ``lin_dF``, ``params``, ``s_f``, ``s_data``, ``stale``, ``last_iterations``,
    ``piv``, ``pat_ptr``, ``pat_idx``, ``shared``); its packed factors
    (``_lu_factor``) are column k % B of ``blocks[k // B]`` (blocks, n (n + 1), B rows);
    the others are the network's.

    Each row takes the steps of ``_newton`` as ``GeneralizedAlpha._step_on`` calls it (the
    predictor, the stopping rule, when to refactorise, its own factorisation reused; once
    more with exact Newton where it diverged, unless ``exact``), but the rows iterate side by
    side in blocks of B, column-wise (see above): a block's residuals come from one pass over
    the tapes (``_residual_block``), and its rows whose factors have the reference pattern
    (``ref_piv``, ``ref_ptr``, ``ref_idx``: the first factorised row's, kept from call to
    call; ``shared[k]``: row k's have it) solve together (``_lu_solve_block``); the
    Jacobians, factorisations and the other rows' solves go row by row. The factorisations
    prefer the pivots ``prefer`` (``_lu_factor``'s threshold pivoting, where a single run
    pivots partially: the rows differ from their single runs by rounding, within
    svZeroDSolver's 1e-7 rule), so a row's bits depend on no other row.

    The new state replaces ``y[k]``, ``ydot[k]``; after step m >= ``keep_from``,
    ``kept[m - keep_from, k]`` = ``y[k, keep_cols]``. A row that diverges keeps its state,
    becomes inactive and gets ``failed_step[k]`` = m and ``failure[k]`` = (row of the largest
    finite |residual| (0 if none), the largest |residual| (NaN if one is), iterations). The
    buffers are made once for all the steps."""
    count, n = y.shape
    width, nval, nlin, npar = blocks.shape[2], blocks.shape[1], lin_val.shape[1], params.shape[1]
    no_order = np.zeros(0, dtype=np.int64)
    ws = _structure(n, lin_rows, lin_cols, meta, tapes, cols, eq_rows, outs, no_order)
    tw = _scratch(n, max_regs, max_local, meta)
    # every block's rows as columns for all the steps: the state, c, the constant part, the values
    nb = blocks.shape[0]
    ys, ydots, cb, lvb, pvb = np.zeros((nb, n, width)), np.zeros((nb, n, width)), np.zeros((nb, n, width)), \
        np.zeros((nb, nlin, width)), np.zeros((nb, npar, width))
    for k in range(count):
        b, w = k // width, k % width
        ys[b, :, w], ydots[b, :, w], cb[b, :, w], lvb[b, :, w], pvb[b, :, w] = y[k], ydot[k], c[k], lin_val[k], params[k]
    # a block's columns in a step
    yo, ydo = np.zeros((n, width)), np.zeros((n, width))
    yaf, ydam, r, cs, dx = np.zeros((n, width)), np.zeros((n, width)), np.zeros((n, width)), np.zeros((n, width)), \
        np.zeros((n, width))
    zero_out, ignored, zero = np.zeros((n, width), dtype=np.bool_), np.zeros((n, width), dtype=np.bool_), \
        np.zeros((n, width))
    val, acc = np.zeros((max_regs, width)), np.zeros(width)
    previous, norm, finite = np.zeros(width), np.zeros(width), np.zeros(width, dtype=np.bool_)
    live, moving, converged = np.zeros(width, dtype=np.bool_), np.zeros(width, dtype=np.bool_), np.zeros(count, dtype=np.bool_)
    iterations = np.zeros(count, dtype=np.int64)
    # one row's vectors, for the steps taken row by row
    ya, yda, ck, zk, xk, lu_k = np.empty(n), np.empty(n), np.empty(n), np.zeros(n, dtype=np.bool_), np.empty(n), \
        np.empty(nval)
    r_last, fy, fyd, y_k, ydot_k = np.zeros((count, n)), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    buffers = (ys, ydots, cb, lvb, pvb, yo, ydo, yaf, ydam, r, cs, dx, zero_out, ignored, zero, val, acc, previous, norm,
               finite, live, moving, converged, iterations, ya, yda, ck, zk, xk, lu_k, r_last, fy, fyd, y_k, ydot_k,
               no_order)
    for m in range(t_evals.size):
        t = t_evals[m]
        converged[:] = False
        _rows_step(active, y, ydot, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF, meta, tapes,
                   consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data, am, af, gamma,
                   dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general, blocks, piv,
                   pat_ptr, pat_idx, prefer, shared, ref_piv, ref_ptr, ref_idx, failure, buffers, ws, tw)
        for k in range(count):
            if not active[k] and failed_step[k] < 0:
                failed_step[k] = m
        if m >= keep_from:
            for k in range(count):
                for q in range(keep_cols.size):
                    kept[m - keep_from, k, q] = ys[k // width, keep_cols[q], k % width]
    for k in range(count):
        y[k], ydot[k] = ys[k // width, :, k % width], ydots[k // width, :, k % width]


@njit(cache=True, error_model="numpy")
def _rows_step(active, y, ydot, c, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
               meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
               am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general,
               blocks, piv, pat_ptr, pat_idx, prefer, shared, ref_piv, ref_ptr, ref_idx, failure, buffers, ws, tw):
    """One step of ``rows_steps`` at ``t`` with its ``buffers`` and the factorisation's
    workspace ``ws`` (``_structure``, built)."""
    ys, ydots, cb, lvb, pvb, yo, ydo, yaf, ydam, r, cs, dx, zero_out, ignored, zero, val, acc, previous, norm, finite, \
        live, moving, converged, iterations, ya, yda, ck, zk, xk, lu_k, r_last, fy, fyd, y_k, ydot_k, no_order = buffers
    count, n = y.shape
    width = blocks.shape[2]
    c_rate, c_value, gdt = am, af * gamma * dt, gamma * dt
    for first in range(0, count, width):
        b = first // width
        lu, y0, yd0, lv, pv = blocks[b], ys[b], ydots[b], lvb[b], pvb[b]
        rows = min(width, count - first)
        for w in range(width):
            k = first + w
            live[w], previous[w] = False, np.inf
            if w >= rows or not active[k]:
                continue  # its columns keep what they held (zeros, or the row's last state)
            live[w] = True
            fill_series_of_row(t, params, k, s_idx, s_f, s_data)
            for q in range(s_idx.shape[0]):
                pv[s_idx[q, 0], w] = params[k, s_idx[q, 0]]
        cs[:] = cb[b]
        _tapes_block(zero, zero, meta, tapes, consts, pv, cols, eq_rows, outs, zeros, 1, cs, ignored, val)
        for j in range(n):
            for w in range(width):
                if exact:
                    ydo[j, w] = yd0[j, w] * (1.0 - 1.0 / gamma)
                    yo[j, w] = y0[j, w]
                else:
                    ydo[j, w] = yd0[j, w]
                    yo[j, w] = y0[j, w] + dt * yd0[j, w]
        for i in range(max_iter):
            for j in range(n):
                for w in range(width):
                    yaf[j, w] = y0[j, w] + (yo[j, w] - y0[j, w]) * af
                    ydam[j, w] = yd0[j, w] + (ydo[j, w] - yd0[j, w]) * am
            batched = False
            for w in range(width):
                if live[w]:
                    k = first + w
                    batched = batched or not ((exact or stale[k]) and not (exact and i == last_iterations[k]))
            if batched:
                _residual_block(yaf, ydam, cs, lin_ptr, lin_idx, lv, meta, tapes, consts, pv, cols, eq_rows, outs, zeros,
                                zero_out, r, val, acc)
            _max_norms(r, n, 0, width, norm, finite)
            any_moving = False
            for w in range(width):
                moving[w] = False
                if not live[w]:
                    continue
                k = first + w
                must_factor = exact or stale[k]
                with_jac = must_factor and not (exact and i == last_iterations[k])
                if with_jac:  # this row's residual and Jacobian from one pass, alone
                    ya[:], yda[:], ck[:] = yaf[:, w], ydam[:, w], cs[:, w]
                    rk = _jacobian_pass(ws, ya, yda, ck, lin_ptr, lin_idx, lin_val[k], lin_rows, lin_cols, lin_dE[k],
                                        lin_dF[k], meta, tapes, consts, params[k], cols, eq_rows, outs, zeros, zk, c_rate,
                                        c_value, tw)
                    r[:, w], zero_out[:, w] = rk, zk
                    _max_norms(r, n, w, w + 1, norm, finite)
                nrm, fin = norm[w], finite[w]
                if fin and nrm < atol:
                    converged[k], iterations[k], live[w] = True, i, False
                    continue
                if not fin or i == max_iter - 1:
                    iterations[k], live[w] = i + 1, False
                    r_last[k] = r[:, w]
                    continue
                slow = general and (nrm > stall_ratio * previous[w] or (i == 0 and last_iterations[k] > slow_step))
                if must_factor or slow:
                    if not with_jac:  # the Jacobian at this iterate: a pass again, alone
                        ya[:], yda[:], ck[:] = yaf[:, w], ydam[:, w], cs[:, w]
                        _jacobian_pass(ws, ya, yda, ck, lin_ptr, lin_idx, lin_val[k], lin_rows, lin_cols, lin_dE[k],
                                       lin_dF[k], meta, tapes, consts, params[k], cols, eq_rows, outs, zeros, zk, c_rate,
                                       c_value, tw)
                    _lu_factor(ws, lu_k, piv[k], pat_ptr[k], pat_idx[k], prefer)
                    _factors_to_column(lu_k, lu, w, pat_ptr[k])
                    shared[k] = _same_pattern(piv[k], pat_ptr[k], pat_idx[k], ref_piv, ref_ptr, ref_idx)
                    stale[k] = False
                previous[w] = nrm
                moving[w], any_moving = True, True
            if not any_moving:
                break
            for j in range(n):
                for w in range(width):
                    dx[j, w] = -r[j, w]
            _lu_solve_block(lu, dx, ref_piv, ref_ptr, ref_idx)
            for w in range(width):
                k = first + w
                if moving[w] and not shared[k]:  # factors of another pattern: alone
                    xk[:] = -r[:, w]
                    _factors_of_column(lu, w, lu_k, pat_ptr[k])
                    _lu_solve(lu_k, piv[k], xk, pat_ptr[k], pat_idx[k])
                    dx[:, w] = xk
            for j in range(n):  # selects, not branches, so that the loop vectorises (the same bits)
                for w in range(width):
                    step = dx[j, w]
                    new_yo = (0.0 if zero_out[j, w] else yo[j, w]) + step * gdt
                    new_ydo = ydo[j, w] + step
                    yo[j, w] = new_yo if moving[w] else yo[j, w]
                    ydo[j, w] = new_ydo if moving[w] else ydo[j, w]
        for w in range(min(width, count - first)):
            k = first + w
            if not active[k]:
                continue
            if not converged[k] and not exact:  # once more with exact Newton, as GeneralizedAlpha._step_on
                y_k[:], ydot_k[:] = y0[:, w], yd0[:, w]
                _factors_of_column(lu, w, lu_k, pat_ptr[k])
                status, its, factorisations = _newton(
                    y_k, ydot_k, c[k], lin_ptr, lin_idx, lin_val[k], lin_rows, lin_cols, lin_dE[k],
                    lin_dF[k], meta, tapes, consts, params[k], cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx,
                    s_f[k], s_data[k], am, af, gamma, dt, atol, max_iter, True, stale[k], last_iterations[k], stall_ratio,
                    slow_step, general, lu_k, piv[k], pat_ptr[k], pat_idx[k], no_order, ya, yda, r_last[k], fy, fyd, ws,
                    tw)
                if factorisations:
                    _factors_to_column(lu_k, lu, w, pat_ptr[k])
                    stale[k] = False
                    shared[k] = _same_pattern(piv[k], pat_ptr[k], pat_idx[k], ref_piv, ref_ptr, ref_idx)
                converged[k], iterations[k] = status == CONVERGED, its
                if converged[k]:
                    yo[:, w], ydo[:, w] = ya, yda
            if converged[k]:
                last_iterations[k] = iterations[k]
                continue
            active[k] = False
            worst, largest, nrm, fin = 0, -1.0, 0.0, False
            for j in range(n):
                a = abs(r_last[k, j])
                if a != a:
                    nrm = np.nan
                    continue
                fin = fin or a < np.inf
                if a > largest:
                    worst, largest = j, a
                if a > nrm:
                    nrm = a
            failure[k, 0], failure[k, 1], failure[k, 2] = worst if fin else 0, nrm, iterations[k]
        for j in range(n):  # the converged rows' new state
            for w in range(rows):
                if converged[first + w]:
                    y0[j, w], yd0[j, w] = yo[j, w], ydo[j, w]
