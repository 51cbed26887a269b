"""The compiled Newton step of the 0D solver (numba): the network's residual and Jacobian
from the blocks' tapes (``trace.py``) fused with the constant part, a dense LU reused while
Newton converges, and the generalized-alpha update, all in one call per time step.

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

# op codes, as trace.py numbers them
CONST, Y, YDOT, ADD, SUB, MUL, DIV, POW, NEG, ABS, SQRT, TANH, EXP, LOG, COS, SIN, SIGN, \
    MAX, MIN, LT, LE, GT, GE, AND, OR, WHERE, DETACH, PARAM = range(28)

#: status codes of ``newton_step``
CONVERGED, DIVERGED = 0, 1


@njit(cache=True, error_model="numpy")
def _run_tape(tape, consts, cbase, params, pbase, n, i, yl, ydl, val, grad, has, n_local, want_grad):
    """Evaluate one instance's tape: values in ``val``, derivatives (y slots then ydot slots)
    in ``grad`` where ``has`` says a register depends on the unknowns."""
    ns = 2 * n_local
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
                for s in range(ns):
                    grad[m, s] = 0.0
                grad[m, a if op == Y else n_local + a] = 1.0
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
                    for s in range(ns):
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
            for s in range(ns):
                g = 0.0
                if ha:
                    g += fa * grad[a, s]
                if hb:
                    g += fb * grad[b, s]
                grad[m, s] = g


@njit(cache=True, error_model="numpy")
def evaluate(y, ydot, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, jac, c_rate, c_value, want_jac,
             zero_out, max_regs, max_local, offset):
    """Add the residuals of the groups whose offset flag is ``offset`` to ``r`` (and
    c_rate dr/dydot + c_value dr/dy to ``jac``); ``zero_out[k]`` is set True for each unknown
    a switch zeroes after the linear solve."""
    val = np.empty(max_regs)
    has = np.empty(max_regs, dtype=np.bool_)
    grad = np.empty((max_regs if want_jac else 1, 2 * max_local))
    yl = np.empty(max_local)
    ydl = np.empty(max_local)
    for g in range(meta.shape[0]):
        if meta[g, 12] != offset:
            continue
        n, nl, neq = meta[g, 0], meta[g, 1], meta[g, 2]
        tape = tapes[meta[g, 3]:meta[g, 3] + meta[g, 4]]
        cb, colb, rowb, outb, zb, nz = meta[g, 5], meta[g, 6], meta[g, 7], meta[g, 8], meta[g, 9], meta[g, 10]
        for i in range(n):
            for j in range(nl):
                k = cols[colb + j * n + i]
                yl[j] = y[k]
                ydl[j] = ydot[k]
            _run_tape(tape, consts, cb, params, meta[g, 11], n, i, yl, ydl, val, grad, has, nl, want_jac)
            for e in range(neq):
                reg = outs[outb + e]
                row = eq_rows[rowb + e * n + i]
                r[row] += val[reg]
                if want_jac and has[reg]:
                    for j in range(nl):
                        col = cols[colb + j * n + i]
                        jac[row, col] += c_value * grad[reg, j] + c_rate * grad[reg, nl + j]
            for z in range(nz):
                if val[zeros[zb + 2 * z + 1]] < 0.5:
                    zero_out[cols[colb + zeros[zb + 2 * z] * n + i]] = True


@njit(cache=True, error_model="numpy")
def _lu_factor(a, piv):
    """In-place LU with partial pivoting (a = P L U, L unit lower).

    Row k's update of the rows below runs over the nonzeros of the pivot row only: a
    network's Jacobian is sparse, and subtracting f * 0 changes no bit of a finite entry,
    so this is the dense elimination at the cost of its nonzeros."""
    n = a.shape[0]
    nonzero = np.empty(n, dtype=np.int64)
    for k in range(n):
        p = k
        best = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > best:
                best, p = abs(a[i, k]), i
        piv[k] = p
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        d = a[k, k]
        if d == 0.0:
            continue  # a zero pivot: the solve gives non-finite values and Newton reports it
        m = 0
        for j in range(k + 1, n):
            if a[k, j] != 0.0:
                nonzero[m] = j
                m += 1
        for i in range(k + 1, n):
            if a[i, k] == 0.0:
                continue
            f = a[i, k] / d
            a[i, k] = f
            for q in range(m):
                j = nonzero[q]
                a[i, j] -= f * a[k, j]


@njit(cache=True, error_model="numpy")
def _lu_pattern(a, ptr, idx):
    """The nonzeros of the LU factors, row by row in ascending columns (the solves skip the
    rest: a network's factors are sparse, and skipping exact zeros changes no bit). Worth it
    for factors reused over many solves; ``ptr[n] = -1`` marks factors solved densely."""
    n = a.shape[0]
    k = 0
    for i in range(n):
        ptr[i] = k
        for j in range(n):
            if a[i, j] != 0.0 and j != i:
                idx[k] = j
                k += 1
    ptr[n] = k


@njit(cache=True, error_model="numpy")
def _lu_solve(a, piv, b, ptr, idx):
    n = a.shape[0]
    x = b.copy()
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
    if ptr[n] < 0:
        for i in range(n):
            s = x[i]
            for j in range(i):
                s -= a[i, j] * x[j]
            x[i] = s
        for i in range(n - 1, -1, -1):
            s = x[i]
            for j in range(i + 1, n):
                s -= a[i, j] * x[j]
            x[i] = s / a[i, i]
        return x
    for i in range(n):
        s = x[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            if j >= i:
                break
            s -= a[i, j] * x[j]
        x[i] = s
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(ptr[i], ptr[i + 1]):
            j = idx[k]
            if j > i:
                s -= a[i, j] * x[j]
        x[i] = s / a[i, i]
    return x


@njit(cache=True, error_model="numpy")
def fill_series(t, params, s_idx, s_f, s_data):
    """Write the series and input ramps at time ``t`` [s] into ``params`` (tables as
    ``compiled._SeriesTables``), evaluated as ``Series.at`` and ``Ramp.at`` do."""
    for m in range(s_idx.shape[0]):
        slot, periodic, start, size = s_idx[m, 0], s_idx[m, 1], s_idx[m, 2], s_idx[m, 3]
        if size == 0:
            params[slot] = s_f[m, 0] + s_f[m, 1] * (t - s_f[m, 2])
            continue
        rt = np.fmod(t, s_f[m, 0]) if periodic else t  # exact, as math.fmod
        times = s_data[start:start + size]
        values = s_data[start + size:start + 2 * size]
        lo, hi = 0, size  # the first k with times[k] >= rt (searchsorted, side="left")
        while lo < hi:
            mid = (lo + hi) // 2
            if times[mid] < rt:
                lo = mid + 1
            else:
                hi = mid
        k = lo
        if k < size and times[k] == rt:
            params[slot] = values[k]
            continue
        if k >= size:
            k = size - 1
        j = k - 1 if k else 1
        params[slot] = values[j] + (values[k] - values[j]) / (times[k] - times[j]) * (rt - times[j])


@njit(cache=True, error_model="numpy")
def _with_offsets(c_static, meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f,
                  s_data):
    """c(t): the static offsets plus the varying constant groups' residuals at zero (with the
    series written into ``params`` first)."""
    fill_series(t, params, s_idx, s_f, s_data)
    c = c_static.copy()
    zero = np.zeros(c.size)
    evaluate(zero, zero, meta, tapes, consts, params, cols, eq_rows, outs, zeros, c, np.zeros((1, 1)), 0.0, 0.0,
             False, np.zeros(c.size, dtype=np.bool_), max_regs, max_local, 1)
    return c


@njit(cache=True, error_model="numpy")
def _residual(y_af, ydot_am, c, lin_dense, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs, zeros,
              zero_out, max_regs, max_local, jac, c_rate, c_value, want_jac):
    n = y_af.size
    if lin_dense.shape[0]:  # [E | F] @ [ydot; y] as numpy's dense product (the same BLAS call)
        r = np.dot(lin_dense, np.concatenate((ydot_am, y_af)))
        r += c
    else:
        r = c.copy()
        for row in range(n):  # row by row as scipy's CSR product
            s = 0.0
            for k in range(lin_ptr[row], lin_ptr[row + 1]):
                col = lin_idx[k]
                s += lin_val[k] * (ydot_am[col] if col < n else y_af[col - n])
            r[row] += s
    for k in range(n):
        zero_out[k] = False
    evaluate(y_af, ydot_am, meta, tapes, consts, params, cols, eq_rows, outs, zeros, r, jac, c_rate, c_value, want_jac,
             zero_out, max_regs, max_local, 0)
    return r


@njit(cache=True, error_model="numpy")
def _linear_jacobian(jac, rows, cols, dE, dF, c_rate, c_value):
    """``jac`` = the constant part's c_rate dr/dydot + c_value dr/dy (the tapes add the rest)."""
    jac[:, :] = 0.0
    for k in range(rows.size):
        jac[rows[k], cols[k]] += c_rate * dE[k] + c_value * dF[k]


@njit(cache=True, error_model="numpy")
def newton_step(y_n, ydot_n, c, lin_dense, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
                meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
                am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step,
                general, lu, piv, pat_ptr, pat_idx, y_out, ydot_out, r_out, factor_y, factor_ydot):
    """One generalized-alpha step (see ``GeneralizedAlpha._newton``).

    Returns (status, iterations, factorisations); the new state in ``y_out``/``ydot_out``,
    the last residual in ``r_out``, the LU in ``lu``/``piv`` and the point of the last
    factorisation in ``factor_y``/``factor_ydot``."""
    n = y_n.size
    c = _with_offsets(c, meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f,
                     s_data)
    if exact:
        for k in range(n):
            ydot_out[k] = ydot_n[k] * (1.0 - 1.0 / gamma)
            y_out[k] = y_n[k]
    else:
        for k in range(n):
            ydot_out[k] = ydot_n[k]
            y_out[k] = y_n[k] + dt * ydot_n[k]
    zero_out = np.zeros(n, dtype=np.bool_)
    y_af = np.empty(n)
    ydot_am = np.empty(n)
    c_rate, c_value = am, af * gamma * dt
    previous = np.inf
    factorisations = 0
    no_jac = np.zeros((1, 1))
    jac = np.empty((n, n))
    for i in range(max_iter):
        for k in range(n):
            y_af[k] = y_n[k] + (y_out[k] - y_n[k]) * af
            ydot_am[k] = ydot_n[k] + (ydot_out[k] - ydot_n[k]) * am
        # a step that factorises anyway (exact Newton, a new step size) takes the Jacobian from
        # the same pass over the tapes as the residual, into ``jac`` (``lu`` keeps the factors
        # in use until a new one is taken)
        with_jac = exact or stale
        if with_jac:
            _linear_jacobian(jac, lin_rows, lin_cols, lin_dE, lin_dF, c_rate, c_value)
        r = _residual(y_af, ydot_am, c, lin_dense, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs,
                      zeros, zero_out, max_regs, max_local, jac if with_jac else no_jac, c_rate, c_value, with_jac)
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
        if with_jac or slow:
            if not with_jac:
                _linear_jacobian(jac, lin_rows, lin_cols, lin_dE, lin_dF, c_rate, c_value)
                _residual(y_af, ydot_am, c, lin_dense, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols,
                          eq_rows, outs, zeros, zero_out, max_regs, max_local, jac, c_rate, c_value, True)
            lu[:, :] = jac
            _lu_factor(lu, piv)
            if exact:  # one solve per factorisation: the pattern would cost as much as it saves
                pat_ptr[n] = -1
            else:
                _lu_pattern(lu, pat_ptr, pat_idx)
            factor_y[:] = y_af
            factor_ydot[:] = ydot_am
            factorisations += 1
            stale = False
        previous = norm
        dydot = _lu_solve(lu, piv, -r, pat_ptr, pat_idx)
        for k in range(n):
            if zero_out[k]:
                y_out[k] = 0.0
        for k in range(n):
            ydot_out[k] += dydot[k]
            y_out[k] += dydot[k] * (gamma * dt)
    return DIVERGED, max_iter, factorisations


@njit(cache=True, error_model="numpy")
def factorise(y_af, ydot_am, c, lin_dense, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
              meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
              c_rate, c_value, lu, piv,
              pat_ptr, pat_idx):
    """The LU of the Jacobian at (y_af, ydot_am) (to restore a saved factorisation)."""
    n = y_af.size
    c = _with_offsets(c, meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f,
                     s_data)
    _linear_jacobian(lu, lin_rows, lin_cols, lin_dE, lin_dF, c_rate, c_value)
    _residual(y_af, ydot_am, c, lin_dense, lin_ptr, lin_idx, lin_val, meta, tapes, consts, params, cols, eq_rows, outs, zeros,
              np.zeros(n, dtype=np.bool_), max_regs, max_local, lu, c_rate, c_value, True)
    _lu_factor(lu, piv)
    _lu_pattern(lu, pat_ptr, pat_idx)


# -- an ensemble's rows, one step each (rom2fmu/ensemble/compiled_rows.py) ------------------------

@njit(cache=True, error_model="numpy")
def rows_step(active, y, ydot, c, lin_dense, lin_ptr, lin_idx, lin_val, lin_rows, lin_cols, lin_dE, lin_dF,
              meta, tapes, consts, params, cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx, s_f, s_data,
              am, af, gamma, dt, atol, max_iter, exact, stale, last_iterations, stall_ratio, slow_step, general,
              lu, piv, pat_ptr, pat_idx, failure):
    """One generalized-alpha step of every active row k of an ensemble of one network.

    Row k's arrays are index k of the stacked ones (``y``, ``ydot``, ``c``, ``lin_dense``,
    ``lin_val``, ``lin_dE``, ``lin_dF``, ``params``, ``s_f``, ``s_data``, ``stale``,
    ``last_iterations``, ``lu``, ``piv``, ``pat_ptr``, ``pat_idx``); the others are the
    network's. Each row is one ``newton_step`` as ``GeneralizedAlpha._step_on`` calls it: once
    more with exact Newton where it diverged (unless ``exact``), its own factorisation reused.
    The new state replaces ``y[k]``, ``ydot[k]``. A row that still diverges keeps its state,
    becomes inactive and gets ``failure[k]`` = (row of the largest finite |residual| (0 if
    none), the largest |residual| (NaN if one is), iterations)."""
    n = y.shape[1]
    y_out, ydot_out, r, fy, fyd = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(y.shape[0]):
        if not active[k]:
            continue
        status, iterations = DIVERGED, 0
        for attempt in range(1 if exact else 2):
            exact_newton = exact or attempt == 1
            status, iterations, factorisations = newton_step(
                y[k], ydot[k], c[k], lin_dense[k], lin_ptr, lin_idx, lin_val[k], lin_rows, lin_cols, lin_dE[k],
                lin_dF[k], meta, tapes, consts, params[k], cols, eq_rows, outs, zeros, max_regs, max_local, t, s_idx,
                s_f[k], s_data[k], am, af, gamma, dt, atol, max_iter, exact_newton, stale[k],
                last_iterations[k], stall_ratio, slow_step, general, lu[k], piv[k], pat_ptr[k], pat_idx[k], y_out,
                ydot_out, r, fy, fyd)
            if factorisations:
                stale[k] = False
            if status == CONVERGED:
                break
        if status == CONVERGED:
            last_iterations[k] = iterations
            y[k, :] = y_out
            ydot[k, :] = ydot_out
            continue
        active[k] = False
        worst, largest, norm, finite = 0, -1.0, 0.0, False
        for i in range(n):
            a = abs(r[i])
            if a != a:
                norm = np.nan
                continue
            finite = finite or a < np.inf
            if a > largest:
                worst, largest = i, a
            if a > norm:
                norm = a
        failure[k, 0], failure[k, 1], failure[k, 2] = worst if finite else 0, norm, iterations
