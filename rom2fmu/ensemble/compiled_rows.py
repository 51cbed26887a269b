"""The compiled ensemble path: a chunk's rows stepped side by side by ``kernels.rows_steps``.

Each row is the network with its own parameters. One kernel call runs all the steps of a phase
(the steady start, then the cycles) for every row, each step the compiled Newton step of a
single run (``kernels._newton``: the predictor, the stopping rule, its own Jacobian reused and
refactorised by that run's rules but for what counts as a slow step, ``ROWS_SLOW_STEP``), the
rows iterating side by side in blocks held column-wise: at each iteration a block's residuals
come from one pass over the blocks' tapes, and its rows whose factors share one pattern solve
together. The factorisations prefer the pivots of the network's own Jacobian
(``_network_pivots``), so the rows' factors share one pattern and a row's bits do not depend
on the rows beside it; a row differs from its single run by rounding (threshold against
partial pivoting) and by where it refactorises (about 2e-11 of its state), within
svZeroDSolver's 1e-7 rule. A row that diverges is marked with its reason and frozen while the
others go on. Steps as ``Simulator.initialize`` and ``batch.last_cycle`` do (the steady start,
the clock, the initial state after it).

The rows' arrays come from one ``Assembly`` of the network and its tapes (``CompiledNetwork``,
recorded once per chunk): per row its values are set into the blocks and the constant part,
the offsets, the parameter vector and the series tables are read off
``CompiledNetwork.arguments`` and stacked; the tapes and patterns are the network's, checked
equal for every row.

``Unavailable`` (raised before anything runs) sends a chunk to the replicated path
(``batch.py``): ROM2FMU_SOLVER=numpy, numba missing, more unknowns than the compiled path's
dense LU takes, a block whose equations cannot be recorded or whose time values Python fills
(chambers), a row that sets a list entry or makes a linear block nonlinear.
"""
from __future__ import annotations

import logging
import os
import threading
from typing import TYPE_CHECKING

import numpy as np

from ..network.model import Network
from ..solver.assembly import Assembly, Group
from ..solver.block import Context
from ..solver.generalized_alpha import _STALL_RATIO, NewtonDivergence
from ..solver.parameters import Series
from ..solver.simulator import STEADY_FRACTION, STEADY_STEPS, Simulator
from .paths import SCALE_KEY, SCALED_VALUE, ParameterRef
from .summaries import caps, summarise

if TYPE_CHECKING:
    from ..solver.compiled import CompiledNetwork

#: positions in ``CompiledNetwork.arguments`` of what differs per row (offsets, the constant
#: part's CSR values and Jacobian entries, the parameter vector, the series'
#: scalars and samples); the time is position ``_TIME``; the rest is the network's
_PER_ROW = frozenset((0, 3, 6, 7, 11, 20, 21))
_TIME = 18
#: at most this many bytes of the rows' factorisations (LU and its pattern, 16 n^2 a row) at once
FACTOR_BYTES = 256 * 2**20
#: rows the kernel's step iterates at once, as the columns of its arrays (the width of
#: ``_Rows.blocks``): each operation of a tape or a solve is decoded once for them (VMR 0104,
#: 512 rows: 113-120 rows/s in blocks of 32, 139-140 in blocks of 64, 141-150 in blocks of 128)
ROWS_BLOCK = 128
#: a row refactorises at the start of a step when its previous step needed more iterations
#: than this; a single run's rule says 4 (``generalized_alpha._SLOW_STEP``). Here an iteration
#: costs less (a block's rows iterate together) and a factorisation more (a row's alone), so
#: the rows factorise less often: VMR 0104_0001 and the demo network's kernels 6-7 % faster than
#: with 4 (3: 50 % slower on the demo; never: 6 % slower), the rows' states within 2e-11 of 4's
ROWS_SLOW_STEP = 5

log = logging.getLogger("rom2fmu")


class Unavailable(Exception):
    """The compiled path cannot run this chunk; the message says why."""


def unavailable(assembly: Assembly) -> str | None:
    """Why the compiled path cannot run ``assembly``'s rows (None when it can, as far as the
    network tells: the tapes and rows are checked as they are read)."""
    from ..solver import ahead_of_time  # noqa: PLC0415
    from ..solver.compiled import ORDERED_FROM, numba_available  # noqa: PLC0415 - imports numba's helpers

    if os.environ.get("ROM2FMU_SOLVER") == "numpy":
        return "ROM2FMU_SOLVER=numpy"
    if assembly.size > ORDERED_FROM:
        return f"{assembly.size} unknowns, more than the compiled ensemble path's {ORDERED_FROM}"
    if ahead_of_time.load_rows() is None and not numba_available():
        return "numba is not installed"
    timed = sorted({g.block.names[0] for g in assembly.groups if g.block.time_names})
    if timed:
        return f"the time values of {', '.join(timed)} are computed in Python at every step"
    return None


class _RowValues:
    """Sets a row's values into the blocks of one assembly (the network's own values of
    every parameter a row sets are kept, so ``scale`` scales the original waveform)."""

    def __init__(self, assembly: Assembly) -> None:
        self.assembly = assembly
        self.where: dict[str, tuple[Group, int]] = {}
        for g in assembly.groups:
            for i, name in enumerate(g.block.names):
                self.where[name] = (g, i)
        self.own: dict[tuple[str, str], object] = {}

    def apply(self, row: dict[ParameterRef, float]) -> None:
        for ref, value in row.items():
            if ref.index is not None:
                raise Unavailable(f"{ref.path} is a list entry")
            g, i = self.where[ref.block]
            key = SCALED_VALUE[g.block.specs[i].type] if ref.key == SCALE_KEY else ref.key
            own = self.own.get((ref.block, key))
            if own is None:
                try:
                    own = self.own[(ref.block, key)] = g.block.get_parameter(i, key)
                except KeyError:
                    raise Unavailable(f"{ref.path} is not a block parameter the solver sets") from None
            if ref.key != SCALE_KEY:
                new = float(value)
            elif isinstance(own, Series):
                new = Series(own.times, own.values * value, own.periodic)
            else:
                new = own * value
            g.block.set_parameter(i, key, new)
            if g.constant and g.block.nonlinear_mask()[i]:
                raise Unavailable(f"{ref.path} = {value:.6g} makes the linear block {ref.block} nonlinear")
        self.assembly.changed()


def _stack(arguments: list[tuple]) -> list:
    """The rows' ``CompiledNetwork.arguments`` as the kernel takes them: per-row values stacked
    (row first), the network's once (``Unavailable`` if a row's differ)."""
    out = []
    for j, first in enumerate(arguments[0]):
        if j in _PER_ROW:
            try:
                out.append(np.stack([a[j] for a in arguments]))
            except ValueError:
                raise Unavailable("the rows' arrays differ in shape") from None
        else:
            if j != _TIME and any(a[j] is not first and not np.array_equal(a[j], first) for a in arguments[1:]):
                raise Unavailable("the rows' tapes or patterns differ")
            out.append(first)
    return out


class _Rows:
    """The rows' state and per-row Newton data (``kernels.rows_steps``'s stacked arrays)."""

    def __init__(self, sim: Simulator, count: int, block: int) -> None:
        n = sim.assembly.size
        self.y, self.ydot = np.tile(sim.y, (count, 1)), np.tile(sim.ydot, (count, 1))
        self.active = np.ones(count, dtype=np.bool_)
        self.stale = np.ones(count, dtype=np.bool_)
        self.last_iterations = np.zeros(count, dtype=np.int64)
        width = max(1, min(count, block))  # rows a block of the kernel iterates; row k's factors: column k % width
        self.blocks = np.zeros((-(-count // width), n * (n + 1), width))
        self.piv = np.zeros((count, n), dtype=np.int64)
        self.pat_ptr, self.pat_idx = np.zeros((count, n + 1), dtype=np.int64), np.zeros((count, n * n), dtype=np.int64)
        self.shared = np.zeros(count, dtype=np.bool_)  # whether a row's factors have the reference pattern
        self.ref_piv, self.ref_ptr = np.zeros(n, dtype=np.int64), np.full(n + 1, -1, dtype=np.int64)
        self.ref_idx = np.zeros(n * n, dtype=np.int64)
        self.failure = np.zeros((count, 3))
        self.failed_at = np.full(count, np.nan)  # the failing step's time [s]

    def invalidate(self) -> None:
        """Every row refactorises at its next step (the integrator's invalidate after the
        steady start), and the first to do so gives the new reference pattern."""
        self.stale[:] = True
        self.ref_ptr[-1] = -1


def _rows_kernel(jit: bool = False) -> tuple[object, bool]:
    """(``kernels.rows_steps``, whether it is the one built ahead of time): that one where it is
    built (no numba import, no kernel load: about 1.3 s of a process's first chunk) and this is
    the process's main thread, else (or with ``jit``) numba's JIT. The built one holds the GIL
    while it runs, which a Dask worker's task thread must not: its event loop (heartbeats, the
    scheduler's messages) runs beside it."""
    from ..solver import ahead_of_time  # noqa: PLC0415
    from ..solver.compiled import numba_available  # noqa: PLC0415

    built = None if jit else ahead_of_time.load_rows()
    if built is not None and (threading.current_thread() is threading.main_thread() or not numba_available()):
        return built.rows_steps, True
    from ..solver import kernels  # noqa: PLC0415 - imports numba

    return kernels.rows_steps, False


def _network_pivots(sim: Simulator, compiled: "CompiledNetwork", steady: bool) -> np.ndarray:
    """The pivots of the network's own Jacobian (its values, its initial state, the step size
    of mode ``steady``): those every row's factorisations prefer (``kernels._lu_factor``), so
    that the rows' factors share one pattern and a row's bits are the same in any chunk."""
    ga = sim.integrator
    dt = sim.period * STEADY_FRACTION if steady else sim.dt
    compiled.factorise(sim.y, sim.ydot, Context(0.0, steady, sim.period), ga.alpha_m, ga.alpha_f * ga.gamma * dt)
    return compiled.piv.copy()


class _Stepper:
    """Generalized-alpha steps of all rows (the integrator's coefficients, the network's
    flags, its preferred pivots in each mode: made before any row's values are set)."""

    def __init__(self, sim: Simulator, compiled: "CompiledNetwork") -> None:
        ga, asm = sim.integrator, sim.assembly
        (self.kernel, self.built), self.rows_block = _rows_kernel(), ROWS_BLOCK
        self.prefer = {steady: _network_pivots(sim, compiled, steady) for steady in (True, False)}
        self.coefficients = (ga.alpha_m, ga.alpha_f, ga.gamma)
        self.settings = (ga.atol, ga.max_iter, asm.exact_newton)
        self.general = bool(asm.general)

    def run(self, rows: _Rows, arguments: list, starts: np.ndarray, dt: float, steady: bool,
            keep: tuple[int, np.ndarray, np.ndarray] | None = None) -> None:
        """Advance every active row by steps of ``dt`` [s] from the times ``starts`` (in steady
        mode or not); rows that fail get ``failed_at`` = the start of the failing step. With
        ``keep`` = (m0, columns, out): out[m - m0, k] = unknowns ``columns`` of row k after
        step m >= m0."""
        am, af, gamma = self.coefficients
        atol, max_iter, exact = self.settings
        m0, columns, out = keep if keep is not None else (starts.size, np.zeros(0, dtype=np.int64), np.zeros((0, 0, 0)))
        failed_step = np.full(rows.y.shape[0], -1, dtype=np.int64)
        args = (rows.active, rows.y, rows.ydot, *arguments[:_TIME], starts + af * dt, *arguments[_TIME + 1:], am, af,
                gamma, dt, atol, max_iter, exact, rows.stale, rows.last_iterations, _STALL_RATIO, ROWS_SLOW_STEP, self.general,
                rows.blocks, rows.piv, rows.pat_ptr, rows.pat_idx, self.prefer[steady], rows.shared, rows.ref_piv,
                rows.ref_ptr, rows.ref_idx, rows.failure, failed_step, m0, columns, out)
        try:
            self.kernel(*args)
        except Exception as err:  # fails before its first step: a JIT that does not compile, a built one of other types
            if not self.built:
                log.warning("the compiled ensemble step failed (%s: %s); running the rows as copies", type(err).__name__,
                            err)
                raise Unavailable("the compiled ensemble step does not compile") from None
            log.info("the ensemble's kernel built ahead of time does not take these arguments (%s: %s); numba's JIT "
                     "runs it", type(err).__name__, err)
            self.kernel, self.built = _rows_kernel(jit=True)
            self.run(rows, arguments, starts, dt, steady, keep)
            return
        now = failed_step >= 0
        rows.failed_at[now] = starts[failed_step[now]]


def solve_rows(network: Network, rows: list[dict[ParameterRef, float]], waveforms: bool):
    """Run ``rows`` of ``network`` (cycles fixed by ``batch.fixed_cycles``) on the compiled path:
    (summaries (rows, columns), errors (None where a row ran), waveforms (rows, time points,
    2 * caps) or None), as ``batch._solve`` gives them; ``Unavailable`` when it cannot. Rows
    run in passes of at most ``FACTOR_BYTES`` of factorisations."""
    sim = Simulator(network, backend="numpy")  # its assembly, clock, initial state and coefficients
    asm = sim.assembly
    reason = unavailable(asm)
    if reason is not None:
        raise Unavailable(reason)
    from ..solver.compiled import CompiledNetwork  # noqa: PLC0415 - imports numba

    try:
        compiled = CompiledNetwork(asm)
    except Exception as err:  # numba imports but its kernels do not load
        raise Unavailable(f"numba's kernels do not load ({type(err).__name__}: {err})") from None
    stepper, values = _Stepper(sim, compiled), _RowValues(asm)
    per_pass = max(1, FACTOR_BYTES // (16 * asm.size ** 2))
    parts = [_solve_pass(sim, compiled, values, stepper, rows[b:b + per_pass], waveforms)
             for b in range(0, len(rows), per_pass)]
    return (np.concatenate([p[0] for p in parts]), [e for p in parts for e in p[1]],
            np.concatenate([p[2] for p in parts]) if waveforms else None)


def _solve_pass(sim: Simulator, compiled: "CompiledNetwork", values: _RowValues, stepper: _Stepper,
                rows: list[dict[ParameterRef, float]], waveforms: bool):
    """``solve_rows`` for rows held at once."""
    from ..solver.trace import UntraceableError  # noqa: PLC0415

    asm, network = sim.assembly, sim.network
    steady = network.simulation_parameters.steady_initial
    with_initial = any(g.block.initial_params for g in asm.groups)
    modes = ([True] if steady else []) + ([] if with_initial else [False])
    per_mode: dict[bool, list[tuple]] = {mode: [] for mode in modes}
    try:
        for row in rows:
            values.apply(row)
            for mode in modes:
                per_mode[mode].append(compiled.arguments(Context(0.0, mode, sim.period)))
    except UntraceableError as err:
        raise Unavailable(f"a block's equations cannot be compiled ({err})") from None
    state = _Rows(sim, len(rows), stepper.rows_block)
    with np.errstate(all="ignore"):
        if steady:
            arguments = _stack(per_mode[True])
            dt = sim.period * STEADY_FRACTION
            stepper.run(state, arguments, np.array([dt * i for i in range(STEADY_STEPS)]), dt, True)
            state.invalidate()
        if with_initial:  # each row's initial state after its steady start (as Simulator.initialize)
            per_mode[False] = []
            for k, row in enumerate(rows):
                values.apply(row)
                asm.initial_state(state.y[k], state.ydot[k], steady)
                per_mode[False].append(compiled.arguments(Context(0.0, False, sim.period)))
        arguments = _stack(per_mode[False])
        cols = np.array([[sim.index(c.pressure), sim.index(c.flow)] for c in caps(network)], dtype=np.int64)
        kept = _last_cycle(sim, state, stepper, arguments, cols)
        pressure, flow = kept[..., 0], kept[..., 1]  # (time points, rows, caps)
        summaries = summarise(pressure, flow)
    errors: list[str | None] = [None] * len(rows)
    for k in range(len(rows)):
        if not state.active[k]:
            worst, norm, iterations = state.failure[k]
            errors[k] = str(NewtonDivergence(float(state.failed_at[k]), asm.block_of_row(int(worst)), float(norm),
                                             int(iterations)))
        elif not np.isfinite(kept[:, k]).all():
            errors[k] = "non-finite pressure or flow"
    failed = np.array([e is not None for e in errors])
    summaries[failed] = np.nan
    wave = None
    if waveforms:
        wave = np.concatenate([pressure, flow], axis=2).transpose(1, 0, 2).copy()
        wave[failed] = np.nan
    return summaries, errors, wave


def _last_cycle(sim: Simulator, state: _Rows, stepper: _Stepper, arguments: list, cols: np.ndarray) -> np.ndarray:
    """The unknowns ``cols`` (caps, 2) of every row at the time points of the last cycle:
    (points, rows, caps, 2); steps as ``batch.last_cycle`` (its clock: step i starts at
    (i - 1) dt)."""
    sp = sim.network.simulation_parameters
    pts = sp.number_of_time_pts_per_cardiac_cycle
    num_steps = (pts - 1) * sp.number_of_cardiac_cycles + 1
    start_last = num_steps - pts
    count = state.y.shape[0]
    kept = np.empty((pts, count, cols.size))
    if start_last == 0:
        kept[0] = state.y[:, cols.ravel()]
    first = 1 if start_last == 0 else 0  # the first kept point that a step gives
    stepper.run(state, arguments, np.array([sim.dt * (i - 1) for i in range(1, num_steps)]), sim.dt, False,
                (max(start_last - 1, 0), cols.ravel().astype(np.int64), kept[first:]))
    return kept.reshape((pts, count) + cols.shape)
