"""Co-simulation masters of a closed loop: a heart FMU, a network FMU and outlet FMUs stepped
through fmpy's ``FMU2Slave`` at a communication step, Gauss-Seidel, explicit or implicit.

    gauss_seidel("heart.fmu", "net.fmu", t_end=8.0)                  # explicit
    gauss_seidel("heart.fmu", "net.fmu", t_end=8.0, implicit=True)   # each step iterated to agreement

The connections are the ones ``rom2fmu.fmu.couple`` writes into a coupled FMU:
``heart.Q_ao -> network.Q_in``, ``network.P_in -> heart.P_ao`` and, per external outlet CAP,
``network.Q_<CAP> -> CAP.Q_in``, ``CAP.P_in -> network.P_<CAP>``.
"""
from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from rom2fmu.errors import InputError
from rom2fmu.fmu.couple import HEART, NETWORK
from rom2fmu.progress import Progress


@dataclass
class LoopResult:
    """Values at every communication point (t = 0, h, 2h, ...): ``time`` [s] and
    ``values[<component>.<output>]`` in the FMUs' units (CGS), plus the wall time [s] of the stepping
    and the mean number of heart + network passes per step (1 for explicit coupling)."""

    time: np.ndarray
    values: dict[str, np.ndarray]
    wall_time: float
    passes_per_step: float = 1.0


class _Unit:
    """One FMU instance driven through fmpy's low-level FMI 2 API."""

    def __init__(self, name: str, path: Path, parameters: dict[str, float], work: Path) -> None:
        self.name, self.path = name, path
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzipped = extract(str(path), unzipdir=str(work / name))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if "input_extrapolation" in self.vr:
            # explicit coupling gives each input once per step and means it to be held (it is the
            # other unit's value at the step's end), implicit coupling gives derivatives: no
            # extrapolation, which is for masters that sample a signal at the step's start
            self.fmu.setReal([self.vr["input_extrapolation"]], [0.0])
        for key, value in parameters.items():
            if key not in self.vr:
                raise InputError(f"{path}: {key}: the {name} FMU has no such parameter; "
                                 f"`rom2fmu info {path}` lists its variables")
            self.fmu.setReal([self.vr[key]], [float(value)])
        try:
            self.fmu.exitInitializationMode()
        except FMICallException as err:
            self.fmu.freeInstance()
            given = ", ".join(f"{k} = {v:g}" for k, v in parameters.items()) or "its defaults"
            raise InputError(f"{path}: {given}: the {name} FMU refused to initialise ({err}); "
                             f"its log above says why; change those values") from None
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self._out_vrs = [self.vr[n] for n in self.outputs]

    def read(self) -> list[float]:
        return self.fmu.getReal(self._out_vrs)

    def get(self, name: str) -> float:
        return self.fmu.getReal([self.vr[name]])[0]

    def set(self, name: str, value: float, slope: float | None = None) -> None:
        self.fmu.setReal([self.vr[name]], [value])
        if slope is not None:
            self.fmu.setRealInputDerivatives([self.vr[name]], [1], [slope])

    def step(self, t: float, h: float, coupling: str) -> None:
        """doStep, or an InputError naming this part, the time, the coupling state and the fixes."""
        try:
            self.fmu.doStep(t, h)
        except FMICallException:
            raise InputError(f"{self.path}: closed loop at t={t:.4f} s: the {self.name} FMU could not take the "
                             f"{h * 1e3:g} ms step ({coupling}; its log above says why); take a smaller step, "
                             f"couple implicitly (implicit=True) or solve the loop as one network "
                             f"(rom2fmu.fmu.couple.couple(..., mode='monolithic'))") from None

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


class _Loop:
    """The connected units and the coupling values carried from step to step."""

    def __init__(self, units: list[_Unit], tolerance: float, max_iterations: int) -> None:
        self.heart, self.net, self.outlets = units[0], units[1], units[2:]
        self.tolerance, self.max_iterations = tolerance, max_iterations
        self.p_ao = self.net.get("P_in")  # aortic pressure at the step's start [dyn/cm2]
        self.q_ao = self.heart.get("Q_ao")  # aortic flow at the step's start [mL/s]
        self.p_last = self.p_ao  # the aortic pressure a step before
        self.slope = -10.0  # d(mismatch)/d(guess) before any secant: a cautious first move
        self.passes = 0
        for o in self.outlets:
            self.net.set(f"P_{o.name}", o.get("P_in"))

    def explicit(self, t: float, h: float) -> None:
        """The heart with the network's last inlet pressure, then the network with the heart's new
        aortic flow; inputs held over the step."""
        self.heart.set("P_ao", self.p_ao)
        self.heart.step(t, h, "explicit Gauss-Seidel")
        self.net.set("Q_in", self.heart.get("Q_ao"))
        self.net.step(t, h, "explicit Gauss-Seidel, after the heart")
        self.p_ao = self.net.get("P_in")
        self.passes += 1

    def implicit(self, t: float, h: float) -> None:
        """The step repeated from saved states until the aortic pressure given to the heart at the
        step's end and the one the network returns agree within ``tolerance``; inputs ramp from
        the step's start (input derivatives); Newton on the scalar mismatch with the last secant's
        slope (it changes slowly from step to step: most steps need one correction)."""
        heart, net = self.heart, self.net
        guess = 2.0 * self.p_ao - self.p_last  # linear extrapolation
        saved = heart.fmu.getFMUstate(), net.fmu.getFMUstate()
        previous = None
        for it in range(self.max_iterations):
            state = f"implicit Gauss-Seidel, pass {it + 1}" + (f", last mismatch {previous[1]:.3g} dyn/cm2"
                                                               if previous else "")
            heart.set("P_ao", self.p_ao, (guess - self.p_ao) / h)
            heart.step(t, h, state)
            q_new = heart.get("Q_ao")
            net.set("Q_in", self.q_ao, (q_new - self.q_ao) / h)
            net.step(t, h, state)
            p_new = net.get("P_in")
            self.passes += 1
            mismatch = p_new - guess
            if abs(mismatch) <= self.tolerance:
                break
            if it == self.max_iterations - 1:
                raise InputError(f"{net.path}: closed loop at t={t:.4f} s: the implicit coupling did not converge "
                                 f"in {self.max_iterations} passes (aortic pressure mismatch {mismatch:.3g} dyn/cm2, "
                                 f"tolerance {self.tolerance:g}); take a smaller step or solve the loop as one "
                                 f"network (rom2fmu.fmu.couple.couple(..., mode='monolithic'))")
            if previous is not None and previous[1] != mismatch:
                self.slope = (mismatch - previous[1]) / (guess - previous[0])
            previous, guess = (guess, mismatch), guess - mismatch / self.slope
            heart.fmu.setFMUstate(saved[0])
            net.fmu.setFMUstate(saved[1])
        heart.fmu.freeFMUstate(saved[0])
        net.fmu.freeFMUstate(saved[1])
        self.p_last, self.p_ao, self.q_ao = self.p_ao, p_new, q_new

    def outlets_follow(self, t: float, h: float) -> None:
        """Each outlet with the network's new outlet flow; its pressure held for the network's next step."""
        for o in self.outlets:
            o.set("Q_in", self.net.get(f"Q_{o.name}"))
            o.step(t, h, "explicit, after the network")
            self.net.set(f"P_{o.name}", o.get("P_in"))


def gauss_seidel(heart_fmu: str | os.PathLike[str], network_fmu: str | os.PathLike[str], *, t_end: float,
                 step: float = 1e-3, outlets: dict[str, str | os.PathLike[str]] | None = None,
                 parameters: dict[str, dict[str, float]] | None = None, implicit: bool = False,
                 tolerance: float = 0.1, max_iterations: int = 30,
                 progress: Progress | None = None) -> LoopResult:
    """Run the closed loop with fmpy's ``FMU2Slave``, Gauss-Seidel at communication step ``step`` [s].

    Explicit (default): per step the heart advances with the network's last ``P_in`` as
    ``P_ao``, then the network with the heart's new ``Q_ao`` as ``Q_in``; inputs held over a step.
    Stable while the network's inlet is not much stiffer than the heart's port (the step times
    the network's inlet elastance below the heart's root resistance); the built-in bifurcation is.

    ``implicit=True``: every step is repeated (the FMUs' saved state restored) until the
    aortic pressure the heart was given at the step's end and the one the network returns
    agree within ``tolerance`` [dyn/cm2], at most ``max_iterations`` passes; the guesses follow
    the secant method on that scalar mismatch, and inputs ramp linearly from their values at
    the step's start (input derivatives). Stable for any network; converged, it is the
    monolithic model's discretisation (generalized-alpha evaluates inputs between the step's
    ends, where the ramps are exact).

    External outlets (``outlets``: cap -> outlet FMU) follow the network in each step with the
    network's new outlet flow, their pressure held for the network's next step.
    ``parameters``: component name (heart, network, or an outlet's cap) -> {FMU variable: value}.
    A part that cannot step, or an implicit step that does not converge, is an InputError naming
    the part, the time, the coupling state and the fixes.
    """
    progress = progress or Progress.silent()
    parameters = parameters or {}
    steps = int(round(t_end / step))
    with tempfile.TemporaryDirectory(prefix="rom2fmu_loop_") as tmp:
        units: list[_Unit] = []
        try:
            for name, path in [(HEART, heart_fmu), (NETWORK, network_fmu)] + list((outlets or {}).items()):
                units.append(_Unit(name, Path(path), parameters.get(name, {}), Path(tmp)))
            loop = _Loop(units, tolerance, max_iterations)
            names = [f"{u.name}.{n}" for u in units for n in u.outputs]
            rows = np.empty((steps + 1, len(names)))
            rows[0] = [x for u in units for x in u.read()]
            progress.stage(f"closed loop: {steps} communication steps of {step * 1e3:g} ms")
            start = time.perf_counter()
            for k in range(steps):
                (loop.implicit if implicit else loop.explicit)(k * step, step)
                loop.outlets_follow(k * step, step)
                rows[k + 1] = [x for u in units for x in u.read()]
                progress.update((k + 1) / steps)
            wall = time.perf_counter() - start
            progress.done()
        finally:
            for u in units:
                u.close()
    return LoopResult(step * np.arange(steps + 1), {n: rows[:, i] for i, n in enumerate(names)}, wall,
                      loop.passes / max(steps, 1))
