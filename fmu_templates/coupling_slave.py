"""FMI 2.0 co-simulation slave of a coupling FMU: other FMUs ("parts") coupled inside its doStep.

In the FMU as ``resources/<package>/coupling_slave.py`` beside ``coupling.json`` (the parts,
their connections and the meaning of every value reference) and the parts themselves, unzipped
in ``resources/parts/<name>/``; pythonfmu finds the class through ``resources/<slave>.py``. The
parts are loaded with fmpy's ``FMU2Slave`` in the process of the host.

Every doStep(t, h) is cut into equal coupled steps of at most ``coupling.max_step`` [s]. In each:

- ``implicit`` (every part can get and set its FMU state): the parts' states are saved, then
  every part steps with its connected inputs driven from their values at the step's start
  towards a guess of their values at its end (a ramp through input derivatives where the part
  can interpolate inputs, else held at the guess), its states restored and the step taken
  again until every connected output agrees with the input it feeds within
  ``coupling.tolerance`` (relative to the variable's largest magnitude so far), at most
  ``coupling.max_iterations`` passes: quasi-Newton on the inputs (coupling_scheme.py);
- ``explicit`` (a part cannot save its state): Gauss-Seidel, each part in turn with its inputs
  held at ``u + relaxation * (y - u)``, ``y`` the latest output feeding it, ``u`` the input's
  previous value (``coupling.relaxation`` = 1: no relaxation).

Outputs ``coupling.iterations`` (passes of the last coupled step) and ``coupling.mismatch``
(its largest relative disagreement between an output and the input it feeds). A part that
cannot step, or a step that does not converge, leaves every part at the doStep's start
(discard) with a message naming the part, the time, the coupling state and the fixes.
"""
import ctypes
import json
import math
import os
import sys

import numpy
from fmpy import calloc, free
from fmpy.fmi2 import FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, \
    fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, fmi2False, fmi2True
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

from .coupling_scheme import InterfaceNewton, NotConverged
from .slave_protocol import ERROR, INITIALIZATION, INSTANTIATED, STEPPING, TERMINATED, Shared, attach
from .slave_calls import SlaveCalls, guarded, step_refusal

#: The guess of a coupled step's inputs: the polynomial through this many past points and the current one.
EXTRAPOLATION_ORDER = 2


def _extrapolated(points, t):
    """Lagrange's polynomial through ``points`` ((time, values), the current one last) at ``t``."""
    guess = 0.0
    for i, (ti, ui) in enumerate(points):
        weight = 1.0
        for j, (tj, _) in enumerate(points):
            if j != i:
                weight *= (t - tj) / (ti - tj)
        guess = guess + weight * ui
    return numpy.array(guess, dtype=float)


class _Messages:
    """The parts' log messages since the last drain: (part, status, text). Kept apart from the
    slave so the parts' callbacks hold no reference back to it. Not through fmpy's logger proxy,
    which formats printf-style arguments but keeps one target per process (the host's own
    messages would arrive here): a third-party part's message arrives with its format unfilled
    (rom2fmu's parts send plain text)."""

    def __init__(self):
        self.items = []

    def callback(self, name):
        def log(component, instance, status, category, message):
            self.items.append((name, status, (message or b"").decode("utf-8", "replace")))
        return fmi2CallbackLoggerTYPE(log)


class PartFailure(Exception):
    """A part refused a call: which part, what, and its own words."""

    def __init__(self, part, call, said):
        super().__init__(f"{part}: {call}")
        self.part, self.call, self.said = part, call, said


class _Part:
    """One part FMU instance and the value references the coupling uses."""

    def __init__(self, spec, resources, messages, instance_name):
        self.name = spec["name"]
        self.can_interpolate = spec["can_interpolate"]
        self.messages = messages
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = messages.callback(self.name)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.fmu = FMU2Slave(guid=spec["guid"], unzipDirectory=os.path.join(resources, "parts", self.name),
                             modelIdentifier=spec["model_identifier"], instanceName=f"{instance_name}.{self.name}")
        self.alive = False
        self.call("fmi2Instantiate", lambda: self.fmu.instantiate(callbacks=self.callbacks, loggingOn=True))
        self.alive = True
        self.state = None  # the saved state the implicit scheme restores, updated in place

    def call(self, what, function, *args):
        try:
            return function(*args)
        except Exception as err:  # fmpy's FMICallException, or a library that does not load
            said = [text for part, status, text in self.messages.items if part == self.name and status >= 2]
            self.messages.items.clear()
            raise PartFailure(self.name, what, "; ".join(said) or str(err)) from None

    def save(self):
        if self.state is None:
            self.state = self.call("fmi2GetFMUstate", self.fmu.getFMUstate)
        else:  # FMI 2: a state given back is updated in place
            self.call("fmi2GetFMUstate", lambda: self.fmu.fmi2GetFMUstate(self.fmu.component, ctypes.byref(self.state)))

    def restore(self, state=None):
        self.call("fmi2SetFMUstate", lambda: self.fmu.setFMUstate(self.state if state is None else state))

    def free(self):
        if self.alive:
            self.alive = False
            try:
                if self.state is not None:
                    self.fmu.freeFMUstate(self.state)
                self.fmu.freeInstance()
            except Exception:
                pass  # freeing must not raise: the instance is gone either way


class _SavedState:
    """The coupling FMU's state: every part's saved state (freed with it) and the coupling's own."""

    def __init__(self, slave):
        self.parts = slave._parts
        self.part_states = [p.call("fmi2GetFMUstate", p.fmu.getFMUstate) for p in self.parts]
        self.values, self.time, self.t0, self.stop = slave._v.copy(), slave._time, slave._t0, slave._stop
        self.mode, self.u, self.y, self.scale = slave._mode, slave._u.copy(), slave._y.copy(), slave._scale.copy()
        self.past = [(t, u.copy()) for t, u in slave._past]
        self.jacobian = None if slave._newton.jacobian is None else slave._newton.jacobian.copy()

    def __del__(self):
        for part, state in zip(self.parts, self.part_states):
            if part.alive:
                try:
                    part.fmu.freeFMUstate(state)
                except Exception:
                    pass


class Rom2fmuCouplingSlave(SlaveCalls, Fmi2Slave):
    """One coupling FMU instance: its parts, their connections, the values of every variable."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        resources = self.resources or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        while sys.path.count(resources) > 1:  # pythonfmu 0.7 inserts it at every fmi2Instantiate
            sys.path.remove(resources)
        with open(os.path.join(resources, "coupling.json"), encoding="utf-8") as f:
            spec = json.load(f)
        self._scheme = spec["scheme"]
        variables = spec["variables"]
        n = self._n = len(variables)
        self._names = [v["name"] for v in variables]
        self._v = numpy.array([float(v["start"]) for v in variables])
        self._slope = numpy.full(n, math.nan)
        self._settable = numpy.zeros(n, dtype=numpy.int8)  # no inputs: the loader writes nothing directly
        self._invalid = numpy.zeros(n + 1, dtype=numpy.int8)
        self._own = {v["kind"].removeprefix("coupling_"): v["value_reference"] for v in variables
                     if v["kind"].startswith("coupling_")}
        self._forward = {v["value_reference"]: (v["part"], v["part_vr"], v["variability"]) for v in variables
                         if v["kind"] == "part_parameter"}
        self._minimum = {v["value_reference"]: v.get("minimum") for v in variables}
        outputs = [(v["value_reference"], v["part"], v["part_vr"]) for v in variables if v["kind"] == "part_output"]
        self._connections = [(c["from"], c["to"]) for c in spec["connections"]]
        self._connection_names = [c["name"] for c in spec["connections"]]
        self._nominal = numpy.array([c["nominal"] for c in spec["connections"]], dtype=float)
        self._t0 = self._time = 0.0
        self._stop = math.inf
        self._mode = INSTANTIATED
        self._changed = set()
        self._failure = None
        self._shared = Shared(n=n, values=self._v.ctypes.data, slopes=self._slope.ctypes.data,
                              settable=self._settable.ctypes.data, invalid=self._invalid.ctypes.data,
                              step_function=id(Rom2fmuCouplingSlave._plain_step), slave=id(self),
                              stop_time=math.inf, mode=INSTANTIATED, identity=spec["content_hash"].encode())
        loader = os.path.join(resources, os.pardir, "binaries", "linux64", spec["model_identifier"] + ".so")
        why_not = attach(self._shared, loader)
        if why_not is not None:
            raise RuntimeError(f"{self.instance_name}: the FMU's loader and slave do not match: {why_not}; "
                               f"export the FMU again")
        self._messages = _Messages()
        self._parts = []
        try:
            for part in spec["parts"]:
                self._parts.append(_Part(part, resources, self._messages, self.instance_name))
        except PartFailure as err:
            self.free_parts()
            raise RuntimeError(f"{self.instance_name}: part {err.part} could not be instantiated: {err.said}") from None
        # per part: its connected inputs (index into the coupled vector, vr) and its outputs to read
        m = len(self._connections)
        self._inputs_of = [[(k, to[1]) for k, (_, to) in enumerate(self._connections) if to[0] == i]
                           for i in range(len(self._parts))]
        self._sources_of = [[(k, src[1]) for k, (src, _) in enumerate(self._connections) if src[0] == i]
                            for i in range(len(self._parts))]
        self._reads = [([vr for vr, p, _ in outputs if p == i], [pvr for vr, p, pvr in outputs if p == i])
                       for i in range(len(self._parts))]
        self._newton = InterfaceNewton(m)
        self._u = numpy.zeros(m)  # the coupled inputs at the current time
        self._y = numpy.zeros(m)  # the outputs feeding them at the current time
        self._past = []  # (t, coupled inputs) at the last coupled steps' ends, the guess extrapolates them
        self._scale = self._nominal.copy()  # each coupled input's largest magnitude so far, at least its nominal
        self._progress = (0, math.nan)  # passes and mismatch of the coupled step under way
        self._shared.mode = INSTANTIATED

    # ---- the plumbing every call shares ------------------------------------------------------
    def _drain(self):
        """The parts' warnings as this FMU's, prefixed with the part's name."""
        for part, status, text in self._messages.items:
            if status == 1:
                self.log(f"{self.instance_name}: part {part}: {text}", Fmi2Status.warning)
        self._messages.items.clear()

    def _enter(self, mode):
        self._mode = self._shared.mode = mode

    def _each_part(self, what, function):
        """``function(part)`` for every part; a refusal names the part and puts this FMU in error."""
        try:
            for part in self._parts:
                function(part)
            self._drain()
            return True
        except PartFailure as err:
            self._enter(ERROR)
            return self._refuse(f"{what}: part {err.part} refused {err.call}: {err.said}")

    def free_parts(self):
        for part in self._parts:
            part.free()

    def __del__(self):
        self.free_parts()

    # ---- the FMI calls -------------------------------------------------------------------------
    @guarded(None)
    def enter_initialization_mode(self):
        if not self._in_mode("fmi2EnterInitializationMode", INSTANTIATED):
            return
        if not self._each_part("fmi2EnterInitializationMode", lambda p: (
                p.call("fmi2SetupExperiment", lambda: p.fmu.setupExperiment(startTime=self._t0)),
                p.call("fmi2EnterInitializationMode", p.fmu.enterInitializationMode))):
            return
        self._enter(INITIALIZATION)
        for vr in sorted(self._changed):
            self._set_part_parameter(vr, float(self._v[vr]))
        self._changed.clear()

    @guarded(None)
    def exit_initialization_mode(self):
        if not self._in_mode("fmi2ExitInitializationMode", INITIALIZATION):
            return
        if not self._each_part("fmi2ExitInitializationMode",
                               lambda p: p.call("fmi2ExitInitializationMode", p.fmu.exitInitializationMode)):
            return
        try:
            self._read_outputs()
        except PartFailure as err:
            self._enter(ERROR)
            self._refuse(f"fmi2ExitInitializationMode: part {err.part} refused {err.call}: {err.said}")
            return
        self._u[:] = self._y
        self._scale = numpy.maximum(numpy.abs(self._y), self._nominal)
        self._past = [(self._t0, self._u.copy())]
        self._v[self._own["iterations"]] = 0.0
        self._v[self._own["mismatch"]] = 0.0
        self._enter(STEPPING)

    @guarded(None)
    def terminate(self):
        if self._in_mode("fmi2Terminate", STEPPING):
            self._each_part("fmi2Terminate", lambda p: p.call("fmi2Terminate", p.fmu.terminate))
            self._enter(TERMINATED)

    @guarded(lambda vrs: [math.nan] * len(vrs))
    def get_real(self, vrs):
        """Without the loader only (the loader serves fmi2GetReal itself)."""
        if vrs and not 0 <= min(vrs) <= max(vrs) < self._n:
            self._refuse(f"fmi2GetReal: value reference not declared in {list(vrs)}")
            return [math.nan] * len(vrs)
        return self._v[list(vrs)].tolist()

    @guarded(None)
    def set_real(self, vrs, values):
        if not self._in_mode("fmi2SetReal", INSTANTIATED, INITIALIZATION, STEPPING):
            return
        for vr, value in zip(vrs, values):
            if not 0 <= vr < self._n:
                self._refuse(f"fmi2SetReal: value reference {vr % 2**32} is not declared")
            elif vr not in self._forward and vr not in (self._own["tolerance"], self._own["max_iterations"],
                                                        self._own["relaxation"], self._own["max_step"]):
                self._refuse(f"fmi2SetReal: {self._names[vr]} is an output and cannot be set")
            elif not (isinstance(value, (int, float)) and math.isfinite(value)):
                self._refuse(f"fmi2SetReal: {self._names[vr]}: {value!r} is not a finite number; value ignored")
            elif self._minimum[vr] is not None and value < self._minimum[vr]:
                self._refuse(f"fmi2SetReal: {self._names[vr]}: {value!r} is below its minimum "
                             f"{self._minimum[vr]!r}; value ignored")
            elif vr in self._forward:
                if self._mode == INSTANTIATED:  # the parts take it in initialization mode
                    self._v[vr] = value
                    self._changed.add(vr)
                elif self._set_part_parameter(vr, value):
                    self._v[vr] = value
            elif vr == self._own["relaxation"] and not 0.0 < value <= 1.0:
                self._refuse(f"fmi2SetReal: coupling.relaxation {value!r} must be in (0, 1]; value ignored")
            elif vr == self._own["max_step"] and value <= 0.0:
                self._refuse(f"fmi2SetReal: coupling.max_step {value!r} must be > 0; value ignored")
            else:
                self._v[vr] = value

    def _set_part_parameter(self, vr, value):
        index, part_vr, variability = self._forward[vr]
        part = self._parts[index]
        try:
            part.call("fmi2SetReal", lambda: part.fmu.setReal([part_vr], [value]))
        except PartFailure as err:
            return self._refuse(f"fmi2SetReal: {self._names[vr]} = {value!r}: part {err.part} refused it: {err.said}")
        self._drain()
        return True

    # ---- stepping ------------------------------------------------------------------------------
    @guarded(lambda current_time, step_size: False)
    def do_step(self, current_time, step_size):
        """pythonfmu's doStep: with the loader only when _plain_step declined (then ``_failure``
        says why), without it always."""
        failure, self._failure = self._failure, None
        if failure is None or failure[:2] != (current_time, step_size):
            if self._plain_step(current_time, step_size):
                return True
            failure, self._failure = self._failure, None
        return self._refuse(failure[2], failure[3])

    def _plain_step(self, current_time, step_size):
        """doStep: True when taken; False with ``_failure`` = (t, h, message, status) and every
        part as it was at ``current_time`` when not."""
        refusal = step_refusal(self._mode, self._time, self._stop, current_time, step_size)
        if refusal is not None:
            self._failure = (current_time, step_size, refusal, Fmi2Status.error)
            return False
        max_step = float(self._v[self._own["max_step"]])
        count = max(1, math.ceil(step_size / max_step * (1.0 - 1e-9)))
        h = step_size / count
        implicit = self._scheme == "implicit"
        start = None
        if implicit and count > 1:  # a single implicit step goes back to its parts' saved states
            try:
                start = _SavedState(self)
            except PartFailure as err:
                self._failure = (current_time, step_size, f"fmi2DoStep at t={current_time!r}: part {err.part} "
                                 f"refused {err.call}: {err.said}", Fmi2Status.discard)
                return False
        try:
            for k in range(count):
                (self._implicit_step if implicit else self._explicit_step)(current_time + k * h, h)
        except Exception as err:  # a part's refusal, no convergence, or anything unexpected: nothing escapes
            message, status = self._explain(err, current_time, step_size, h), Fmi2Status.discard
            if not implicit:  # the parts before the failing one have stepped and cannot go back
                self._enter(ERROR)
                message += (f"; explicitly coupled parts cannot go back to t={current_time!r}: the FMU is in the "
                            f"error state")
                status = Fmi2Status.error
            else:
                try:
                    if start is not None:
                        self._restore(start)
                    else:
                        for part in self._parts:
                            part.restore()
                except PartFailure as again:
                    self._enter(ERROR)
                    message += (f"; part {again.part} cannot go back to t={current_time!r} ({again.said}): the FMU "
                                f"is in the error state")
                    status = Fmi2Status.error
            self._messages.items.clear()
            self._failure = (current_time, step_size, message, status)
            return False
        self._drain()
        self._time = current_time + step_size
        return True

    def _explain(self, err, current_time, step_size, h):
        """The message of a step that failed: the part, the time, the coupling state, the fixes."""
        it, mismatch = self._progress
        where = f"fmi2DoStep at t={current_time!r}, h={step_size!r}"
        if h != step_size:
            where += f" (coupled steps of {h!r} s)"
        state = (f"{self._scheme} coupling, pass {it}" + (f", last mismatch {mismatch:.3g}" if it > 1 else "")
                 + f", tolerance {self._v[self._own['tolerance']]:g}")
        fixes = ("take a smaller step (coupling.max_step, or a smaller communication step)"
                 + ("" if self._scheme == "implicit" else
                    ", under-relax the exchanged inputs (coupling.relaxation < 1), couple implicitly (parts that can "
                    "save their state: rom2fmu couple --mode implicit)")
                 + ", or merge rom2fmu parts into one network (rom2fmu couple --mode monolithic)")
        if isinstance(err, PartFailure):
            return f"{where}: part {err.part} could not take its step ({err.call}: {err.said}); {state}; {fixes}"
        if not isinstance(err, NotConverged):
            return f"{where}: the coupling failed unexpectedly ({type(err).__name__}: {err}); {state}; {fixes}"
        return (f"{where}: the implicit coupling did not converge in {err.iterations} passes (largest relative "
                f"mismatch {err.mismatch:.3g}, at {self._connection_names[err.worst]}; tolerance "
                f"{self._v[self._own['tolerance']]:g}); raise coupling.max_iterations, {fixes}")

    def _step_part(self, i, t, h, u, ramp):
        """Part ``i`` over [t, t + h] with its connected inputs driven towards ``u``: ramps from
        their values at t where ``ramp`` and the part interpolates inputs, else held at ``u``.
        Returns {coupled index: value} of the outputs it feeds, at t + h."""
        part, inputs = self._parts[i], self._inputs_of[i]
        if inputs:
            ks, vrs = [k for k, _ in inputs], [vr for _, vr in inputs]
            if ramp and part.can_interpolate:
                part.call("fmi2SetReal", lambda: part.fmu.setReal(vrs, self._u[ks].tolist()))
                slopes = ((u[ks] - self._u[ks]) / h).tolist()
                part.call("fmi2SetRealInputDerivatives",
                          lambda: part.fmu.setRealInputDerivatives(vrs, [1] * len(vrs), slopes))
            else:
                part.call("fmi2SetReal", lambda: part.fmu.setReal(vrs, u[ks].tolist()))
        part.call("fmi2DoStep", lambda: part.fmu.doStep(t, h, fmi2False if ramp else fmi2True))
        sources = self._sources_of[i]
        if not sources:
            return {}
        values = part.call("fmi2GetReal", lambda: part.fmu.getReal([vr for _, vr in sources]))
        return {k: value for (k, _), value in zip(sources, values)}

    def _implicit_step(self, t, h):
        """Quasi-Newton on the coupled inputs, every pass from the parts' saved states (Jacobi: all
        parts with the same guess)."""
        for part in self._parts:
            part.save()
        passes = [0]

        def evaluate(u):
            if passes[0]:
                for part in self._parts:
                    part.restore()
            passes[0] += 1
            self._progress = (passes[0], self._progress[1])
            y = numpy.empty_like(u)
            for i in range(len(self._parts)):
                for k, value in self._step_part(i, t, h, u, ramp=True).items():
                    y[k] = value
            self._progress = (passes[0], float(numpy.max(numpy.abs((y - u) / self._scale), initial=0.0)))
            return y

        guess = _extrapolated(self._past, t + h)
        self._progress = (0, math.nan)
        u, y, count, mismatch = self._newton.solve(evaluate, guess, self._scale,
                                                   float(self._v[self._own["tolerance"]]),
                                                   int(self._v[self._own["max_iterations"]]))
        self._accept(u, t + h, count, mismatch)

    def _explicit_step(self, t, h):
        """Gauss-Seidel: each part in turn, its inputs held at the relaxed latest outputs."""
        omega = float(self._v[self._own["relaxation"]])
        u, y = self._u.copy(), self._y.copy()
        self._progress = (1, math.nan)
        for i in range(len(self._parts)):
            for k, _ in self._inputs_of[i]:
                u[k] = self._u[k] + omega * (y[k] - self._u[k])
            for k, value in self._step_part(i, t, h, u, ramp=False).items():
                y[k] = value
        self._accept(u, t + h, 1, float(numpy.max(numpy.abs((y - u) / self._scale), initial=0.0)))

    def _accept(self, u, t_end, passes, mismatch):
        self._u[:] = u
        self._past = self._past[-EXTRAPOLATION_ORDER:] + [(t_end, self._u.copy())]
        self._read_outputs()
        numpy.maximum(self._scale, numpy.abs(self._y), out=self._scale)
        self._v[self._own["iterations"]] = passes
        self._v[self._own["mismatch"]] = mismatch

    def _read_outputs(self):
        for i, part in enumerate(self._parts):
            mine, theirs = self._reads[i]
            if mine:
                self._v[mine] = part.call("fmi2GetReal", part.fmu.getReal, theirs)
        for k, ((a, a_vr), _) in enumerate(self._connections):
            part = self._parts[a]
            self._y[k] = part.call("fmi2GetReal", part.fmu.getReal, [a_vr])[0]

    # ---- full state ------------------------------------------------------------------------------
    @guarded(None)
    def _get_fmu_state(self):
        try:
            return _SavedState(self)
        except PartFailure as err:
            self._refuse(f"fmi2GetFMUstate: part {err.part} refused {err.call}: {err.said}")
            return None

    @guarded(None)
    def _set_fmu_state(self, state):
        if not isinstance(state, _SavedState) or state.parts is not self._parts:
            self._refuse("fmi2SetFMUstate: not a state of this FMU instance; refused")
            return
        try:
            self._restore(state)
        except PartFailure as err:
            self._enter(ERROR)
            self._refuse(f"fmi2SetFMUstate: part {err.part} refused {err.call}: {err.said}")

    def _restore(self, state):
        for part, part_state in zip(self._parts, state.part_states):
            part.restore(part_state)
        self._v[:] = state.values
        self._time, self._t0, self._stop = state.time, state.t0, state.stop
        self._u[:], self._y[:], self._scale[:] = state.u, state.y, state.scale
        self._past = [(t, u.copy()) for t, u in state.past]
        self._newton.jacobian = None if state.jacobian is None else state.jacobian.copy()
        self._enter(state.mode)

    @staticmethod
    def _fmu_state_to_bytes(state):
        return b""  # canSerializeFMUstate="false": the parts' states stay in their processes' memory

    @staticmethod
    def _fmu_state_from_bytes(data):
        return None
