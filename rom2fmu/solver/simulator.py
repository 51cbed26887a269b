"""The stepping API: initialise a network, step it with given inputs, read and restore its state.

This is what an FMU wraps and what ``simulate`` drives. Times in s; values in the network's
units. Unknowns are named as svZeroDSolver names them (``pressure:INFLOW:branch0_seg0``,
``pressure_c:RCR_1``, ...).
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass, field

import numpy as np

from ..network.model import Network
from ..network.topology import blocks
from .assembly import Assembly
from .block import Ramp
from .generalized_alpha import GeneralizedAlpha
from .parameters import Series, series_or_constant

#: the parameter an input overrides, per condition type
_INPUT_KEY = {"FLOW": "Q", "PRESSURE": "P"}
#: steps and step size of the reference's steady start: 31 steps of a tenth of the period
STEADY_STEPS = 31
STEADY_FRACTION = 0.1


def _same(a: float | None, b: float | None) -> bool:
    """Whether two values are the same float bit for bit (0.0 and -0.0 differ; None is no value)."""
    return a is not None and b is not None and float(a).hex() == float(b).hex()


def cardiac_period(network: Network) -> float:
    """The period every periodic input shares (the reader checked they agree); 1 s if none."""
    sim = network.simulation_parameters
    if sim.cardiac_period is not None and sim.cardiac_period > 0:
        return float(sim.cardiac_period)
    for spec in blocks(network):
        if not spec.periodic:
            continue
        t = spec.values.get("t")
        if isinstance(t, list) and len(t) > 1 and any(isinstance(v, list) and len(v) > 1 for v in spec.values.values()
                                                      if v is not t):
            return float(t[-1] - t[0])
    if network.closed_loop_heart is not None:
        return float(network.closed_loop_heart.cardiac_cycle_period)
    return 1.0


def planned_steps(network: Network) -> int | None:
    """The time steps ``simulate`` takes on ``network`` (None for a coupled network, whose
    master decides)."""
    sim = network.simulation_parameters
    if sim.coupled_simulation or not sim.number_of_cardiac_cycles or not sim.number_of_time_pts_per_cardiac_cycle:
        return None
    return sim.number_of_cardiac_cycles * (sim.number_of_time_pts_per_cardiac_cycle - 1) + STEADY_STEPS


@dataclass
class SimulatorState:
    """Everything needed to resume a simulation exactly: time [s], unknowns and their rates,
    inputs (bc name -> value, slope, t0), tuned parameters ("block\x1fkey" -> value), the
    blocks' initial-state values (block name -> name -> value), the point the current
    Jacobian factorisation was taken at and the Newton iterations of the last step (which
    decide whether the next step starts with a new factorisation)."""

    t: float
    y: np.ndarray
    ydot: np.ndarray
    inputs: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    initial: dict[str, dict[str, float]] = field(default_factory=dict)
    factor_point: tuple | None = None
    last_iterations: int = 0

    def to_bytes(self) -> bytes:
        """A self-describing binary form (numpy .npz, no pickling; floats in the JSON header
        round-trip exactly)."""
        arrays = {"y": self.y, "ydot": self.ydot}
        header = {"t": self.t, "inputs": self.inputs, "parameters": self.parameters, "initial": self.initial,
                  "factor": None, "last_iterations": self.last_iterations}
        if self.factor_point is not None:
            y_af, ydot_am, t_eval, dt, steady = self.factor_point
            arrays["factor/y_af"], arrays["factor/ydot_am"] = y_af, ydot_am
            header["factor"] = [t_eval, dt, steady]
        arrays["header"] = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
        buffer = io.BytesIO()
        np.savez(buffer, **arrays)
        return buffer.getvalue()

    @classmethod
    def from_bytes(cls, data: bytes) -> "SimulatorState":
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            header = json.loads(npz["header"].tobytes().decode())
            factor = None
            if header["factor"] is not None:
                t_eval, dt, steady = header["factor"]
                factor = (npz["factor/y_af"].copy(), npz["factor/ydot_am"].copy(), t_eval, dt, steady)
            return cls(t=header["t"], y=npz["y"].copy(), ydot=npz["ydot"].copy(),
                       inputs={k: tuple(v) for k, v in header["inputs"].items()},
                       parameters=header["parameters"], initial=header["initial"], factor_point=factor,
                       last_iterations=header["last_iterations"])


def next_time(t: float, dt: float) -> float:
    """The clock after a step of ``dt`` [s] from ``t``: (k + 1) dt where t is on the grid k dt
    (to 1e-9 dt), as svZeroDSolver's clock, else t + dt. A sum of dt parts from the grid by
    more than 1e-12 s within 10,000 steps of 1 ms, which a master stepping on that grid then
    saw as a step of 1e-12 s still to take; the clock depends on t alone, so a restored state
    steps on with the same bits."""
    k = round(t / dt)
    return (k + 1) * dt if abs(t - k * dt) <= 1e-9 * dt else t + dt


class Simulator:
    """A network ready to step in time.

    ``dt`` defaults to the network's: cardiac period / (number_of_time_pts_per_cardiac_cycle - 1)
    (for coupled networks: external_step_size / (number_of_time_pts - 1)). ``backend``: which
    path runs the Newton step, ``"numba"`` (compiled) or ``"numpy"``; by default the compiled
    one when it can run and the network's run (``planned_steps``) is not short (see
    ``compiled.backend_for``); ``self.backend`` says which runs. ``open_ended``: the run's
    length is the caller's (an FMU's master): the numpy path runs (unless ``backend`` says
    otherwise) until ``plan`` chooses for the run.
    """

    @property
    def backend(self) -> str:
        """The path that runs the Newton step: "numba" or "numpy" (also after the compiled one
        failed to compile and handed over)."""
        return self.integrator.backend

    def __init__(self, network: Network, dt: float | None = None, backend: str | None = None,
                 open_ended: bool = False) -> None:
        self.network = network
        sim = network.simulation_parameters
        self.period = cardiac_period(network)
        self.assembly = Assembly(network, self.period)
        self.integrator = GeneralizedAlpha(self.assembly, sim.rho_infty, sim.absolute_tolerance,
                                           sim.maximum_nonlinear_iterations, backend,
                                           0 if open_ended else planned_steps(network))
        if dt is None:
            if sim.coupled_simulation:
                dt = sim.external_step_size / (sim.number_of_time_pts - 1)
            else:
                dt = self.period / (sim.number_of_time_pts_per_cardiac_cycle - 1)
        self.dt = float(dt)
        self.variable_names = self.assembly.variable_names
        self._where = {}
        for g in self.assembly.groups:
            for i, name in enumerate(g.block.names):
                self._where[name] = (g, i)
        self._inputs: dict[str, Ramp] = {}
        self._tuned: dict[str, float] = {}
        #: the network's own value of every parameter tuned so far ("block\x1fkey" -> value)
        self._untuned: dict[str, object] = {}
        self.t = 0.0
        self.y, self.ydot = self._initial_condition()

    # -- names -------------------------------------------------------------------------
    def index(self, name: str) -> int:
        """Position of the unknown called ``name``."""
        return self.assembly.index[name]

    def block_unknowns(self, block_name: str) -> dict[str, int]:
        """A block's local unknown names (``P_in``, ``Q_out``, ``P_c``...) -> global indices."""
        g, i = self._where[block_name]
        return {name: int(g.cols[row, i]) for name, row in g.local.items()}

    def bc_node(self, bc_name: str) -> tuple[int, int]:
        """(pressure index, flow index) of the node a boundary condition sits on."""
        g, i = self._where[bc_name]
        return int(g.cols[g.local["P_in" if g.block.n_in else "P_out"], i]), \
            int(g.cols[g.local["Q_in" if g.block.n_in else "Q_out"], i])

    # -- initial state -------------------------------------------------------------------
    def _initial_condition(self) -> tuple[np.ndarray, np.ndarray]:
        y = np.zeros(self.assembly.size)
        ydot = np.zeros(self.assembly.size)
        ic, icd = self.network.initial_condition, self.network.initial_condition_d
        p_all, q_all = ic.get("pressure_all"), ic.get("flow_all")
        for k, name in enumerate(self.variable_names):
            if name in ic:
                y[k] = ic[name]
            elif p_all is not None and (name.startswith("pressure:") or name.startswith("P_c:")):
                y[k] = p_all
            elif q_all is not None and name.startswith("flow:"):
                y[k] = q_all
            ydot[k] = icd.get(name, 0.0)
        return y, ydot

    def plan(self, steps: int | None) -> str:
        """Choose the Newton step's path for a run of ``steps`` time steps after the steady
        start (None: not known) and return it; before ``initialize``."""
        self.integrator.choose_backend(None if steps is None else steps + STEADY_STEPS)
        return self.backend

    def initialize(self, steady: bool | None = None) -> None:
        """t = 0, the network's initial condition, then (by default as the network says) the
        reference's steady start: 31 steps of period/10 with mean inputs and no Windkessel
        capacitance. Uses the current inputs and parameters."""
        if steady is None:
            steady = self.network.simulation_parameters.steady_initial
        self.t = 0.0
        self.y, self.ydot = self._initial_condition()
        self.integrator.invalidate()
        if steady:
            dt = self.period * STEADY_FRACTION
            for i in range(STEADY_STEPS):
                self.y, self.ydot = self.integrator.step(self.y, self.ydot, dt * i, dt, steady=True, period=self.period)
            self.integrator.invalidate()
        self.assembly.initial_state(self.y, self.ydot, steady)

    # -- inputs and parameters ------------------------------------------------------------
    def _input_slot(self, bc_name: str):
        """(group, instance, parameter name) of the value a FLOW or PRESSURE condition prescribes."""
        g, i = self._where[bc_name]
        key = _INPUT_KEY.get(g.block.specs[i].type)
        if key is None:
            raise ValueError(f"'{bc_name}' is a {g.block.specs[i].type} block, not a FLOW or PRESSURE condition")
        return g, i, key

    def _apply_input(self, bc_name: str, ramp: Ramp) -> None:
        g, i, key = self._input_slot(bc_name)
        was_ramp = isinstance(g.block.get_parameter(i, key), Ramp)
        was_varying = g.block.has_time_varying()
        g.block.set_parameter(i, key, ramp)
        self._inputs[bc_name] = ramp
        if was_ramp:  # an input set again: only the ramp's numbers change
            self.assembly.ramps_changed()
        else:
            self.assembly.changed(coefficients=False, static_offsets=not was_varying)

    def set_input(self, bc_name: str, value: float, slope: float = 0.0) -> None:
        """From now on the FLOW or PRESSURE condition ``bc_name`` is value + slope (t - now)."""
        self._apply_input(bc_name, Ramp(float(value), float(slope), self.t))

    def clear_input(self, bc_name: str) -> None:
        """Give the condition ``bc_name`` its own table back."""
        g, i, key = self._input_slot(bc_name)
        spec = g.block.specs[i]
        g.block.set_parameter(i, key, series_or_constant(spec.values[key], spec.values.get("t"), spec.periodic))
        self._inputs.pop(bc_name, None)
        self.assembly.changed(coefficients=False)

    def get_parameter(self, block_name: str, key: str) -> float:
        """The current value of a block parameter (a series is evaluated at the current time)."""
        g, i = self._where[block_name]
        value = g.block.get_parameter(i, key)
        return value if isinstance(value, float) else value.at(self.t)

    def set_parameter(self, block_name: str, key: str, value: float) -> None:
        """Change a scalar block parameter between steps (e.g. an outlet's ``Rp``)."""
        g, i = self._where[block_name]
        old = g.block.get_parameter(i, key)
        g.block.set_parameter(i, key, float(value))
        if g.constant and g.block.nonlinear_mask()[i]:
            g.block.set_parameter(i, key, old)
            raise ValueError(f"setting {block_name}.{key} would make a linear block nonlinear; not tunable")
        name = f"{block_name}\x1f{key}"
        self._untuned.setdefault(name, old)
        self._tuned[name] = float(value)
        self._parameter_changed(g, key)

    def _untune(self, name: str) -> None:
        """Give a tuned parameter ("block\x1fkey") the network's own value back."""
        block_name, key = name.split("\x1f")
        g, i = self._where[block_name]
        g.block.set_parameter(i, key, self._untuned[name])
        del self._tuned[name]
        self._parameter_changed(g, key)

    def _parameter_changed(self, g, key: str) -> None:
        offset = key in g.block.offset_params
        self.assembly.changed(coefficients=not offset)
        if not offset:
            self.integrator.invalidate()

    # -- stepping ------------------------------------------------------------------------
    def step(self, dt: float | None = None) -> None:
        """One generalized-alpha step of ``dt`` (default: the internal step)."""
        dt = self.dt if dt is None else float(dt)
        self.y, self.ydot = self.integrator.step(self.y, self.ydot, self.t, dt, period=self.period)
        self.t = next_time(self.t, dt)

    def run_steps(self, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Internal steps from each time of ``starts`` [s] in turn (``step`` with ``t`` set to
        it first): the states after each step (rows of y, rows of ydot), with the same bits as
        step by step; on the compiled path one kernel call (``GeneralizedAlpha.steps``). On
        ``NewtonDivergence`` the simulator keeps its state from before the call."""
        ys, ydots = self.integrator.steps(self.y, self.ydot, starts, self.dt, period=self.period)
        if starts.size:
            self.t, self.y, self.ydot = next_time(float(starts[-1]), self.dt), ys[-1].copy(), ydots[-1].copy()
        return ys, ydots

    def advance_to(self, t_end: float) -> None:
        """Internal steps up to ``t_end``; the last one is shortened to land on it."""
        eps = 1e-12 * max(1.0, abs(t_end))
        while self.t < t_end - eps:
            self.step(min(self.dt, t_end - self.t))
        self.t = t_end if abs(self.t - t_end) <= eps else self.t

    # -- state ---------------------------------------------------------------------------
    def get_state(self) -> SimulatorState:
        initial = {name: g.block.initial_of(i) for name, (g, i) in self._where.items() if g.block.initial_params}
        return SimulatorState(
            t=self.t, y=self.y.copy(), ydot=self.ydot.copy(),
            inputs={k: (r.value, r.slope, r.t0) for k, r in self._inputs.items()},
            parameters=dict(self._tuned), initial=initial,
            factor_point=None if self.integrator.factor_point is None else tuple(
                np.array(x, copy=True) if isinstance(x, np.ndarray) else x for x in self.integrator.factor_point),
            last_iterations=self.integrator.last_iterations,
        )

    def set_state(self, state: SimulatorState) -> None:
        """Resume from ``state`` (saved by this simulator or by another of the same network):
        the next steps give the same bits as the steps that followed the save. Parameters
        tuned since the save get their saved (or the network's own) values back. Only what
        differs from the current values is set again, so the linear coefficients are rebuilt
        and the Jacobian refactorised only when a parameter or an initial-state value changed,
        or when the saved factorisation is not the one held or kept (``GeneralizedAlpha.restore``)."""
        for name in [k for k in self._tuned if k not in state.parameters]:
            self._untune(name)
        for name, value in state.parameters.items():
            if not _same(self._tuned.get(name), value):
                block_name, key = name.split("\x1f")
                self.set_parameter(block_name, key, value)
        for bc_name in [k for k in self._inputs if k not in state.inputs]:
            self.clear_input(bc_name)
        for bc_name, (value, slope, t0) in state.inputs.items():
            ramp = self._inputs.get(bc_name)
            if ramp is None or not all(map(_same, (ramp.value, ramp.slope, ramp.t0), (value, slope, t0))):
                self._apply_input(bc_name, Ramp(value, slope, t0))
        initial_changed = False
        for block_name, values in state.initial.items():
            g, i = self._where[block_name]
            current = g.block.initial_of(i)
            if any(not _same(current.get(k), v) for k, v in values.items()):
                g.block.set_initial_of(i, values)
                initial_changed = True
        if initial_changed:
            self.assembly.changed()
            self.integrator.invalidate()
        self.t, self.y, self.ydot = state.t, state.y.copy(), state.ydot.copy()
        self.integrator.last_iterations = state.last_iterations
        self.integrator.restore(state.factor_point, self.period)

    # -- diagnostics ---------------------------------------------------------------------
    def series_parameters(self, block_name: str) -> dict[str, Series]:
        """The time-dependent parameters of a block (e.g. a FLOW condition's table)."""
        g, i = self._where[block_name]
        return {k: v[i] for k, v in g.block._params.items() if isinstance(v[i], Series)}
