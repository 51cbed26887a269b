"""The element interface: each block kind owns its unknowns and states its equations once.

A ``Block`` subclass describes one kind of element (a blood vessel, an RCR, a chamber...)
and is instantiated once per group of same-kind elements with the same port counts, so that
its equations are evaluated for all of them at once with numpy. It declares

- ``types``: the svZeroDSolver type names it implements;
- ``internal``: its internal unknowns, local name -> the reference's variable prefix
  (the global name is ``<prefix>:<block name>``);
- ``equations(n_in, n_out)``: how many equations it contributes;
- ``residuals(u, p, ctx)``: the equations, as expressions in the named local unknowns
  (``u.P_in``, ``u.Q_out``, ``u.P_c``; time derivatives ``u.dP_in``...), values
  (``p.R_poiseuille``...) and the mode (``ctx.steady``); each returns an array over the
  group's instances. ``residuals`` is pure: it reads its arguments and writes nothing, and
  it reads the time only through its time values (below).

The same ``residuals`` code gives the residual (on arrays), the Jacobian (on ``Dual``
numbers, see ``dual.py``) and the compiled Newton step (recorded on traced values, see
``trace.py``): nothing is written twice. The assembler knows no physics.

What ``p`` holds, by where it comes from (each name in one place only):

- the schema's parameters of the block type (``rom2fmu.network.schema``), possibly tuned
  or driven by an input between steps;
- ``bound``: values read from other blocks once, at assembly (``bind``);
- ``initial``: values fixed by the initial state (``initial_params``, computed by
  ``initial_state``; the reference's initial-state-dependent parameters); part of a saved state;
- time values (``time_names``): functions of time alone the block's equations use
  (activations), computed by ``time_values`` whenever the parameters are read at a time;
- switches (``switch_names``): discrete states the block derives from the point where
  its equations are evaluated (``switches``; the heart's valve positions), recomputed at
  every Newton iterate as the reference's ``update_solution`` does and read by ``zero_when_off``.
Ports: the first inlet is ``P_in``/``Q_in``, further ones ``P_in1``, ``Q_in1``...; likewise
``P_out``/``Q_out``. ``u.inlets("P")`` lists all inlet pressures.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, ClassVar, Sequence

import numpy as np

from ..network import schema
from ..network.topology import BlockSpec
from .parameters import Series, series_or_constant


@dataclass
class Context:
    """Where the equations are evaluated: time [s] (t_n + alpha_f dt), steady mode, period [s]."""

    t: float
    steady: bool
    period: float


@dataclass
class Ramp:
    """An input set from outside: ``value + slope * (t - t0)`` (an FMU input with its derivative)."""

    value: float
    slope: float
    t0: float

    def at(self, t: float) -> float:
        return self.value + self.slope * (t - self.t0)

    @property
    def mean(self) -> float:
        return self.value


def port_names(n_in: int, n_out: int) -> list[str]:
    """Local names of the port unknowns, in the reference's column order."""
    names = []
    for side, count in (("in", n_in), ("out", n_out)):
        for k in range(count):
            suffix = "" if k == 0 else str(k)
            names += [f"P_{side}{suffix}", f"Q_{side}{suffix}"]
    return names


class Unknowns:
    """The local unknowns of a group: ``u.NAME`` is y, ``u.dNAME`` its time derivative."""

    __slots__ = ("_rows", "_y", "_yd", "n_in", "n_out")

    def __init__(self, rows: dict[str, int], y: Sequence[Any], yd: Sequence[Any], n_in: int, n_out: int) -> None:
        self._rows, self._y, self._yd, self.n_in, self.n_out = rows, y, yd, n_in, n_out

    def __getattr__(self, name: str) -> Any:
        rows = self._rows
        if name in rows:
            return self._y[rows[name]]
        if name[0] == "d" and name[1:] in rows:
            return self._yd[rows[name[1:]]]
        raise AttributeError(f"no local unknown '{name}'")

    def inlets(self, quantity: str, rate: bool = False) -> list[Any]:
        """All inlet pressures (``"P"``) or flows (``"Q"``), or their rates."""
        return [getattr(self, f"{'d' if rate else ''}{quantity}_in{k or ''}") for k in range(self.n_in)]

    def outlets(self, quantity: str, rate: bool = False) -> list[Any]:
        """All outlet pressures (``"P"``) or flows (``"Q"``), or their rates."""
        return [getattr(self, f"{'d' if rate else ''}{quantity}_out{k or ''}") for k in range(self.n_out)]


class Params:
    """Parameter values of a group at one time: ``p.NAME`` is an array over instances
    (a plain float for a group of one, which is much cheaper to compute with)."""

    def __init__(self, values: dict[str, np.ndarray | float]) -> None:
        self.__dict__.update(values)
        for name, v in values.items():
            if isinstance(v, np.ndarray) and v.ndim == 1 and v.size == 1:
                self.__dict__[name] = float(v[0])


class Block:
    """Base class of all element kinds (see the module docstring)."""

    types: ClassVar[tuple[str, ...]] = ()
    internal: ClassVar[dict[str, str]] = {}
    #: parameters that enter the equations only as additive terms: their variation in time
    #: leaves the Jacobian unchanged
    offset_params: ClassVar[tuple[str, ...]] = ()
    #: parameters replaced in steady mode (the reference zeroes Windkessel capacitances)
    steady_values: ClassVar[dict[str, float]] = {}
    #: True when the residual is affine in the unknowns for every instance
    linear: ClassVar[bool] = False
    #: True when the coefficients depend on time even for constant parameters (activation)
    time_dependent: ClassVar[bool] = False
    #: True when results depend on the Newton path (``post_solve`` edits iterates): the
    #: integrator then iterates exactly as the reference does
    exact_newton: ClassVar[bool] = False
    #: values fixed by the initial state (see ``initial_state``); zero until it is known
    initial_params: ClassVar[tuple[str, ...]] = ()
    #: functions of time alone the equations read (see ``time_values``)
    time_names: ClassVar[tuple[str, ...]] = ()
    #: discrete states derived from the evaluation point (see ``switches``)
    switch_names: ClassVar[tuple[str, ...]] = ()
    #: the post-solve action: local unknown -> switch; after each linear solve of a Newton
    #: iteration the unknown is set to zero where the iterate's switch is off (< 0.5), as the
    #: reference's ``post_solve`` does for the heart's closed valves
    zero_when_off: ClassVar[dict[str, str]] = {}

    def __init__(self, specs: list[BlockSpec], n_in: int, n_out: int, period: float) -> None:
        self.specs = specs
        self.names = [s.name for s in specs]
        self.n_in, self.n_out = n_in, n_out
        self.period = period
        self.n = len(specs)
        self._params: dict[str, list[float | Series | Ramp]] = {}
        self._lists: dict[str, np.ndarray] = {}
        for p in schema.BLOCK_PARAMETERS[specs[0].type]:
            if p.kind == "series":
                self._params[p.name] = [
                    series_or_constant(s.values.get(p.name, p.default), s.values.get("t"), s.periodic) for s in specs
                ]
            elif p.kind == "scalar":
                self._params[p.name] = [float(s.values.get(p.name, p.default)) for s in specs]
            elif p.kind == "list":
                self._lists[p.name] = np.array([self._list_value(s, p.name) for s in specs], dtype=float)
        #: values read from other blocks at assembly: name -> array over instances
        self.bound: dict[str, np.ndarray] = {}
        #: values fixed by the initial state: name -> array over instances
        self.initial: dict[str, np.ndarray] = {name: np.zeros(self.n) for name in self.initial_params}
        #: counts the changes of the block's values (what is computed from them can be kept until it moves)
        self.revision = 0
        self._refresh()
        self.setup()

    def _list_value(self, spec: BlockSpec, name: str) -> list[float]:
        value = spec.values[name]
        width = self.list_width()
        return list(value) * width if len(value) == 1 else list(value)

    # -- declarations subclasses override -------------------------------------------------
    def setup(self) -> None:
        """Derive per-group constants after parameters are read (optional)."""

    @classmethod
    def equations(cls, n_in: int, n_out: int) -> int:
        raise NotImplementedError

    def list_width(self) -> int:
        """Entries a list parameter has per instance (default: one per outlet)."""
        return self.n_out

    def nonlinear_mask(self) -> np.ndarray:
        """Which instances have a residual that is not affine in the unknowns."""
        return np.full(self.n, not self.linear)

    def bind(self, lookup: Callable[[str, str], float]) -> dict[str, np.ndarray]:
        """Values this block reads from other blocks, ``lookup(block_name, key)``: name ->
        array over instances (optional)."""
        return {}

    def external(self, spec: BlockSpec) -> dict[str, str]:
        """Unknowns of other blocks this block reads: local name -> global variable name."""
        return {}

    def residuals(self, u: Unknowns, p: Params, ctx: Context) -> list[Any]:
        raise NotImplementedError

    def initial_state(self, u: Unknowns, p: Params) -> dict[str, Any]:
        """The ``initial_params`` values at the initial state ``u`` (plain values, not duals)."""
        return {}

    def switches(self, u: Unknowns, p: Params, ctx: Context) -> dict[str, Any]:
        """The ``switch_names`` values at the point ``u`` (plain values, not duals)."""
        return {}

    def time_values(self, p: Params, t: float) -> dict[str, Any]:
        """The ``time_names`` values at time ``t`` [s] (arrays over instances or scalars)."""
        return {}

    # -- parameter access -----------------------------------------------------------------
    def params(self, t: float, steady: bool) -> Params:
        """Parameter arrays at time ``t`` (steady: series replaced by their means), with the
        block's time values at ``t``."""
        p = self._parameters(t, steady)
        return Params({**vars(p), **self.time_values(p, t)}) if self.time_names else p

    def varying_values(self, t: float, steady: bool) -> dict[str, Any]:
        """The values of ``params(t, steady)`` that change with time: the series and inputs
        (none in steady mode, which takes their means) and the time values."""
        if not self.time_names:
            return {} if steady else {name: np.array([x if isinstance(x, float) else x.at(t) for x in self._params[name]])
                                      for name in self._varying}
        p = self._parameters(t, steady)
        values = {} if steady else {name: getattr(p, name) for name in self._varying}
        values.update(self.time_values(p, t))
        return values

    def _parameters(self, t: float, steady: bool) -> Params:
        cached = self._constant_arrays.get(steady)
        if cached is None:
            cached = {}
            for name, items in self._params.items():
                if steady and name in self.steady_values:
                    cached[name] = np.full(self.n, self.steady_values[name])
                elif name not in self._varying or steady:
                    cached[name] = np.array([x if isinstance(x, float) else x.mean for x in items])
            cached.update(self._lists)
            cached.update(self.bound)
            cached.update(self.initial)
            self._constant_arrays[steady] = cached
        if steady or not self._varying:
            params = self._constant_params.get(steady)
            if params is None:
                params = self._constant_params[steady] = Params(cached)
            return params
        values = dict(cached)
        if not steady:
            for name in self._varying:
                values[name] = np.array([x if isinstance(x, float) else x.at(t) for x in self._params[name]])
        return Params(values)

    def _refresh(self) -> None:
        self.revision += 1
        self._varying = {name for name, items in self._params.items() if any(not isinstance(x, float) for x in items)}
        self._constant_arrays: dict[bool, dict[str, np.ndarray]] = {}
        self._constant_params: dict[bool, Params] = {}

    def with_switches(self, p: Params, switches: dict[str, Any]) -> Params:
        """``p`` with the switch values added."""
        values = {name: np.asarray(v, dtype=float).reshape(self.n) for name, v in switches.items()}
        return Params({**vars(p), **values})

    def set_bound(self, values: dict[str, np.ndarray]) -> None:
        self.bound = {name: np.asarray(v, dtype=float).reshape(self.n) for name, v in values.items()}
        self._refresh()

    def set_initial(self, values: dict[str, Any]) -> None:
        """Give the ``initial_params`` values (each an array over instances, or a scalar for one)."""
        self.initial = {name: np.asarray(values[name], dtype=float).reshape(self.n).copy() for name in self.initial_params}
        self._refresh()

    def initial_of(self, index: int) -> dict[str, float]:
        """The ``initial_params`` values of one instance."""
        return {name: float(v[index]) for name, v in self.initial.items()}

    def set_initial_of(self, index: int, values: dict[str, float]) -> None:
        for name, v in values.items():
            self.initial[name][index] = v
        self._refresh()

    def has_time_varying(self, names: Sequence[str] | None = None) -> bool:
        """Whether any (of the named) parameters is a series or an input ramp."""
        return bool(self._varying if names is None else self._varying.intersection(names))

    def get_parameter(self, index: int, name: str) -> float | Series | Ramp:
        return self._params[name][index]

    def set_parameter(self, index: int, name: str, value: float | Series | Ramp) -> None:
        if name not in self._params:
            raise KeyError(name)
        items = self._params[name]
        old, items[index] = items[index], value
        if isinstance(old, (int, float)) or isinstance(value, (int, float)):
            self._refresh()
        else:  # a series or ramp for another (an FMU's input set again): the same ones vary
            self.revision += 1
            self._constant_arrays.pop(True, None)  # steady mode holds their means
            self._constant_params.pop(True, None)

    def subset(self, mask: np.ndarray) -> "Block":
        """A block of the same kind holding only the instances where ``mask`` is True."""
        return type(self)([s for s, m in zip(self.specs, mask) if m], self.n_in, self.n_out, self.period)

