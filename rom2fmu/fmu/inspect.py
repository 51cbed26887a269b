"""``rom2fmu info net.fmu``: the interface of an FMU as text (any FMI 2.0 FMU, via fmpy)."""
from __future__ import annotations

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
    """Which Newton step the FMU's copy of the solver runs (its resources say what it carries)."""
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    if not any(n.startswith("resources/") and n.endswith("/solver/generalized_alpha.py") for n in names):
        return "not a rom2fmu network FMU"
    if any(n.startswith("resources/") and n.endswith("/solver/compiled.py") for n in names):
        return "compiled (numba) when the host's Python has numba, else numpy"
    return "numpy (the FMU carries the numpy path only)"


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
