"""FMI 2.0 co-simulation slave of a rom2fmu 0D network.

In the FMU as ``resources/<package>/network_slave.py`` beside the network, the meaning of every
value reference (``interface.json``) and a copy of rom2fmu's model and solver; pythonfmu finds the
class through ``resources/<slave>.py`` (slave_module.py). Names are unique per FMU content.

Conventions: CGS units (pressure dyn/cm2, flow mL/s). Outputs are the state after the last
doStep (they do not depend directly on inputs set since). An input derivative (set through
fmi2SetRealInputDerivatives, which the loader writes into ``_slope``) makes the input
``u + du * (t - t_step_start)`` over the next step; without one the input is
extrapolated from its last two communication points (``input_extrapolation`` = 1, the default;
held over the first step), or held with ``input_extrapolation`` = 0.
Misuse is logged with status error (or discard) and refused; the loader turns a logged status
into the status of the call. No exception leaves an FMI call (``_guarded``): pythonfmu 0.7
would drop the instance, and the master's next call would crash the process.

Every variable's value lives in one float64 array (``_v``, by value reference), input slopes
in ``_slope``, and two byte arrays say which value references the loader may write directly
(``_settable``: inputs, until terminate or an error) and which inputs hold a refused value
(``_invalid``, its last byte: any may). The slave hands their addresses, its step function and
its FMI state to the loader once, in one struct (``slave_protocol.Shared``); the loader then
serves fmi2GetReal, valid input writes and plain doSteps (``_plain_step``) without pythonfmu.
The arrays are only ever changed in place.
"""
import math
import os
import sys

import numpy

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .network.svzerod_json import network_from_dict
from .slave_protocol import (ERROR, INITIALIZATION, INSTANTIATED, STEPPING,
                                                TERMINATED, Shared, attach)
from .slave_state import SavedState, edited_network, read_files
from .slave_calls import SlaveCalls, guarded, step_refusal
from .slave_values import ValueSetters
from .solver.compiled import short_run
from .solver.simulator import STEADY_STEPS, Simulator

class Rom2fmuNetworkSlave(SlaveCalls, Fmi2Slave, ValueSetters):
    """One instance of the network: a Simulator plus the values of every FMI variable."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = self.resources or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        while sys.path.count(resources) > 1:  # pythonfmu 0.7 inserts it at every fmi2Instantiate
            sys.path.remove(resources)
        files = read_files(resources)
        spec, self._network_data = files["spec"], files["network"]
        self.sim = Simulator(network_from_dict(self._network_data), open_ended=True)
        self._dt = float(spec["dt"])
        self._t0 = self._time = 0.0
        self._stop = math.inf
        self._mode = INSTANTIATED
        variables = spec["variables"]
        self._names = [v["name"] for v in variables]
        self._minimum = [v["minimum"] for v in variables]
        n = self._n = len(variables)
        self._v = numpy.array([float(v["start"]) for v in variables], dtype=numpy.float64)
        self._slope = numpy.full(n, math.nan)  # NaN: no derivative given for the next step
        self._last_v = numpy.zeros(n)  # the inputs at the last communication point (at _last_time)
        self._last_time = None
        self._extrapolation_vr = self._source = None
        self._driven = self._remembered = ()  # see _choose_inputs
        self._settable = numpy.zeros(n, dtype=numpy.int8)
        self._invalid = numpy.zeros(n + 1, dtype=numpy.int8)
        self._failure = None  # (t, h, error) of a step _plain_step could not take
        self._setters = {}
        self._inputs = []  # (vr, bc name)
        self._params = []  # (vr, bc name, key, the network's own value)
        self._initial_inputs = {}  # bc name -> vr of its initial value
        self._network_values = []  # (vr, JSON paths in network.json it sets)
        self._applied = {}  # vr -> the held value the solver's condition holds now (None: a ramp)
        out_vrs, out_idx = [], []
        for v in variables:
            vr, binding = v["value_reference"], v["binding"]
            kind = binding[0]
            if kind == "input":
                self._inputs.append((vr, binding[1]))
                self._setters[vr] = (ValueSetters._set_input, ())
            elif kind in ("output_pressure", "output_flow"):
                p_index, q_index = self.sim.bc_node(binding[1])
                out_vrs.append(vr)
                out_idx.append(p_index if kind == "output_pressure" else q_index)
            elif kind == "parameter":
                self._params.append((vr, binding[1], binding[2], float(v["start"])))
                self._setters[vr] = (ValueSetters._set_tunable, (binding[1], binding[2]))
            elif kind == "time_step":
                self._dt_vr = vr
                self._v[vr] = self._dt
                self._setters[vr] = (ValueSetters._set_time_step, ())
            elif kind == "initial_input":
                self._initial_inputs[binding[1]] = vr
                self._setters[vr] = (ValueSetters._set_fixed, ())
            elif kind == "inflow_source":
                self._source = (vr, binding[1])
                self._setters[vr] = (ValueSetters._set_fixed, ())
            elif kind == "input_extrapolation":
                self._extrapolation_vr = vr
                self._setters[vr] = (ValueSetters._set_fixed, ())
            elif kind == "network_value":
                self._network_values.append((vr, binding[1]))
                self._setters[vr] = (ValueSetters._set_fixed, ())
        if out_vrs != list(range(out_vrs[0], out_vrs[0] + len(out_vrs))):
            raise ValueError("interface.json: output value references must be contiguous")
        self._out_lo, self._out_hi = out_vrs[0], out_vrs[-1] + 1
        self._out_idx = numpy.array(out_idx, dtype=numpy.intp)
        self._outputs = self._v[self._out_lo:self._out_hi]  # a view: outputs are written in place
        self._built = self._network_built_from()
        # the same memory read as Python floats (indexing a memoryview makes no numpy scalar)
        self._values, self._slopes, self._flags, self._last = map(memoryview, (self._v, self._slope, self._invalid,
                                                                           self._last_v))
        self._shared = Shared(n=n, values=self._v.ctypes.data, slopes=self._slope.ctypes.data,
                              settable=self._settable.ctypes.data, invalid=self._invalid.ctypes.data,
                              step_function=id(Rom2fmuNetworkSlave._plain_step), slave=id(self),
                              stop_time=math.inf, mode=INSTANTIATED, identity=files["identity"])
        self._enter(INSTANTIATED)
        loader = os.path.join(resources, os.pardir, "binaries", "linux64", spec["model_identifier"] + ".so")
        why_not = attach(self._shared, loader)
        if why_not is not None:  # pythonfmu answers fmi2Instantiate with NULL and this message
            raise RuntimeError(f"{self.instance_name}: the FMU's loader and slave do not match: {why_not}; "
                               f"export the FMU again")

    def _enter(self, mode):
        """The FMI state; inputs are the loader's to write until terminate or an error."""
        self._mode = self._shared.mode = mode
        self._settable[:] = 0
        if mode < TERMINATED:
            self._settable[[vr for vr, _ in self._inputs]] = 1

    @guarded(None)
    def enter_initialization_mode(self):
        if self._in_mode("fmi2EnterInitializationMode", INSTANTIATED):
            self._enter(INITIALIZATION)

    @guarded(None)
    def exit_initialization_mode(self):
        if not self._in_mode("fmi2ExitInitializationMode", INITIALIZATION):
            return
        try:
            self._rebuild_network(self._network_built_from())
        except Exception as err:  # e.g. a period shorter than the contraction
            self._refuse(f"fixed parameters: {err}")
            return
        self._plan()
        try:
            for vr, bc, key, network_value in self._params:
                if self._v[vr] != network_value:  # a changed parameter costs the solver more per step
                    self.sim.set_parameter(bc, key, float(self._v[vr]))
            for vr, bc in self._inputs:
                init_vr = self._initial_inputs.get(bc, vr)
                self.sim.set_input(bc, float(self._v[init_vr]))
                self._applied[vr] = float(self._v[init_vr])
            self.sim.initialize()
            self._choose_inputs(at_start=True)
        except Exception as err:  # a diverging steady state must not take the host down
            self._refuse(f"steady initial state failed: {err}")
            return
        self._enter(STEPPING)
        self.sim.y.take(self._out_idx, out=self._outputs, mode="clip")

    def _choose_inputs(self, at_start):
        """The inputs that drive the solver (not an inlet that inflow_source gives its own table,
        which it gets back ``at_start``) and those whose last value is kept (all when extrapolating)."""
        builtin = self._source[1] if self._source is not None and self._v[self._source[0]] else None
        if builtin is not None and at_start:
            self.sim.clear_input(builtin)
        self._driven = [(vr, bc) for vr, bc in self._inputs if bc != builtin]
        extrapolate = self._extrapolation_vr is not None and self._v[self._extrapolation_vr] != 0.0
        self._remembered = self._driven if extrapolate else ()  # none: _last_time stays None

    def _plan(self):
        """Choose the Newton step's path for the run to the stop time (the compiled one when
        this Python has numba and the run is long enough to repay its start, see
        solver/compiled.py) and log which runs. The run is counted in the FMU's own time steps:
        a master communicating more often takes more, so this is a lower bound."""
        steps = None if math.isinf(self._stop) else math.ceil((self._stop - self._time) / self._dt)
        backend = self.sim.plan(steps)
        short = (short_run(self.sim.assembly, None if steps is None else steps + STEADY_STEPS)
                 if backend == "numpy" and self.sim.assembly.general else None)
        self.log(f"{self.instance_name}: Newton step: {backend}{f' ({short})' if short else ''}", Fmi2Status.ok,
                 "logAll")

    def _network_built_from(self):
        """The values of the fixed parameters that are part of the network's definition."""
        return tuple(float(self._v[vr]) for vr, _ in self._network_values)

    def _rebuild_network(self, built):
        """Solve the network with fixed parameters ``built`` (a heart's period, its contraction
        timing) written into its JSON, unless the current one has them. Its unknowns are the
        same, so the output indices hold."""
        if built != self._built:
            data = edited_network(self._network_data, [paths for _, paths in self._network_values], built)
            names = ", ".join(self._names[vr] for vr, _ in self._network_values)
            self.sim = Simulator(network_from_dict(data, source=f"the network with {names} as set"), open_ended=True)
            self._built = built

    @guarded(None)
    def terminate(self):
        if self._in_mode("fmi2Terminate", STEPPING):
            self._enter(TERMINATED)

    @guarded(lambda current_time, step_size: False)
    def do_step(self, current_time, step_size):
        """pythonfmu's doStep: with the loader only when its direct _plain_step declined (then
        ``_failure`` may say why), without it always."""
        failure, self._failure = self._failure, None
        if failure is None or failure[:2] != (current_time, step_size):
            refusal = self._step_refusal(current_time, step_size)
            if refusal is not None:
                return self._refuse(*refusal)
            if self._plain_step(current_time, step_size):
                return True
            failure, self._failure = self._failure, None
        return self._refuse(f"fmi2DoStep at t={current_time!r}, h={step_size!r} failed: {failure[2]}; "
                            f"the FMU stays at t={current_time!r}", Fmi2Status.discard)

    def _step_refusal(self, current_time, step_size):
        """Why doStep(current_time, step_size) cannot be taken now, as (message, status), or
        None: the one place that decides."""
        message = step_refusal(self._mode, self._time, self._stop, current_time, step_size)
        if message is not None:
            return message, Fmi2Status.error
        if self._flags[self._n]:
            bad = numpy.flatnonzero(self._invalid[:self._n])
            if len(bad):
                return (f"fmi2DoStep refused: input {', '.join(self._names[vr] for vr in bad)} was set to a "
                        f"non-finite value or derivative; set it again", Fmi2Status.discard)
            self._invalid[self._n] = 0
        return None

    def _plain_step(self, current_time, step_size):
        """doStep: True when the step was taken. False, with nothing logged and the state as it
        was, when do_step must report why (a refusal, or a failing step: then ``_failure``).
        The loader calls this directly, bypassing pythonfmu's per-call work."""
        self._failure = None
        if self._step_refusal(current_time, step_size) is not None:
            return False
        sim = self.sim
        values, slopes = self._values, self._slopes
        t_end = current_time + step_size - self._t0
        dt = self._dt
        tol = 1e-9 * dt
        # the internal steps follow from the doStep's size alone: full steps of dt, then the
        # rest, the communication step less the full ones (the same bits at every doStep of
        # one size: a master stepping finer than dt reuses the factorisation)
        full = int((step_size + tol) // dt)
        rest = step_size - full * dt
        short = rest > tol
        # a failed sub-step leaves the state as it was; earlier sub-steps are undone from this
        before = sim.get_state() if full + short > 1 else None
        applied, last, last_time = self._applied, self._last, self._last_time
        given = False
        try:
            for vr, bc in self._driven:
                value, slope = values[vr], slopes[vr]
                if slope != slope:  # NaN: no derivative from the master, extrapolate the last two points
                    slope = 0.0 if last_time is None else (value - last[vr]) / (current_time - last_time)
                else:
                    given = True
                # a held input the condition already has is not set again: setting an input
                # makes the solver recompute its offsets on the next step
                if not slope and applied.get(vr) == value:
                    continue
                sim.set_input(bc, value, slope)
                applied[vr] = None if slope else value
            for _ in range(full):
                sim.step(dt)
            if short:
                sim.step(rest)
            # the solver's clock lands on the master's communication point: the two clocks
            # (the master's k h or sum of h, the solver's k dt) part by rounding, and the next
            # step's inflow and activations are to be taken at the master's time
            sim.t = t_end
        except Exception as err:  # Newton divergence and the like: the master may retry smaller steps
            if before is not None:
                sim.set_state(before)
            applied.clear()
            self._failure = (current_time, step_size, err)
            return False
        if given:
            self._slope.fill(math.nan)
        if self._remembered:
            for vr, _ in self._remembered:
                last[vr] = values[vr]
            self._last_time = current_time
        self._time = current_time + step_size
        sim.y.take(self._out_idx, out=self._outputs, mode="clip")  # clip: no buffered bounds check
        return True

    @guarded(lambda vrs: [math.nan] * len(vrs))
    def get_real(self, vrs):
        """Without the loader only (the loader serves fmi2GetReal itself)."""
        if not self._in_mode("fmi2GetReal", INITIALIZATION, STEPPING, TERMINATED, ERROR):
            return [math.nan] * len(vrs)
        if vrs and not 0 <= min(vrs) <= max(vrs) < self._n:
            self._refuse(f"fmi2GetReal: value reference not declared in {list(vrs)}")
            return [math.nan] * len(vrs)
        return self._v[vrs].tolist()

    @guarded(None)
    def set_real(self, vrs, values):
        if not self._in_mode("fmi2SetReal", INSTANTIATED, INITIALIZATION, STEPPING):
            return
        setters = self._setters
        for vr, value in zip(vrs, values):
            entry = setters.get(vr)
            if entry is None:
                self._refuse(f"fmi2SetReal: {self._names[vr]} is an output and cannot be set" if 0 <= vr < self._n
                             else f"fmi2SetReal: value reference {vr % 2**32} is not declared")
            else:
                entry[0](self, vr, *entry[1], value)

    # ---- full state (pythonfmu calls these; the loader wraps what they return) ---------------
    @guarded(None)
    def _get_fmu_state(self):
        state = SavedState()
        state.sim, state.values, state.slope = self.sim.get_state(), self._v.copy(), self._slope.copy()
        state.invalid, state.time, state.t0, state.stop = self._invalid.copy(), self._time, self._t0, self._stop
        state.mode, state.applied, state.built, state.error = self._mode, dict(self._applied), self._built, None
        state.last, state.last_time = self._last_v.copy(), self._last_time
        return state

    @guarded(None)
    def _set_fmu_state(self, state):
        if not isinstance(state, SavedState):
            self._refuse("fmi2SetFMUstate: not a state of this FMU; refused")
        elif state.error is not None:
            self._refuse(f"fmi2SetFMUstate: the deserialized state is unusable ({state.error}); refused")
        elif self._in_mode("fmi2SetFMUstate", INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED):
            self._restore(state)

    def _restore(self, state):
        self._v[:] = state.values  # in place: the loader holds the arrays' addresses
        sim = self.sim
        self._rebuild_network(state.built)
        if self.sim is not sim:
            self._plan()
        if state.mode >= STEPPING:  # parameters the state's solver had, also those it never tuned
            for vr, bc, key, _ in self._params:
                if self.sim.get_parameter(bc, key) != state.values[vr]:
                    self.sim.set_parameter(bc, key, float(state.values[vr]))
        self.sim.set_state(state.sim)
        self._applied.clear()  # what the restored solver's input conditions hold
        self._applied.update(state.applied)
        self._slope[:] = state.slope
        self._last_v[:], self._last_time = state.last, state.last_time
        self._invalid[:] = state.invalid
        self._time, self._t0, self._stop = state.time, state.t0, state.stop
        self._enter(state.mode)
        self._dt = float(self._v[self._dt_vr])
        if state.mode >= STEPPING:
            self._choose_inputs(at_start=False)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return SavedState.serialize(read_files(None)["identity"], state)

    @staticmethod
    def _fmu_state_from_bytes(data):
        return SavedState.deserialize(read_files(None)["identity"], data)
