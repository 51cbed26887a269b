"""``rom2fmu info net.fmu``: the interface of an FMU as text (any FMI 2.0 FMU, via fmpy)."""
from __future__ import annotations

import json
import os
import zipfile

from fmpy import read_model_description

from rom2fmu.errors import InputError

_CAPABILITIES = ("canHandleVariableCommunicationStepSize", "canInterpolateInputs", "canGetAndSetFMUstate",
                 "canSerializeFMUstate", "canBeInstantiatedOnlyOncePerProcess", "needsExecutionTool")


def _commands(path: str | os.PathLike[str], names: set[str]) -> list[str]:
    """How to drive a rom2fmu FMU with fmpy and plot it: with an input file, and with its own inflow."""
    name = os.path.basename(str(path))
    lines = []
    if "input_extrapolation" in names:
        lines += ["  drive it with an input file (CSV: a time column, then one column per input) and plot it:",
                  f"    fmpy simulate {name} --input-file in.csv --output-file out.csv --show-plot"]
    if "inflow_source" in names:
        lines += ["  run it on the source network's own inflow and plot it:",
                  f"    fmpy simulate {name} --start-values inflow_source 1 --show-plot"]
    return lines


def _solver_path(path: str | os.PathLike[str]) -> str:
    """Which Newton step the FMU's copy of the solver runs: judged from what it carries, its
    network and whether its compiled kernels are cached on this machine (solver/compiled.py
    decides the same way at fmi2ExitInitializationMode, from the master's stop time)."""
    from rom2fmu.network.svzerod_json import network_from_dict  # noqa: PLC0415 - rom2fmu FMUs only
    from rom2fmu.solver import compiled, kernel_cache  # noqa: PLC0415
    from rom2fmu.solver.assembly import Assembly  # noqa: PLC0415
    from rom2fmu.solver.simulator import cardiac_period  # noqa: PLC0415

    with zipfile.ZipFile(path) as archive:
        names = set(archive.namelist())
        if "resources/interface.json" not in names or "resources/network.json" not in names:
            return "not a rom2fmu network FMU"
        package = json.loads(archive.read("resources/interface.json")).get("package", "")
        network = json.loads(archive.read("resources/network.json"))
        kernels = f"resources/{package}/solver/kernels.py"
        source = archive.read(kernels) if kernels in names else b""
    built = sorted(n.rsplit("/", 1)[-1] for n in names if n.startswith(f"resources/{package}/solver/_aot_"))
    here = _built_here(source, built)
    if f"resources/{package}/solver/generalized_alpha.py" not in names:
        return "not a rom2fmu network FMU"
    if f"resources/{package}/solver/compiled.py" not in names:
        return "numpy (the FMU carries the numpy path only)"
    net = network_from_dict(network)
    assembly = Assembly(net, cardiac_period(net))
    if not assembly.general:
        return "numpy (a network of linear blocks: factorised once, one solve per step)"
    if here:
        return (f"compiled, built ahead of time for this machine's CPU and Python (it carries {here}): runs here "
                "without numba; on another CPU or Python, as an FMU without it (numba's JIT where the host has "
                "numba, else numpy); ROM2FMU_SOLVER=numba or =numpy in the host's environment forces one")
    per_step = compiled.numpy_step_cost(assembly)
    warm = kernel_cache.is_warm(package)
    start = compiled.COMPILED_START if warm else compiled.COMPILED_FIRST_START
    cache = kernel_cache.cache_root() / package
    kernels = ("its kernels are cached on this machine" if warm
               else f"the first such start on this machine compiles its kernels, about {start:g} s")
    return (f"compiled (numba) for runs of more than about {start / per_step:,.0f} steps (a numpy step of this "
            f"network: about {per_step * 1e6:,.0f} us) when the host's Python has numba ({kernels}, in {cache}), "
            f"else numpy; ROM2FMU_SOLVER=numba or =numpy in the host's environment forces one")


def _built_here(source: bytes, built: list[str]) -> str | None:
    """Which of the FMU's Newton steps built ahead of time (file names) loads on this machine:
    its name for the FMU's ``kernels.py`` on this CPU, with this Python's extension suffix."""
    from importlib.machinery import EXTENSION_SUFFIXES  # noqa: PLC0415

    from rom2fmu.solver import ahead_of_time  # noqa: PLC0415

    if not ahead_of_time.enabled():
        return None
    try:
        name = ahead_of_time.name_for(source)
    except OSError:
        return None
    return next((f for f in built if any(f == name + suffix for suffix in EXTENSION_SUFFIXES)), None)


def describe_fmu(path: str | os.PathLike[str]) -> str:
    """Model name, description, GUID, capabilities and one line per variable."""
    try:
        md = read_model_description(str(path), validate=False)
    except (OSError, zipfile.BadZipFile, KeyError) as err:
        raise InputError(f"{path}: not a readable FMU ({err}); give a .fmu file made by an FMI exporter") from None
    except Exception as err:  # fmpy raises plain Exception for malformed model descriptions
        raise InputError(f"{path}: modelDescription.xml: {err}; rebuild the FMU") from None
    lines = [f"{md.modelName}  (FMI {md.fmiVersion}, {md.generationTool or 'unknown tool'})",
             f"  {md.description or ''}".rstrip(), f"  guid {md.guid}"]
    cs = md.coSimulation
    if cs is not None:
        flags = ", ".join(f"{name}={getattr(cs, name)}" for name in _CAPABILITIES if hasattr(cs, name))
        lines += [f"  co-simulation: modelIdentifier {cs.modelIdentifier}", f"  {flags}"]
    else:
        lines.append("  no co-simulation interface")
    if md.defaultExperiment is not None:
        de = md.defaultExperiment
        lines.append(f"  default experiment: start {de.startTime}, stop {de.stopTime}, step {de.stepSize}")
    lines += _commands(path, {v.name for v in md.modelVariables})
    lines.append(f"  Newton step: {_solver_path(path)}")
    groups = (("input", "inputs"), ("output", "outputs"), ("parameter", "parameters"))
    for causality, title in groups:
        variables = [v for v in md.modelVariables if v.causality == causality]
        if not variables:
            continue
        lines.append(f"{title} ({len(variables)}):")
        width = max(len(v.name) for v in variables)
        for v in variables:
            unit = v.unit or (v.declaredType.unit if v.declaredType is not None else None) or "-"
            start = "" if v.start is None else f"start {v.start}"
            lines.append(f"  {v.name:<{width}}  {v.variability:<10} {unit:<10} {start:<28} {v.description or ''}"
                         .rstrip())
    return "\n".join(lines)
