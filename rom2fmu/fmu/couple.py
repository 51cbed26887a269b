"""One FMU for a closed loop: ``rom2fmu couple heart.fmu net.fmu -o loop.fmu``.

Built with fmpy's container FMU (``fmpy.container_fmu``): the two FMUs travel unchanged in
``resources/``, fmpy's prebuilt container binary instantiates and steps them, and
``resources/container.json`` lists the connections

    heart.Q_ao -> network.Q_in        network.P_in -> heart.P_ao

plus, for a network exported with ``--outlets external``, one outlet FMU per outlet
(``--outlet CAP=out.fmu``): ``network.Q_<cap> -> CAP.Q_in``, ``CAP.P_in -> network.P_<cap>``.

The container steps its components one after another with its fixed internal step (the
communication step of the loop, ``step`` [s]; default 1 ms) and copies connected values
between them, so its accuracy is that of a co-simulation at that step (docs/closed-loop.md).
It exposes every output of every component as ``<component>.<name>`` (``network.P_<cap>``,
``heart.P_lv``...) and every parameter likewise (``heart.LV.Emax``, ``network.RCR_1.Rp``, ``RCR_1.Q_init``).
"""
from __future__ import annotations

import copy
import os
import shutil
import tempfile
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.container_fmu import Configuration
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Connection
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable, Unknown

from rom2fmu.atomic import atomic_path
from rom2fmu.errors import InputError
from rom2fmu.progress import Progress

HEART, NETWORK = "heart", "network"


def _component(name: str, path: Path) -> Component:
    if not path.is_file():
        raise InputError(f"{path}: {name} FMU: file not found; give the path of an .fmu file")
    try:
        md = read_model_description(str(path))
    except Exception as err:  # not a zip, no modelDescription.xml...
        raise InputError(f"{path}: modelDescription.xml: cannot read it ({err}); give an FMU written by rom2fmu")
    if md.fmiMajorVersion != 2 or md.coSimulation is None:
        raise InputError(f"{path}: fmiVersion: {name} must be an FMI 2.0 co-simulation FMU")
    return Component(name, path, md)


def _variable(component: Component, name: str, causality: str) -> ModelVariable:
    for var in component.modelDescription.modelVariables:
        if var.name == name:
            if var.causality != causality:
                break
            # the container's connection table wants the FMI 3 type name, also for FMI 2 components
            typed = copy.copy(var)
            typed.type = "Float64"
            return typed
    raise InputError(f"{component.filename}: {name}: the {component.name} FMU has no {causality} called "
                     f"{name}; export it with rom2fmu (heart: input P_ao, output Q_ao; network: input Q_in, "
                     f"output P_in; outlets: input Q_in, output P_in)")


def couple(heart_fmu: str | os.PathLike[str], network_fmu: str | os.PathLike[str],
           output: str | os.PathLike[str], *, outlets: dict[str, str | os.PathLike[str]] | None = None,
           step: float = 1e-3, stop_time: float | None = None, progress: Progress | None = None) -> Path:
    """Write the container FMU of the heart, the network and optional outlet FMUs to ``output``."""
    progress = progress or Progress.silent()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. loop.fmu")
    if not step > 0.0:
        raise InputError(f"{output}: --step: {step} must be > 0; give the communication step in s, e.g. 0.001")
    heart = _component(HEART, Path(heart_fmu))
    network = _component(NETWORK, Path(network_fmu))
    components = [heart, network]
    pairs = [(heart, "Q_ao", network, "Q_in"), (network, "P_in", heart, "P_ao")]
    for cap, path in (outlets or {}).items():
        outlet = _component(cap, Path(path))
        components.append(outlet)
        pairs += [(network, f"Q_{cap}", outlet, "Q_in"), (outlet, "P_in", network, f"P_{cap}")]
    connections = [Connection(a, [_variable(a, out, "output")], b, [_variable(b, inp, "input")])
                   for a, out, b, inp in pairs]
    connected_inputs = {(b.name, inp) for _, _, b, inp in pairs}
    open_inputs = [f"{c.name}.{v.name}" for c in components for v in c.modelDescription.modelVariables
                   if v.causality == "input" and (c.name, v.name) not in connected_inputs]
    if open_inputs:
        raise InputError(f"{network.filename}: inputs {', '.join(open_inputs)} are not connected; "
                         f"give an outlet FMU for each external outlet (--outlet CAP=out.fmu)")

    period = None
    if heart.modelDescription.defaultExperiment is not None:
        period = heart.modelDescription.defaultExperiment.stopTime
    md = ModelDescription(fmiVersion="2.0", modelName=output.stem, description=(
        f"closed loop: {', '.join(f'{c.name} ({Path(c.filename).name})' for c in components)}; "
        f"communication step {step} s; generated by rom2fmu couple"),
        generationTool="rom2fmu couple", instantiationToken=str(uuid.uuid4()),
        coSimulation=CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=step,
                                  canHandleVariableCommunicationStepSize=True),
        defaultExperiment=DefaultExperiment(startTime="0.0", stopTime=repr(float(stop_time or period or 10.0)),
                                            stepSize=repr(step)))
    md.modelVariables.append(ModelVariable(name="time", type="Real", causality="independent",
                                           variability="continuous", valueReference=0))
    mappings: dict[ModelVariable, list[tuple[Component, ModelVariable]]] = {}
    for comp in components:
        for var in comp.modelDescription.modelVariables:
            exposed = var.causality in ("output", "parameter")
            if not exposed:
                continue
            is_output = var.causality == "output"
            # the container writes every start value into its component at instantiation, which an
            # output refuses: outputs get none (initial calculated), parameters their component's
            mine = ModelVariable(name=f"{comp.name}.{var.name}", type="Real", causality=var.causality,
                                 variability=var.variability, initial="calculated" if is_output else var.initial,
                                 description=var.description, valueReference=len(md.modelVariables))
            mine.start = None if is_output else var.start
            md.modelVariables.append(mine)
            mappings[mine] = [(comp, var)]
            if var.causality == "output":
                md.outputs.append(Unknown(index=len(md.modelVariables) - 1, variable=mine, dependencies=[]))
                md.initialUnknowns.append(Unknown(index=len(md.modelVariables) - 1, variable=mine, dependencies=[]))
    config = Configuration(parallelDoStep=False, modelDescription=md, components=components,
                           connections=connections, variableMappings=mappings)
    progress.stage(f"writing {output}")
    with atomic_path(output) as tmp, tempfile.TemporaryDirectory(prefix=".rom2fmu_couple_", dir=output.parent) as work:
        # the container unpacks each FMU under its file name: name the copies after the
        # components, so one outlet FMU can serve several outlets
        for comp in components:
            copied = Path(work) / "fmus" / f"{comp.name}.fmu"
            copied.parent.mkdir(exist_ok=True)
            shutil.copyfile(comp.filename, copied)
            comp.filename = copied
        (Path(work) / "unzipped").mkdir()
        create_container_fmu(config, Path(work) / "unzipped", Path(tmp))
    progress.done()
    return output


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
        self.name = name
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        unzipped = extract(str(path), unzipdir=str(work / name))
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for key, value in parameters.items():
            if key not in self.vr:
                raise InputError(f"{path}: {key}: the {name} FMU has no such parameter; see `rom2fmu inspect {path}`")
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

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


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
    agree within ``tolerance`` [dyn/cm2]; the guesses follow the secant method on that scalar
    mismatch (its last slope carried to the next step), and inputs ramp linearly from their values at the step's start (input
    derivatives). Stable for any network; converged, it is the monolithic model's discretisation
    (generalized-alpha evaluates inputs between the step's ends, where the ramps are exact).

    External outlets (``outlets``: cap -> outlet FMU) follow the network in each step with the
    network's new outlet flow, their pressure held for the network's next step.
    ``parameters``: component name (heart, network, or an outlet's cap) -> {FMU variable: value}.
    """
    progress = progress or Progress.silent()
    parameters = parameters or {}
    outlets = outlets or {}
    steps = int(round(t_end / step))
    with tempfile.TemporaryDirectory(prefix="rom2fmu_loop_") as tmp:
        work = Path(tmp)
        units: list[_Unit] = []
        try:
            for name, path in [(HEART, heart_fmu), (NETWORK, network_fmu)] + list(outlets.items()):
                units.append(_Unit(name, Path(path), parameters.get(name, {}), work))
            heart, net, outs = units[0], units[1], units[2:]
            h_set, h_get = heart.vr["P_ao"], heart.vr["Q_ao"]
            n_q, n_p = net.vr["Q_in"], net.vr["P_in"]
            links = [(o, net.vr[f"Q_{o.name}"], net.vr[f"P_{o.name}"], o.vr["Q_in"], o.vr["P_in"]) for o in outs]
            names = [f"{u.name}.{n}" for u in units for n in u.outputs]
            rows = np.empty((steps + 1, len(names)))
            rows[0] = [x for u in units for x in u.read()]
            p_ao = net.fmu.getReal([n_p])[0]
            q_ao = heart.fmu.getReal([h_get])[0]
            p_last = p_ao
            for o, q_cap, p_cap, o_q, o_p in links:
                net.fmu.setReal([p_cap], o.fmu.getReal([o_p]))
            progress.stage(f"closed loop: {steps} communication steps of {step * 1e3:g} ms")
            passes = 0
            slope = -10.0  # d(mismatch)/d(guess) before any secant: a cautious first move
            start = time.perf_counter()
            for k in range(steps):
                t = k * step
                if not implicit:
                    heart.fmu.setReal([h_set], [p_ao])
                    heart.fmu.doStep(t, step)
                    net.fmu.setReal([n_q], heart.fmu.getReal([h_get]))
                    net.fmu.doStep(t, step)
                    p_ao = net.fmu.getReal([n_p])[0]
                    passes += 1
                else:
                    guess = 2.0 * p_ao - p_last  # linear extrapolation
                    saved = heart.fmu.getFMUstate(), net.fmu.getFMUstate()
                    previous = None
                    for it in range(max_iterations):
                        heart.fmu.setReal([h_set], [p_ao])
                        heart.fmu.setRealInputDerivatives([h_set], [1], [(guess - p_ao) / step])
                        heart.fmu.doStep(t, step)
                        q_new = heart.fmu.getReal([h_get])[0]
                        net.fmu.setReal([n_q], [q_ao])
                        net.fmu.setRealInputDerivatives([n_q], [1], [(q_new - q_ao) / step])
                        net.fmu.doStep(t, step)
                        p_new = net.fmu.getReal([n_p])[0]
                        passes += 1
                        mismatch = p_new - guess
                        if abs(mismatch) <= tolerance or it == max_iterations - 1:
                            break
                        if previous is not None and previous[1] != mismatch:
                            slope = (mismatch - previous[1]) / (guess - previous[0])
                        # Newton on the mismatch with the slope of the last secant (it changes
                        # slowly from step to step): most steps need one correction
                        following = guess - mismatch / slope
                        previous = guess, mismatch
                        guess = following
                        heart.fmu.setFMUstate(saved[0])
                        net.fmu.setFMUstate(saved[1])
                    if abs(mismatch) > tolerance:
                        raise InputError(f"{network_fmu}: closed loop at t={t:.4f} s: the implicit coupling did not "
                                         f"converge in {max_iterations} passes (aortic pressure mismatch "
                                         f"{mismatch:.3g} dyn/cm2); take a smaller --step")
                    heart.fmu.freeFMUstate(saved[0])
                    net.fmu.freeFMUstate(saved[1])
                    p_last, p_ao, q_ao = p_ao, p_new, q_new
                for o, q_cap, p_cap, o_q, o_p in links:
                    o.fmu.setReal([o_q], net.fmu.getReal([q_cap]))
                    o.fmu.doStep(t, step)
                    net.fmu.setReal([p_cap], o.fmu.getReal([o_p]))
                rows[k + 1] = [x for u in units for x in u.read()]
                progress.update((k + 1) / steps)
            wall = time.perf_counter() - start
            progress.done()
        finally:
            for u in units:
                u.close()
    return LoopResult(step * np.arange(steps + 1), {n: rows[:, i] for i, n in enumerate(names)}, wall,
                      passes / max(steps, 1))
