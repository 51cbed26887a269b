"""One FMU for a closed loop: ``rom2fmu couple heart.fmu net.fmu -o loop.fmu``.

``couple`` writes the monolithic FMU (``rom2fmu.fmu.monolithic``: the parts merged into one
network) where every part is rom2fmu's, else the coupling FMU (``rom2fmu.fmu.coupling_fmu``:
the parts coupled implicitly inside its doStep, or explicitly where a part cannot save its
state); ``mode="explicit"`` writes ``container_fmu``'s. The container is
built with fmpy's container FMU (``fmpy.container_fmu``): the two FMUs travel unchanged in
``resources/``, fmpy's prebuilt container binary instantiates and steps them, and
``resources/container.json`` lists the connections

    heart.Q_ao -> network.Q_in        network.P_in -> heart.P_ao

plus, for a network exported with ``--outlets external``, one outlet FMU per outlet
(``--outlet CAP=out.fmu``): ``network.Q_<cap> -> CAP.Q_in``, ``CAP.P_in -> network.P_<cap>``.

The container steps its components one after another with its fixed internal step (the
communication step of the loop, ``step`` [s]; default 1 ms) and copies connected values
between them, so its accuracy is that of a co-simulation at that step (docs/closed-loop.md).
It refuses a communication step that is not a multiple of ``step``, so it declares
``canHandleVariableCommunicationStepSize="false"``; it carries the container binary only for
the platforms every component has, and the components' units.
It exposes every output of every component as ``<component>.<name>`` (``network.P_<cap>``,
``heart.P_lv``...) and every parameter likewise (``heart.LV.Emax``, ``network.RCR_1.Rp``, ``RCR_1.Q_init``).
"""
from __future__ import annotations

import copy
import logging
import os
import shutil
import tempfile
import uuid
import zipfile
from pathlib import Path

from fmpy import read_model_description
from fmpy.container_fmu import Configuration
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component, Connection
from fmpy.model_description import CoSimulation, DefaultExperiment, ModelDescription, ModelVariable, Unknown

from rom2fmu.atomic import atomic_path
from rom2fmu.errors import InputError
from rom2fmu.fmu.coupling_fmu import coupling_fmu
from rom2fmu.fmu.monolithic import is_rom2fmu_fmu, monolithic_fmu
from rom2fmu.progress import Progress

log = logging.getLogger("rom2fmu")

HEART, NETWORK = "heart", "network"


def _component(name: str, path: Path) -> Component:
    if not path.is_file():
        raise InputError(f"{path}: {name} FMU: file not found; give the path of an .fmu file")
    try:
        md = read_model_description(str(path))
    except Exception as err:  # not a zip, no modelDescription.xml...
        raise InputError(f"{path}: modelDescription.xml: cannot read it ({err}); give an FMU written by rom2fmu") from None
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


MODES = ("auto", "monolithic", "implicit", "explicit")


def couple(heart_fmu: str | os.PathLike[str], network_fmu: str | os.PathLike[str],
           output: str | os.PathLike[str], *, outlets: dict[str, str | os.PathLike[str]] | None = None,
           mode: str = "auto", step: float = 1e-3, stop_time: float | None = None, tolerance: float = 1e-5,
           max_iterations: int = 30, relaxation: float = 1.0, progress: Progress | None = None) -> Path:
    """Write one FMU of the closed loop of a heart FMU, a network FMU and outlet FMUs (``outlets``:
    cap -> FMU, for a network exported with external outlets) to ``output``.

    ``mode="monolithic"``: every part is rom2fmu's; their networks are merged into one network
    and one FMU (``rom2fmu.fmu.monolithic``): the same equations solved at once, stable at any
    step. ``mode="explicit"``: fmpy's container FMU, explicit Gauss-Seidel at the communication
    step ``step`` [s] (stable only while the network's inlet is not much stiffer than the
    heart's port: step x inlet elastance below the heart's root resistance). ``mode="implicit"``: the coupling
    FMU (``rom2fmu.fmu.coupling_fmu``), any FMI 2.0 parts: each coupled step of at most ``step``
    iterated to agreement (``tolerance``: relative mismatch, at most ``max_iterations`` passes) from
    the parts' saved states; a part that cannot save its state makes it couple explicitly, with a
    warning naming the part, its inputs under-relaxed by ``relaxation``. ``mode="auto"``
    (default): monolithic where every part is rom2fmu's, else implicit, with a warning naming
    the parts that are not rom2fmu's.
    """
    if mode not in MODES:
        raise InputError(f"{output}: mode: {mode!r} is not one of {', '.join(MODES)}; give one of them")
    parts = [Path(heart_fmu), Path(network_fmu)] + [Path(p) for p in (outlets or {}).values()]
    if mode == "auto":
        foreign = list(dict.fromkeys(str(p) for p in parts if p.is_file() and not is_rom2fmu_fmu(p)))
        mode = "implicit" if foreign else "monolithic"
        if foreign:
            log.warning("%s: not written by rom2fmu, so the loop cannot be one network; coupling the parts inside one "
                        "FMU instead", ", ".join(foreign))
    if mode != "monolithic" and _has_input(Path(heart_fmu), "Q_ven"):
        raise InputError(f"{heart_fmu}: the closed-loop heart's venous return (heart.Q_ven) is the sum of the "
                         f"network's outlet flows, which no FMI connection adds up; couple it with mode=monolithic "
                         f"(the default for rom2fmu's parts), where the outlets drain into its right atrium")
    if relaxation != 1.0 and mode != "implicit":
        raise InputError(f"{output}: relaxation={relaxation}: only the coupling FMU under-relaxes (its explicit "
                         f"scheme, for parts that cannot save their state); give mode=implicit or no relaxation")
    if mode == "monolithic":
        return monolithic_fmu(Path(heart_fmu), Path(network_fmu), output, outlets=outlets, progress=progress).path
    if mode == "implicit":
        parts = {HEART: heart_fmu, NETWORK: network_fmu, **(outlets or {})}
        connections = [(HEART, "Q_ao", NETWORK, "Q_in"), (NETWORK, "P_in", HEART, "P_ao")]
        for cap in outlets or {}:
            connections += [(NETWORK, f"Q_{cap}", cap, "Q_in"), (cap, "P_in", NETWORK, f"P_{cap}")]
        return coupling_fmu(parts, connections, output, tolerance=tolerance, max_iterations=max_iterations,
                            relaxation=relaxation, max_step=step, stop_time=stop_time, progress=progress)
    return container_fmu(heart_fmu, network_fmu, output, outlets=outlets, step=step, stop_time=stop_time,
                         progress=progress)


def _has_input(fmu: Path, name: str) -> bool:
    """Whether the FMU file ``fmu`` has an input variable ``name`` (False if it cannot be read:
    the part's own checks then say why)."""
    try:
        return any(v.name == name and v.causality == "input" for v in read_model_description(str(fmu)).modelVariables)
    except Exception:  # noqa: BLE001 - any unreadable part is reported by the coupling that reads it
        return False


def container_fmu(heart_fmu: str | os.PathLike[str], network_fmu: str | os.PathLike[str],
                  output: str | os.PathLike[str], *, outlets: dict[str, str | os.PathLike[str]] | None = None,
                  step: float = 1e-3, stop_time: float | None = None, progress: Progress | None = None) -> Path:
    """Write fmpy's container FMU of the heart, the network and optional outlet FMUs to ``output``:
    explicit Gauss-Seidel at the communication step ``step`` [s]."""
    progress = progress or Progress.silent()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. loop.fmu")
    if not step > 0.0:
        raise InputError(f"{output}: step: {step} must be > 0; give the communication step in s, e.g. 0.001")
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
                         f"give an outlet FMU for each external outlet (outlets={{cap: 'out.fmu'}})")

    period = None
    if heart.modelDescription.defaultExperiment is not None:
        period = heart.modelDescription.defaultExperiment.stopTime
    md = ModelDescription(fmiVersion="2.0", modelName=output.stem, description=(
        f"closed loop: {', '.join(f'{c.name} ({Path(c.filename).name})' for c in components)}; "
        f"explicit Gauss-Seidel; communication steps must be multiples of {step} s; generated by rom2fmu couple"),
        generationTool="rom2fmu couple", instantiationToken=str(uuid.uuid4()),
        # fmpy's container refuses a step that is not a multiple of its fixed step
        coSimulation=CoSimulation(modelIdentifier="container_fmu", fixedInternalStepSize=step,
                                  canHandleVariableCommunicationStepSize=False),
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
            mine.unit = var.unit
            md.modelVariables.append(mine)
            mappings[mine] = [(comp, var)]
            if var.causality == "output":
                md.outputs.append(Unknown(index=len(md.modelVariables) - 1, variable=mine, dependencies=[]))
                md.initialUnknowns.append(Unknown(index=len(md.modelVariables) - 1, variable=mine, dependencies=[]))
    units = {u.name: u for c in components for u in c.modelDescription.unitDefinitions}
    md.unitDefinitions = [units[name] for name in sorted(units)]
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
        create_container_fmu(config, Path(work) / "unzipped", Path(work) / "container.fmu")
        _keep_what_runs(Path(work) / "container.fmu", Path(tmp), components)
    progress.done()
    return output


def _platforms(path: Path) -> set[str]:
    with zipfile.ZipFile(path) as zf:
        return {n.split("/")[1] for n in zf.namelist() if n.startswith("binaries/") and n.count("/") >= 2}


def _keep_what_runs(container: Path, target: Path, components: list[Component]) -> None:
    """Copy fmpy's container archive to ``target`` without what it cannot run: the container
    binaries of platforms some component has no binary for, and the ``Container.zip`` that
    fmpy's archiving leaves inside its own archive."""
    platforms = set.intersection(*(_platforms(Path(c.filename)) for c in components))
    with zipfile.ZipFile(container) as src, zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            parts = item.filename.split("/")
            if item.filename == "Container.zip" or (parts[0] == "binaries" and len(parts) > 1 and parts[1]
                                                    and parts[1] not in platforms):
                continue
            dst.writestr(item, src.read(item))
