"""Drive a network FMU from fmpy with the network's own inflow as the input signal.

Two facts of fmpy 0.3.32 shape this module (both reproduced here):

- ``simulate_fmu(..., set_input_derivatives=True)`` fails for any FMU with other than nine
  continuous inputs ("Can only assign sequence of same size": its derivative buffer has a fixed
  length of 9). ``simulate`` below sizes the buffer to the inputs.
- At a communication point that falls exactly on a sample of the input signal, fmpy's
  derivative is the slope of the segment *before* the sample, unless the sample is repeated
  (an "event"), in which case it takes the segment after it; at or before the first sample it
  is zero. ``inflow_signal`` therefore repeats every sample and starts one sample before t = 0
  (the end of the previous period), so the slope applied over a step is that of the step.
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
from dataclasses import dataclass, field
from typing import Any, Iterator

import fmpy
import fmpy.simulation
import numpy as np
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)


def input_signal(times: list[float] | np.ndarray, columns: dict[str, np.ndarray | list[float]],
                 before: dict[str, float] | None = None) -> np.ndarray:
    """Samples of inputs as an fmpy input signal: every sample repeated, plus one sample one
    interval before the first (``before``, default: the first segment extended backwards)."""
    t = np.asarray(times, dtype=float)
    t = np.concatenate([[2 * t[0] - t[1]], t])
    signal = np.zeros(2 * len(t), dtype=[("time", float)] + [(name, float) for name in columns])
    signal["time"] = np.repeat(t, 2)
    for name, values in columns.items():
        v = np.asarray(values, dtype=float)
        first = (before or {}).get(name, 2 * v[0] - v[1])
        signal[name] = np.repeat(np.concatenate([[first], v]), 2)
    return signal


def inflow_signal(times: list[float] | np.ndarray, values: list[float] | np.ndarray, cycles: int,
                  name: str = "Q_in", step: float | None = None) -> np.ndarray:
    """A periodic table repeated over ``cycles`` periods as fmpy input (see ``input_signal``);
    the sample before t = 0 is the end of the previous period.

    fmpy ends a communication step at every repeated sample, so a table whose samples are not
    on the communication grid would cut steps short; ``step`` resamples the table on a grid of
    that step first (exact where the table's samples lie on that grid, as in the built-in and
    rom2fmu-built networks, else linear between the grid points).
    """
    times, values = np.asarray(times, dtype=float), np.asarray(values, dtype=float)
    period = times[-1] - times[0]
    if step is not None:
        n = max(1, int(round(period / step)))
        grid = times[0] + period * np.arange(n + 1) / n
        values, times = np.interp(grid, times, values), grid
    t = np.concatenate([times[:-1] + k * period for k in range(cycles)] + [times[-1:] + (cycles - 1) * period])
    v = np.concatenate([values[:-1]] * cycles + [values[-1:]])
    signal = input_signal(t, {name: v}, before={name: float(values[-2])})
    signal["time"][:2] = times[-2] - period
    return signal


@contextlib.contextmanager
def _sized_derivative_buffers() -> Iterator[None]:
    original = fmpy.simulation.Input.__init__

    def init(self: Any, *args: Any, **kwargs: Any) -> None:
        original(self, *args, **kwargs)
        self.continuous = [c._replace(derivatives=(ctypes.c_double * len(c.vrs))())
                           for c in getattr(self, "continuous", [])]

    fmpy.simulation.Input.__init__ = init
    try:
        yield
    finally:
        fmpy.simulation.Input.__init__ = original


def simulate(fmu: str | os.PathLike[str], signal: np.ndarray | None, stop_time: float, step: float,
             **kwargs: Any) -> np.ndarray:
    """``fmpy.simulate_fmu`` with communication step ``step`` and input derivatives set."""
    with _sized_derivative_buffers():
        return fmpy.simulate_fmu(str(fmu), stop_time=stop_time, output_interval=step, input=signal,
                                 set_input_derivatives=signal is not None, **kwargs)


@dataclass
class Slave:
    """One instance of an FMU driven call by call (fmpy's FMU2Slave), variables by name.

    ``messages`` collects ``(status, text)`` of everything the FMU logs.
    """

    fmu: FMU2Slave
    vr: dict[str, int]
    unzipdir: str
    messages: list[tuple[int, str]] = field(default_factory=list)
    _callbacks: Any = None
    _owns_unzipdir: bool = False

    def set(self, **values: float) -> None:
        names = list(values)
        self.fmu.setReal([self.vr[n] for n in names], [float(values[n]) for n in names])

    def set_derivative(self, name: str, value: float) -> None:
        self.fmu.setRealInputDerivatives([self.vr[name]], [1], [float(value)])

    def get(self, names: list[str]) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def initialize(self, start_time: float = 0.0, **parameters: float) -> None:
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        if parameters:
            self.set(**parameters)
        self.fmu.exitInitializationMode()

    def free(self) -> None:
        """Terminate, free the instance and remove the extracted FMU if ``open_slave`` made it."""
        self.fmu.terminate()
        self.fmu.freeInstance()
        if self._owns_unzipdir:
            shutil.rmtree(self.unzipdir, ignore_errors=True)


def open_slave(fmu: str | os.PathLike[str], unzipdir: str | None = None, instance_name: str = "rom2fmu",
               logging: bool = False) -> Slave:
    """Instantiate an FMU (extracting it unless ``unzipdir`` is given); not yet initialised."""
    md = fmpy.read_model_description(str(fmu))
    owns = unzipdir is None
    unzipdir = unzipdir or fmpy.extract(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName=instance_name)
    result = Slave(slave, {v.name: v.valueReference for v in md.modelVariables}, unzipdir, _owns_unzipdir=owns)

    def log(env: Any, name: bytes, status: int, category: bytes, message: bytes) -> None:
        result.messages.append((status, message.decode("utf-8", "replace")))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(log)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    result._callbacks = (callbacks, log)  # keep the ctypes callbacks alive as long as the slave
    slave.instantiate(callbacks=callbacks, loggingOn=logging)
    return result
