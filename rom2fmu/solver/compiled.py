"""The compiled Newton step: a network's tapes packed for ``kernels.newton_step``.

Which path runs: ``backend_for(assembly, requested, steps)`` picks ``"numba"`` for networks with
nonlinear or time-dependent blocks when the Newton step is built ahead of time
(``ahead_of_time.py``: then it runs without numba) or numba imports and the run is not short
(``short_run``), the network has at most
``COMPILED_MAX_SIZE`` unknowns (the compiled step factorises in a dense workspace, over
``ORDERED_FROM`` in a fill-reducing order, ``fill_reducing_order``) and
every block's equations can be recorded (``trace.py``); else ``"numpy"``, the pure
numpy/scipy path of ``assembly.py`` (``compiled_unavailable`` says why).
``ROM2FMU_SOLVER=numpy`` (or ``backend="numpy"``) forces the numpy path. An FMU's copy of
the solver carries this module too, and the step built ahead of time where the exporting
install had it; where that does not load, it runs numba's JIT when the host's Python has
numba, its kernels cached per user, not beside the unpacked copy (``kernel_cache.py``).
"""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import ahead_of_time
from .assembly import Assembly
from .block import Context, Ramp
from .kernel_cache import is_warm, use_stable_cache
from .newton_status import DIVERGED
from .parameters import Series
from .trace import UntraceableError, param_vector, trace_group

#: the compiled step factorises in a dense workspace (six n x n arrays, 108 MB at this size,
#: made once per network: ``CompiledNetwork.buffers``): up to this many unknowns
COMPILED_MAX_SIZE = 1500
#: networks with more unknowns are factorised in a fill-reducing order (``fill_reducing_order``);
#: at most this many in an ensemble (``ensemble/compiled_rows.py`` solves in the natural order)
ORDERED_FROM = 400
#: the compiled path's start-up in a fresh process [s] (importing numba, loading the cached
#: kernels), as measured on the development machine: runs estimated to take less on numpy
#: (``numpy_step_cost``) stay there
COMPILED_START = 0.8
#: the compiled path's first start in an FMU on a machine [s]: numba compiles the kernels
#: (then caches them, ``kernel_cache.py``)
COMPILED_FIRST_START = 20.0
#: a numpy Newton iteration's cost [s] on a network with nonlinear or time-dependent blocks:
#: fixed, per group evaluated at every step (``Assembly.general`` and the constant groups whose
#: additive terms vary: each is one Python-level residual call), per unknown (the linear part
#: and the solve), and extra when the network refactorises at every iteration (exact Newton:
#: valves that switch); fitted to the numpy step on 12 networks (demo-sized to 1,148 unknowns,
#: VMR, heart, closed loops, svZeroDSolver's chamber and valve cases; ``benchmarks/bench_fmu_newton.py
#: --calibrate``), within a factor 1.5 on most, up to 3 high on the smallest (where numpy's
#: whole run is short anyway)
NUMPY_STEP_COST = {"fixed": 20e-6, "group": 25e-6, "unknown": 0.08e-6, "exact": 400e-6}
#: Newton iterations in a typical step of such a network (measured 3.3-4.2; fewer only on
#: one-vessel cases)
NUMPY_ITERATIONS = 3.5
BACKENDS = ("numba", "numpy")


def numba_available() -> bool:
    """Whether numba imports (the FMU's Python may lack it)."""
    try:
        import numba  # noqa: F401, PLC0415 - optional in an FMU
    except ImportError:
        return False
    return True


def compiled_unavailable(assembly: Assembly) -> str | None:
    """Why the compiled path cannot run ``assembly`` (None when it can)."""
    if assembly.size > COMPILED_MAX_SIZE:
        return f"the network has {assembly.size} unknowns, more than the compiled path's {COMPILED_MAX_SIZE}"
    if ahead_of_time.load() is None and not numba_available():
        return "numba is not installed"
    try:
        compiled = CompiledNetwork(assembly)
        for steady in (True, False):
            compiled.pack(Context(0.0, steady, assembly.period))
    except UntraceableError as exc:
        return f"a block's equations cannot be compiled ({exc})"
    except Exception as exc:  # numba imports but its kernels do not load (a broken install)
        return f"numba's kernels do not load ({type(exc).__name__}: {exc})"
    return None


def numpy_step_cost(assembly: Assembly) -> float:
    """The estimated cost [s] of one numpy time step of ``assembly`` (see ``NUMPY_STEP_COST``)."""
    groups = sum(1 for g in assembly.groups if not g.constant or g.block.has_time_varying())
    c = NUMPY_STEP_COST
    per_iteration = (c["fixed"] + c["group"] * groups + c["unknown"] * assembly.size
                     + (c["exact"] if assembly.exact_newton else 0.0))
    return NUMPY_ITERATIONS * per_iteration


def short_run(assembly: Assembly, steps: int | None) -> str | None:
    """Why a run of ``steps`` time steps ends sooner on the numpy path, which starts at once,
    than on the compiled one, which first imports numba and loads its cached kernels, or, in
    an FMU whose kernels are not cached yet, compiles them (None when it does not, when the
    kernels are built ahead of time, or when the run's length is not known)."""
    if steps is None or ahead_of_time.load() is not None:  # built ahead of time: loads in a millisecond
        return None
    per_step = numpy_step_cost(assembly)
    estimate = steps * per_step
    warm = is_warm(__package__)
    start = COMPILED_START if warm else COMPILED_FIRST_START
    if estimate >= start:
        return None
    return (f"a short run ({steps} steps: about {estimate:.2g} s on numpy at about {per_step * 1e6:.0f} us a step, "
            f"less than the compiled path's start-up of about {start:g} s{'' if warm else ', compiling its kernels'})")


def backend_for(assembly: Assembly, requested: str | None = None, steps: int | None = None) -> str:
    """The backend that runs ``assembly``: ``requested`` (or ``$ROM2FMU_SOLVER``) when given
    (InputError if "numba" cannot run); else ``"numba"`` for networks with equations evaluated
    at every Newton iterate (stenoses, valves, chambers) when it can run and the run of
    ``steps`` time steps (if known) is not ``short_run``, and ``"numpy"`` for the rest: a
    network of linear blocks factorises once, and its step is one solve on either path, not
    worth numba's import time."""
    requested = requested or os.environ.get("ROM2FMU_SOLVER") or None
    if requested not in (None, *BACKENDS):
        raise InputError(f"backend={requested!r} (or ROM2FMU_SOLVER): unknown solver backend; use one of "
                         f"{', '.join(BACKENDS)}", option="backend")
    if requested == "numpy" or (requested is None and (not assembly.general or short_run(assembly, steps))):
        return "numpy"
    reason = compiled_unavailable(assembly)
    if reason is not None and requested == "numba":
        raise InputError(f"backend='numba': the compiled solver cannot run this network: {reason}; use numpy",
                         option="backend")
    return "numpy" if reason is not None else "numba"


def fill_reducing_order(assembly: Assembly) -> np.ndarray:
    """Where the compiled step puts each equation and unknown k of a network of more than
    ``ORDERED_FROM`` unknowns in the matrix it factorises (``kernels._structure``): reverse
    Cuthill-McKee (scipy's, imported only here) on the symmetrised pattern the Jacobian can
    have (the constant part's, and every equation of a non-constant instance against every
    unknown it reads). Empty for smaller networks: the natural order, whose factors these
    networks' numbering keeps sparse (VMR 0104_0001: 552 nonzeros for 77 unknowns)."""
    n = assembly.size
    if n <= ORDERED_FROM:
        return np.zeros(0, dtype=np.int64)
    from scipy.sparse import coo_matrix  # noqa: PLC0415 - a network this large runs for seconds
    from scipy.sparse.csgraph import reverse_cuthill_mckee  # noqa: PLC0415

    lin_rows, lin_cols = assembly._linear_part(False).triplets[:2]
    rows, cols = [np.asarray(lin_rows, dtype=np.int64)], [np.asarray(lin_cols, dtype=np.int64)]
    for g in assembly.general:
        pairs = np.broadcast_arrays(g.rows[:, None, :], g.cols[None, :, :])
        rows.append(pairs[0].ravel())
        cols.append(pairs[1].ravel())
    r, c = np.concatenate(rows), np.concatenate(cols)
    pattern = coo_matrix((np.ones(2 * r.size), (np.concatenate([r, c]), np.concatenate([c, r]))), shape=(n, n))
    sequence = reverse_cuthill_mckee(pattern.tocsr(), symmetric_mode=True)
    order = np.empty(n, dtype=np.int64)
    order[sequence] = np.arange(n)
    return order


def _jit_kernels():
    """``kernels.py`` through numba's JIT (imports numba; an FMU's copy caches per user)."""
    use_stable_cache(__package__)
    from . import kernels  # noqa: PLC0415 - numba is imported only when this path runs
    return kernels


def _csr_pattern(size: int, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, int, np.ndarray, np.ndarray]:
    """The CSR pattern of ``CompiledNetwork._csr``: each entry's place among the nonzeros,
    their count, indptr and indices."""
    width = 2 * size
    keys = np.concatenate([rows * width + cols, rows * width + cols + size]).astype(np.int64)
    at, where = np.unique(keys, return_inverse=True)
    indptr = np.searchsorted(at, np.arange(size + 1, dtype=np.int64) * width).astype(np.int64)
    return where, at.size, indptr, at % width


def _csr_values(where: np.ndarray, count: int, dE: np.ndarray, dF: np.ndarray) -> np.ndarray:
    """The CSR values of ``CompiledNetwork._csr``: the entries summed into their places, in order."""
    return np.ascontiguousarray(np.bincount(where, weights=np.concatenate([dE, dF]), minlength=count), dtype=float)


def _time_rows(block, times: np.ndarray, steady: bool) -> dict[str, np.ndarray]:
    """A block's ``varying_values`` at each of ``times`` [s]: name -> rows (times, instances).
    Without series (or in steady mode, which takes their means) its time values come from one
    call of ``time_values`` at the column of times, each as at a single time; else time by time."""
    m, n = times.size, block.n
    if steady or not block.has_time_varying():
        values = block.time_values(block.params(float(times[0]), steady), times[:, None])
        return {name: np.broadcast_to(np.asarray(v, dtype=float), (m, n)) for name, v in values.items()}
    rows = [block.varying_values(t, steady) for t in times.tolist()]
    return {name: np.array([np.broadcast_to(np.asarray(r[name], dtype=float), (n,)) for r in rows]) for name in rows[0]}


@dataclass
class _Values:
    """The parameter vector as last packed (``CompiledNetwork._param_vector``), kept until the
    parameters, the mode or the packed tapes change."""
    version: tuple                 # (the packed groups' revisions, steady, steady and ramp version)
    packed: "_Packed"
    vector: np.ndarray             # every packed group's values; the time-valued slots refilled per call
    slots: list                    # (block, name -> [(start, end, column)]) of the blocks with time values
    series: tuple                  # the kernel's series tables (``_SeriesTables.arrays``)
    ramps: list                    # (row of the tables' scalars, (block, instance, parameter)) per input ramp
    ramp_version: int              # ``Assembly.ramp_version`` the ramps' rows were written at
    assembly_version: int          # ``Assembly.version`` the version was last checked at


class _SeriesTables:
    """Per-instance series and input ramps as the kernel's tables: ``index`` rows (slot of
    the parameter vector, periodic, start in ``data``, samples; 0 samples: a ramp), ``scalars``
    rows (period, or the ramp's value, slope, t0), ``data`` each series' times then values."""

    def __init__(self) -> None:
        self.index: list[tuple[int, int, int, int]] = []
        self.scalars: list[tuple[float, float, float]] = []
        self.data: list[np.ndarray] = []
        self.size = 0
        #: (row of ``scalars``, where the ramp is: (block, instance, parameter name)) per ramp
        self.ramps: list[tuple[int, tuple]] = []

    def add(self, slot: int, value: "Series | Ramp | float", source: tuple | None = None) -> None:
        if isinstance(value, Series):
            times, values = np.asarray(value.times, dtype=float), np.asarray(value.values, dtype=float)
            self.index.append((slot, int(value.periodic), self.size, times.size))
            self.scalars.append((value.period, 0.0, 0.0))
            self.data += [times, values]
            self.size += 2 * times.size
        elif isinstance(value, Ramp):
            self.ramps.append((len(self.index), source))
            self.index.append((slot, 0, 0, 0))
            self.scalars.append((value.value, value.slope, value.t0))

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (np.array(self.index, dtype=np.int64).reshape(-1, 4), np.array(self.scalars, dtype=float).reshape(-1, 3),
                np.concatenate(self.data) if self.data else np.zeros(0))


@dataclass
class _Packed:
    """The arrays ``kernels.newton_step`` reads (see its module docstring) for ``groups``;
    ``params`` is filled at each call."""

    groups: list
    meta: np.ndarray
    tapes: np.ndarray
    consts: np.ndarray
    cols: np.ndarray
    eq_rows: np.ndarray
    outs: np.ndarray
    zeros: np.ndarray
    max_regs: int
    max_local: int
    layouts: list
    params: np.ndarray | None = None
    series: tuple = ()


class CompiledNetwork:
    """The tapes of an assembly's non-constant groups (and of the constant groups whose
    additive terms vary in time), and their values at each call."""

    def __init__(self, assembly: Assembly) -> None:
        #: the entry points of the Newton step: built ahead of time when they are (no numba
        #: import), else numba's JIT of ``kernels.py``
        built = ahead_of_time.load()
        self.kernels = built or _jit_kernels()
        self.ahead_of_time = built is not None
        self.assembly = assembly
        self._packed: dict[tuple, _Packed] = {}
        #: per mode (steady or not): an ensemble's rows ask for both in turn
        self._values: dict[bool, _Values] = {}
        self._linear: dict[bool, tuple[int, tuple]] = {}
        #: the constant part's CSR pattern per mode (``_csr``): (rows, cols, places, count, indptr, indices)
        self._csr_pattern: dict[bool, tuple] = {}
        self._arguments: tuple | None = None   # ((version, steady), leading and trailing arguments, packed)
        self._workspace: tuple | None = None   # the kernels' workspace for ``_arguments`` (``buffers``)
        #: whether a single step takes the kept workspace (``kernels.newton_step_kept``): on large
        #: networks only (``kernels.newton_step`` says why)
        self.keeps_workspace = assembly.size > ORDERED_FROM
        n = assembly.size
        self.lu = np.zeros(n * (n + 1))  # the packed factors (kernels._lu_factor)
        self.piv = np.zeros(n, dtype=np.int64)
        #: a single step's last residual and factorisation point (``step``; read before the next)
        self._step_out = (np.empty(n), np.empty(n), np.empty(n))

    @functools.cached_property
    def pattern(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The nonzeros of the LU (``kernels._lu_factor``) and the order it factorises in, made
        at the first kernel call: ``compiled_unavailable``'s network never gets there."""
        n = self.assembly.size
        return np.zeros(n + 1, dtype=np.int64), np.zeros(n * n, dtype=np.int64), fill_reducing_order(self.assembly)

    def pack(self, ctx: Context) -> tuple[np.ndarray, _Packed]:
        """The static offsets and the packed tapes (recorded once per mode and set of groups)
        with the values at ``ctx``."""
        static, varying = self.assembly.offset_parts(ctx)
        key = (ctx.steady, tuple(id(g) for g in varying))
        packed = self._packed.get(key)
        if packed is None:
            groups = self.assembly.general + varying
            traces = [trace_group(g.block, g.local, g.block.params(ctx.t, ctx.steady), ctx) for g in groups]
            packed = self._packed[key] = self._build(groups, traces, len(self.assembly.general))
        packed.params, packed.series = self._param_vector(packed, ctx)
        return static, packed

    def _param_vector(self, packed: _Packed, ctx: Context) -> tuple[np.ndarray, tuple]:
        """The values at ``ctx`` and the series the kernel evaluates into them.

        After a change all values are taken from the blocks; then, at each call, the blocks
        with time values (activations) give theirs from Python, and the other blocks'
        series and input ramps are left to the kernel (``kernels.fill_series``)."""
        asm = self.assembly
        # the values are the packed groups' blocks' own: kept while none of those changes (an
        # ensemble's rows mostly change outlets, whose values the kernel does not read here);
        # steady mode takes the ramps' values into the vector: any change rebuilds it
        kept = self._values.get(ctx.steady)
        valid = kept is not None and kept.packed is packed and kept.assembly_version == asm.version \
            and kept.version[2] == (ctx.steady and asm.ramp_version)  # nothing changed since (a run's steps)
        if not valid:
            version = (tuple(g.block.revision for g in packed.groups), ctx.steady, ctx.steady and asm.ramp_version)
            valid = kept is not None and kept.packed is packed and kept.version == version
            if valid:
                kept.assembly_version = asm.version
        if not valid:
            whole, slots, series, at = [], [], _SeriesTables(), 0
            for g, layout in zip(packed.groups, packed.layouts):
                block, n = g.block, g.block.n
                whole.append(param_vector(block.params(ctx.t, ctx.steady), layout, n))
                if block.time_names:
                    where: dict[str, list] = {}
                    for slot, (name, column) in enumerate(layout):
                        where.setdefault(name, []).append((at + slot * n, at + (slot + 1) * n, column))
                    slots.append((block, where))
                elif not ctx.steady and block.has_time_varying():
                    for slot, (name, column) in enumerate(layout):
                        if column < 0 and block.has_time_varying([name]):
                            for i in range(n):
                                series.add(at + slot * n + i, block.get_parameter(i, name), (block, i, name))
                at += len(layout) * n
            vector = np.concatenate(whole) if whole else np.zeros(0)
            kept = self._values[ctx.steady] = _Values(version, packed, vector, slots, series.arrays(), series.ramps,
                                                      asm.ramp_version, asm.version)
            return vector, kept.series
        if kept.ramp_version != asm.ramp_version:  # inputs set again: rewrite the ramps' rows only
            scalars = kept.series[1]
            for row, (block, i, name) in kept.ramps:
                ramp = block.get_parameter(i, name)
                scalars[row] = ramp.value, ramp.slope, ramp.t0
            kept.ramp_version = asm.ramp_version
        vector, slots = kept.vector, kept.slots
        if slots:  # written in place, as the kernel writes the series: every call rewrites them all
            for block, where in slots:
                for name, value in block.varying_values(ctx.t, ctx.steady).items():
                    for start, end, column in where[name]:
                        vector[start:end] = value if column < 0 else value[:, column]
        return vector, kept.series

    @staticmethod
    def _build(groups: list, traces: list, n_general: int) -> _Packed:
        meta = np.zeros((len(groups), 13), dtype=np.int64)
        tapes, consts, cols, eq_rows, outs, zeros = [np.zeros((0, 4), dtype=np.int64)], [], [], [], [], []
        tape_at = const_at = cols_at = rows_at = outs_at = zero_at = param_at = 0
        for k, (g, (rows, c, equations, switch_regs, layout)) in enumerate(zip(groups, traces)):
            pairs = [(g.local[name], switch_regs[sw]) for name, sw in g.block.zero_when_off.items()]
            meta[k] = (g.block.n, len(g.local), len(equations), tape_at, rows.shape[0], const_at, cols_at, rows_at,
                       outs_at, zero_at, len(pairs), param_at, k >= n_general)
            tapes.append(rows)
            consts.append(c.ravel())
            cols.append(g.cols.ravel())
            eq_rows.append(g.rows.ravel())
            outs.append(np.array(equations, dtype=np.int64))
            zeros.append(np.array(pairs, dtype=np.int64).ravel())
            tape_at, const_at, cols_at = tape_at + rows.shape[0], const_at + c.size, cols_at + g.cols.size
            rows_at, outs_at, zero_at = rows_at + g.rows.size, outs_at + len(equations), zero_at + 2 * len(pairs)
            param_at += len(layout) * g.block.n
        def cat(xs: list) -> np.ndarray:
            return np.concatenate(xs).astype(np.int64) if xs else np.zeros(0, dtype=np.int64)

        return _Packed(groups, meta, np.concatenate(tapes).astype(np.int64),
                       np.concatenate(consts) if consts else np.zeros(0), cat(cols), cat(eq_rows), cat(outs),
                       cat(zeros), max([t[0].shape[0] for t in traces], default=1),
                       max([len(g.local) for g in groups], default=1), [t[4] for t in traces])

    def linear(self, steady: bool) -> tuple:
        """The constant part: [E | F] as CSR (``_csr``) and its Jacobian triplets."""
        asm = self.assembly
        cached = self._linear.get(steady)
        if cached is None or cached[0] != asm.version:
            part = asm._linear_part(steady)
            rows, cols, dE, dF = part.triplets
            indptr, indices, data = self._csr(steady, rows, cols, dE, dF)
            cached = (asm.version, (indptr, indices, data, rows.astype(np.int64, copy=False),
                                    cols.astype(np.int64, copy=False), dE.astype(float, copy=False),
                                    dF.astype(float, copy=False)))
            self._linear[steady] = cached
        return cached[1]

    def _csr(self, steady: bool, rows: np.ndarray, cols: np.ndarray, dE: np.ndarray, dF: np.ndarray) -> tuple:
        """[E | F] (size, 2 size) as CSR arrays (indptr, indices, data) from the blocks' entries
        (E at rows, cols; F at rows, cols + size; duplicates summed in order, as the numpy path's
        [E | F] has them), over every entry whatever its value, so an ensemble's rows share the
        pattern. The numpy path multiplies its dense [E | F] with BLAS for small networks; the
        kernel runs over these entries instead, because numba's BLAS binding imports scipy.linalg
        when the kernels load (0.3 s, most of what a small network's run costs in a fresh process).
        The two products round differently; the paths agree to 1e-12.

        The pattern (the sort of the entries, ``_csr_pattern``) is kept while the entries' places
        stay (an ensemble's rows change values only): the same arrays, the same bits."""
        kept = self._csr_pattern.get(steady)
        if kept is None or not (np.array_equal(kept[0], rows) and np.array_equal(kept[1], cols)):
            kept = self._csr_pattern[steady] = (rows, cols, *_csr_pattern(self.assembly.size, rows, cols))
        _, _, where, count, indptr, indices = kept
        return indptr, indices, _csr_values(where, count, dE, dF)

    def arguments(self, ctx: Context) -> tuple:
        """The network's arguments of ``newton_step``/``factorise``: offsets, constant part,
        tapes, values; all but the values are kept until the parameters or the mode change."""
        lead, params, trail, series = self._parts(ctx)
        return (*lead, params, *trail, ctx.t, *series)

    def _parts(self, ctx: Context) -> tuple:
        """``arguments`` before the values, the values at ``ctx``, those between the values and
        the time, and the series."""
        key = (self.assembly.version, ctx.steady)
        cached = self._arguments
        if cached is None or cached[0] != key:
            static, p = self.pack(ctx)
            cached = self._arguments = (key, (static, *self.linear(ctx.steady), p.meta, p.tapes, p.consts),
                                        (p.cols, p.eq_rows, p.outs, p.zeros, p.max_regs, p.max_local), p)
            self._workspace = None
            params, series = p.params, p.series
        else:
            params, series = self._param_vector(cached[3], ctx)
        return cached[1], params, cached[2], series

    def buffers(self) -> tuple:
        """The kernels' factorisation workspace and Newton buffers (``kernels.workspace``) for
        the arguments last made (``_parts``; remade with them): kept from call to call, so
        that neither a run of steps nor a large network's single step (``newton_step_kept``)
        assembles them again."""
        if self._workspace is None:
            _, lead, trail, _ = self._arguments
            _, _, _, _, lin_rows, lin_cols, _, _, meta, tapes, _ = lead
            cols, eq_rows, outs, _, max_regs, max_local = trail
            self._workspace = self.kernels.workspace(self.assembly.size, lin_rows, lin_cols, meta, tapes, cols, eq_rows,
                                                     outs, max_regs, max_local, self.pattern[2])
        return self._workspace

    def step(self, y_n: np.ndarray, ydot_n: np.ndarray, ctx: Context, dt: float, coefficients: tuple,
             exact: bool, stale: bool, last_iterations: int, refactor_rule: tuple[float, int]):
        """One Newton solve of a step in ``kernels.newton_step`` (``newton_step_kept``): (status, iterations,
        factorisations, y, ydot, last residual, factorisation point (y_af, ydot_am)); the last
        two are this network's buffers, overwritten by the next step."""
        am, af, gamma, atol, max_iter = coefficients
        y, ydot = np.empty(y_n.size), np.empty(y_n.size)
        r, fy, fyd = self._step_out
        arguments = (y_n, ydot_n, *self.arguments(ctx), am, af, gamma, dt, atol, max_iter, exact, stale,
                     last_iterations, refactor_rule[0], refactor_rule[1], bool(self.assembly.general), self.lu, self.piv,
                     *self.pattern, y, ydot, r, fy, fyd)
        if self.keeps_workspace:
            status, iterations, factorisations = self.kernels.newton_step_kept(*arguments, *self.buffers())
        else:
            status, iterations, factorisations = self.kernels.newton_step(*arguments)
        return status == DIVERGED, iterations, factorisations, y, ydot, r, (fy, fyd)

    def time_table(self, t_evals: np.ndarray, steady: bool) -> tuple[np.ndarray, np.ndarray]:
        """The parameter slots the blocks with time values (activations) fill from Python, and
        their values at each time of ``t_evals`` [s] (one row each), as ``_param_vector``
        writes them at a single time (after ``arguments``, which packs the slots)."""
        index, columns = [], []
        for block, where in self._values[steady].slots:
            for name, rows in _time_rows(block, t_evals, steady).items():
                for start, end, column in where[name]:
                    index.append(np.arange(start, end))
                    columns.append(rows if column < 0 else rows[..., column])
        if not index:
            return np.zeros(0, dtype=np.int64), np.zeros((t_evals.size, 0))
        return np.concatenate(index).astype(np.int64), np.ascontiguousarray(np.concatenate(columns, axis=1))

    def steps(self, y_0: np.ndarray, ydot_0: np.ndarray, t_evals: np.ndarray, ctx: Context, dt: float,
              coefficients: tuple, exact: bool, stale: bool, last_iterations: int, refactor_rule: tuple[float, int]):
        """Time steps of ``dt`` evaluated at ``t_evals`` [s] (``ctx``: the first one's context) in
        one call of ``kernels.newton_steps``: (steps done, diverged, iterations of the last
        step, the last step that factorised or -1, states after each step (ys, ydots), last
        residual, last factorisation point (y_af, ydot_am))."""
        am, af, gamma, atol, max_iter = coefficients
        n, m = y_0.size, t_evals.size
        lead, params, trail, series = self._parts(ctx)
        time_slots, time_table = self.time_table(t_evals, ctx.steady)
        ys, ydots, r, fy, fyd = np.empty((m, n)), np.empty((m, n)), np.empty(n), np.empty(n), np.empty(n)
        done, status, iterations, last_factor = self.kernels.newton_steps(
            y_0, ydot_0, *lead, params, *trail, t_evals, *series, time_slots, time_table, am, af, gamma, dt, atol,
            max_iter, exact, stale, last_iterations, refactor_rule[0], refactor_rule[1], bool(self.assembly.general),
            self.lu, self.piv, *self.pattern, ys, ydots, r, fy, fyd, *self.buffers())
        return done, status == DIVERGED, iterations, last_factor, ys, ydots, r, (fy, fyd)

    def factorise(self, y_af: np.ndarray, ydot_am: np.ndarray, ctx: Context, c_rate: float, c_value: float) -> None:
        """Factorise the Jacobian c_rate dr/dydot + c_value dr/dy at (y_af, ydot_am)."""
        arguments = self.arguments(ctx)
        self.kernels.factorise(y_af, ydot_am, *arguments, c_rate, c_value, self.lu, self.piv, *self.pattern,
                               *self.buffers())
