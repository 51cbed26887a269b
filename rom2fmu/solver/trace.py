"""Recording a block's own equations as a tape of elementary operations (the compiled path).

The compiled Newton step (``kernels.py``) cannot call Python blocks; instead each group's
``switches`` and ``residuals`` are run once on ``Traced`` unknowns and ``Traced`` values
(``p``: parameters, bound, initial-state and time values), which record every operation on
them on a ``Tape``. Numbers the equations hold themselves (0.5, pi, the period) land on the
tape as constants. The values are read from a parameter vector at every call, so a tape is
recorded once per mode (steady or not) and stays valid however the values change; a block
that branches in Python on an unknown or a value cannot be recorded (``UntraceableError``)
and its network runs on the numpy path. Nothing about any physics is written here: the
blocks' ``residuals`` stay the one statement of their equations.

A tape row is ``(op, a, b, c)``: the result goes to a new register; ``a``, ``b``, ``c`` are
argument registers (for ``CONST`` a row of the constants, for ``Y``/``YDOT`` a local unknown,
for ``PARAM`` a slot of the parameter vector).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from .block import Block, Context, Params, Unknowns

# op codes (kernels.py evaluates them; keep the two in step)
CONST, Y, YDOT, ADD, SUB, MUL, DIV, POW, NEG, ABS, SQRT, TANH, EXP, LOG, COS, SIN, SIGN, \
    MAX, MIN, LT, LE, GT, GE, AND, OR, WHERE, DETACH, PARAM = range(28)

_UFUNCS = {
    np.add: ADD, np.subtract: SUB, np.multiply: MUL, np.true_divide: DIV, np.power: POW,
    np.maximum: MAX, np.minimum: MIN, np.less: LT, np.less_equal: LE, np.greater: GT,
    np.greater_equal: GE, np.logical_and: AND, np.bitwise_and: AND, np.logical_or: OR, np.bitwise_or: OR,
    np.negative: NEG, np.absolute: ABS, np.sqrt: SQRT, np.tanh: TANH, np.exp: EXP, np.log: LOG,
    np.cos: COS, np.sin: SIN, np.sign: SIGN,
}


class UntraceableError(TypeError):
    """A block's equations use an operation the tape cannot record (the numpy path runs)."""


class Tape:
    """Operations over ``n`` instances, and the constants they read (one row per constant)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.rows: list[tuple[int, int, int, int]] = []
        self.consts: list[np.ndarray] = []

    def push(self, op: int, a: int = 0, b: int = 0, c: int = 0) -> "Traced":
        self.rows.append((op, a, b, c))
        return Traced(self, len(self.rows) - 1)

    def node(self, x: Any) -> "Traced":
        """``x`` as a register: itself when traced, else a new constant."""
        if isinstance(x, Traced):
            return x
        value = np.asarray(x, dtype=float)
        if value.ndim > 1 or (value.ndim == 1 and value.size not in (1, self.n)):
            raise UntraceableError(f"a value of shape {value.shape} in a group of {self.n}")
        self.consts.append(np.broadcast_to(value.reshape(-1), (self.n,)) if value.ndim else np.full(self.n, float(value)))
        return self.push(CONST, len(self.consts) - 1)


class Traced:
    """A value that depends on the unknowns: a register of a tape."""

    __slots__ = ("tape", "reg")
    __array_priority__ = 2000.0

    def __init__(self, tape: Tape, reg: int) -> None:
        self.tape, self.reg = tape, reg

    def _op(self, op: int, *args: Any) -> "Traced":
        regs = [self.tape.node(a).reg for a in args] + [0, 0, 0]
        return self.tape.push(op, regs[0], regs[1], regs[2])

    def __add__(self, o): return self._op(ADD, self, o)
    def __radd__(self, o): return self._op(ADD, o, self)
    def __sub__(self, o): return self._op(SUB, self, o)
    def __rsub__(self, o): return self._op(SUB, o, self)
    def __mul__(self, o): return self._op(MUL, self, o)
    def __rmul__(self, o): return self._op(MUL, o, self)
    def __truediv__(self, o): return self._op(DIV, self, o)
    def __rtruediv__(self, o): return self._op(DIV, o, self)
    def __pow__(self, o): return self._op(POW, self, o)
    def __rpow__(self, o): return self._op(POW, o, self)
    def __neg__(self): return self._op(NEG, self)
    def __pos__(self): return self
    def __abs__(self): return self._op(ABS, self)
    def __lt__(self, o): return self._op(LT, self, o)
    def __le__(self, o): return self._op(LE, self, o)
    def __gt__(self, o): return self._op(GT, self, o)
    def __ge__(self, o): return self._op(GE, self, o)
    def __and__(self, o): return self._op(AND, self, o)
    def __rand__(self, o): return self._op(AND, o, self)
    def __or__(self, o): return self._op(OR, self, o)
    def __ror__(self, o): return self._op(OR, o, self)

    def __bool__(self) -> bool:
        raise UntraceableError("a branch on the value of an unknown")

    def detach(self) -> "Traced":
        """The same value without derivatives (``dual.value``)."""
        return self._op(DETACH, self)

    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        op = _UFUNCS.get(ufunc)
        if method != "__call__" or kwargs or op is None:
            raise UntraceableError(f"numpy function {ufunc.__name__}")
        return self._op(op, *inputs)

    def __array_function__(self, func, types, args, kwargs):
        if func is np.where and len(args) == 3 and not kwargs:
            return self._op(WHERE, *args)
        raise UntraceableError(f"numpy function {func.__name__}")


class _Columns:
    """A list parameter (one column per port) whose columns are tape values: ``x[:, k]``."""

    def __init__(self, columns: list[Traced]) -> None:
        self.columns = columns

    def __getitem__(self, key):
        if not (isinstance(key, tuple) and len(key) == 2 and key[0] == slice(None)):
            raise UntraceableError(f"list parameter indexed by {key!r}")
        return self.columns[key[1]]


def param_layout(p: Params) -> list[tuple[str, int]]:
    """The parameter vector's slots: (name, column; -1 for a value per instance)."""
    layout = []
    for name, v in vars(p).items():
        v = np.asarray(v)
        layout += [(name, k) for k in range(v.shape[1])] if v.ndim == 2 else [(name, -1)]
    return layout


def param_vector(p: Params, layout: list[tuple[str, int]], n: int) -> np.ndarray:
    """The values of ``p`` in the slots of ``layout``: slot k of instance i at k n + i."""
    values = vars(p)
    out = np.empty(len(layout) * n)
    for slot, (name, column) in enumerate(layout):
        v = values[name]
        out[slot * n:(slot + 1) * n] = v if column < 0 else v[:, column]
    return out


class _TimelessContext(Context):
    """The context equations are recorded in: the mode and period, but no time (a block's
    functions of time belong in ``time_values``, which the tape reads as values)."""

    def __init__(self, ctx: Context) -> None:
        self.steady, self.period = ctx.steady, ctx.period

    @property
    def t(self) -> float:
        raise UntraceableError("equations that read the time (use Block.time_values)")


def trace_group(block: Block, local: dict[str, int], p: Params, ctx: Context):
    """The tape of one group: (rows (m, 4) int64, constants (k, n), equation registers,
    switch registers by name, parameter layout). ``p``: the group's values (their names and
    shapes; the tape reads the values from the parameter vector). Raises ``UntraceableError``
    for equations it cannot record."""
    tape = Tape(block.n)
    ctx = _TimelessContext(ctx)
    n_local = len(local)
    ys = [tape.push(Y, j) for j in range(n_local)]
    yds = [tape.push(YDOT, j) for j in range(n_local)]
    u = Unknowns(local, ys, yds, block.n_in, block.n_out)
    layout = param_layout(p)
    leaves: dict[str, Any] = {}
    for slot, (name, column) in enumerate(layout):
        leaf = tape.push(PARAM, slot)
        if column < 0:
            leaves[name] = leaf
        else:
            leaves.setdefault(name, _Columns([])).columns.append(leaf)
    traced = Params(leaves)
    switch_regs: dict[str, int] = {}
    if block.switch_names:
        switches = block.switches(u, traced, ctx)
        switch_regs = {name: tape.node(v).reg for name, v in switches.items()}
        traced = Params({**leaves, **{name: Traced(tape, reg) for name, reg in switch_regs.items()}})
    equations = [tape.node(v).reg for v in block.residuals(u, traced, ctx)]
    consts = np.array(tape.consts, dtype=float).reshape(len(tape.consts), block.n)
    return np.array(tape.rows, dtype=np.int64).reshape(-1, 4), consts, equations, switch_regs, layout
