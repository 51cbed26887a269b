"""A coupling FMU: other FMUs ("parts") carried inside one FMU whose doStep couples them.

    coupling_fmu({"heart": "heart.fmu", "network": "net.fmu"},
                 [("heart", "Q_ao", "network", "Q_in"), ("network", "P_in", "heart", "P_ao")], "loop.fmu")

The parts travel unzipped in ``resources/parts/<name>/``; the slave (fmu_templates/coupling_slave.py,
in front of it rom2fmu's C loader) loads them with fmpy in the host's process. Where every part
can get and set its FMU state, each coupled step is iterated to agreement from the parts' saved
states (``implicit``: quasi-Newton on the connected inputs, fmu_templates/coupling_scheme.py);
where a part cannot, the parts are coupled explicitly (Gauss-Seidel, optional under-relaxation)
with a warning naming that part. Any FMI 2.0 co-simulation part with a linux64 binary will do,
rom2fmu's or not.

Variables: the parts' outputs and parameters as ``<part>.<name>``, with their units (unit
definitions copied from the parts); ``coupling.tolerance`` (largest relative mismatch accepted),
``coupling.max_iterations`` (passes of the parts per coupled step), ``coupling.relaxation``
(explicit only), ``coupling.max_step`` [s] (a doStep is cut into equal coupled steps no longer
than this) as tunable parameters; outputs ``coupling.iterations`` and ``coupling.mismatch`` of
the last coupled step. Connected inputs are not exposed; an unconnected input is refused.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

from fmpy import read_model_description
from fmpy.model_description import ModelDescription, ModelVariable

from rom2fmu.atomic import atomic_path
from rom2fmu.errors import InputError
from rom2fmu.fmu.packaging import TEMPLATES, add_log_categories, add_runtime, compile_loader, entry_module, seal, write_archive
from rom2fmu.progress import Progress

log = logging.getLogger("rom2fmu")

#: The slave's modules, carried into the FMU's package as they are.
SLAVE_MODULES = tuple(TEMPLATES / name for name in ("coupling_slave.py", "coupling_scheme.py", "slave_protocol.py",
                                                     "slave_calls.py"))
SCHEMES = ("auto", "implicit", "explicit")


@dataclass
class Part:
    """One part: its name in the coupling FMU, its FMU file and model description."""

    name: str
    path: Path
    md: ModelDescription

    def variable(self, name: str, causality: str) -> ModelVariable:
        for var in self.md.modelVariables:
            if var.name == name and var.causality == causality and var.type == "Real":
                return var
        raise InputError(f"{self.path}: {name}: the {self.name} FMU has no Real {causality} called {name}; "
                         f"`rom2fmu info {self.path}` lists its variables")


def read_part(name: str, path: str | os.PathLike[str]) -> Part:
    """A part FMU's description, or an InputError naming the file and what it lacks."""
    path = Path(path)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InputError(f"{path}: part name {name!r}: use letters, digits and _ (it prefixes the part's variables)")
    if not path.is_file():
        raise InputError(f"{path}: {name} FMU: file not found; give the path of an .fmu file")
    try:
        md = read_model_description(str(path))
        with zipfile.ZipFile(path) as zf:
            names = zf.namelist()
    except Exception as err:  # not a zip, no modelDescription.xml...
        raise InputError(f"{path}: modelDescription.xml: cannot read it ({err}); give an FMI 2.0 FMU") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        raise InputError(f"{path}: fmiVersion: the {name} FMU must be an FMI 2.0 co-simulation FMU")
    if f"binaries/linux64/{md.coSimulation.modelIdentifier}.so" not in names:
        raise InputError(f"{path}: binaries/linux64: the {name} FMU has no linux64 binary; the coupling FMU runs its "
                         f"parts on linux64; export the part for linux64")
    return Part(name, path, md)


def _unit(var: ModelVariable) -> str | None:
    return var.unit or (var.declaredType.unit if var.declaredType is not None else None)


def _own_variables(tolerance: float, max_iterations: int, relaxation: float, max_step: float) -> list[dict]:
    def param(name, start, unit, minimum, text):
        return {"name": f"coupling.{name}", "kind": f"coupling_{name}", "causality": "parameter",
                "variability": "tunable", "start": float(start), "unit": unit, "minimum": minimum, "description": text}

    def out(name, text):
        return {"name": f"coupling.{name}", "kind": f"coupling_{name}", "causality": "output",
                "variability": "discrete", "start": 0.0, "unit": None, "minimum": None, "description": text}
    return [param("tolerance", tolerance, None, 0.0, "largest relative mismatch between a connected output and the "
                  "input it feeds accepted at the end of a coupled step (implicit)"),
            param("max_iterations", max_iterations, None, 1.0, "most passes of the parts in one coupled step, "
                  "finite-difference passes included (implicit)"),
            param("relaxation", relaxation, None, 0.0, "under-relaxation of the exchanged inputs, in (0, 1] "
                  "(explicit; 1: none)"),
            param("max_step", max_step, "s", 0.0, "longest coupled step: a doStep is cut into equal steps no "
                  "longer than this"),
            out("iterations", "passes of the parts in the last coupled step"),
            out("mismatch", "largest relative mismatch between a connected output and the input it feeds at the "
                "end of the last coupled step")]


def _part_variables(index: int, part: Part, connected_inputs: set[str]) -> list[dict]:
    """The part's Real outputs and parameters as ``<part>.<name>``; its unconnected inputs refused."""
    found = []
    for var in part.md.modelVariables:
        if var.causality == "input" and var.name not in connected_inputs:
            raise InputError(f"{part.path}: input {part.name}.{var.name} is not connected; connect it (for a network "
                             f"exported with --outlets external: an outlet FMU for each outlet, --outlet CAP=FMU)")
        if var.type != "Real" or var.causality not in ("output", "parameter"):
            continue
        start = float(var.start) if var.start not in (None, "") else 0.0
        found.append({"name": f"{part.name}.{var.name}", "kind": f"part_{var.causality}", "part": index,
                      "part_vr": var.valueReference, "causality": var.causality, "variability": var.variability,
                      "start": start, "unit": _unit(var), "description": var.description or "",
                      "minimum": None if var.min in (None, "") else float(var.min)})
    return found


def _model_description(variables: list[dict], parts: list[Part], *, model_name: str, model_identifier: str,
                       guid: str, description: str, implicit: bool, default_experiment: dict[str, float]) -> bytes:
    cs = [p.md.coSimulation for p in parts]
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": model_name, "guid": guid, "description": description,
        "generationTool": "rom2fmu couple", "variableNamingConvention": "flat", "numberOfEventIndicators": "0"})
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": str(any(c.needsExecutionTool for c in cs)).lower(),
        "canHandleVariableCommunicationStepSize": str(all(c.canHandleVariableCommunicationStepSize for c in cs)).lower(),
        "canInterpolateInputs": "false", "maxOutputDerivativeOrder": "0", "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": str(any(c.canBeInstantiatedOnlyOncePerProcess for c in cs)).lower(),
        "canNotUseMemoryManagementFunctions": "true",
        # the implicit scheme saves every part's state; an explicitly coupled part cannot go back
        "canGetAndSetFMUstate": str(implicit).lower(), "canSerializeFMUstate": "false",
        "providesDirectionalDerivative": "false"})
    used = {v["unit"] for v in variables if v["unit"]}
    units = {}
    for part in parts:
        for unit in part.md.unitDefinitions:
            units.setdefault(unit.name, unit)
    if used:
        element = ET.SubElement(root, "UnitDefinitions")
        for name in sorted(used):
            unit = ET.SubElement(element, "Unit", {"name": name})
            base = units[name].baseUnit if name in units else None
            if base is not None:
                attrs = {k: str(getattr(base, k)) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
                         if getattr(base, k)}
                attrs.update(factor=repr(float(base.factor)), offset=repr(float(base.offset)))
                ET.SubElement(unit, "BaseUnit", attrs)
    add_log_categories(root)
    ET.SubElement(root, "DefaultExperiment", {k: repr(float(v)) for k, v in default_experiment.items()})
    element = ET.SubElement(root, "ModelVariables")
    for v in variables:
        is_output = v["causality"] == "output"
        sv = ET.SubElement(element, "ScalarVariable", {
            "name": v["name"], "valueReference": str(v["value_reference"]), "description": v["description"],
            "causality": v["causality"], "variability": v["variability"],
            "initial": "calculated" if is_output else "exact"})
        real = {} if is_output else {"start": repr(v["start"])}
        if v["unit"]:
            real["unit"] = v["unit"]
        if v["minimum"] is not None:
            real["min"] = repr(v["minimum"])
        ET.SubElement(sv, "Real", real)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    indices = [i for i, v in enumerate(variables, start=1) if v["causality"] == "output"]
    for i in indices:
        ET.SubElement(outputs, "Unknown", {"index": str(i), "dependencies": ""})
    initial = ET.SubElement(structure, "InitialUnknowns")
    for i in indices:
        ET.SubElement(initial, "Unknown", {"index": str(i)})
    return minidom.parseString(ET.tostring(root, encoding="unicode")).toprettyxml(indent="  ", encoding="UTF-8")


def coupling_fmu(parts: dict[str, str | os.PathLike[str]], connections: list[tuple[str, str, str, str]],
                 output: str | os.PathLike[str], *, scheme: str = "auto", tolerance: float = 1e-5,
                 max_iterations: int = 30, relaxation: float = 1.0, max_step: float = 1e-3,
                 stop_time: float | None = None, progress: Progress | None = None) -> Path:
    """Write a coupling FMU of ``parts`` (name -> FMU file, stepped in this order) to ``output``.

    ``connections``: (from part, its output, to part, its input), every input of every part
    connected once. ``scheme``: ``implicit`` (every part must be able to get and set its FMU
    state), ``explicit``, or ``auto`` (default): implicit where every part can, else explicit
    with a warning naming the parts that cannot. ``tolerance``, ``max_iterations``,
    ``relaxation`` and ``max_step`` [s] are the defaults of the FMU's ``coupling.*`` parameters.
    """
    progress = progress or Progress.silent()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. loop.fmu")
    if scheme not in SCHEMES:
        raise InputError(f"{output}: scheme: {scheme!r} is not one of {', '.join(SCHEMES)}")
    checks = ((tolerance > 0, "tolerance", tolerance, "a relative mismatch > 0, e.g. 1e-6"),
              (max_iterations >= 1, "max_iterations", max_iterations, "at least 1, e.g. 30"),
              (0 < relaxation <= 1, "relaxation", relaxation, "a factor in (0, 1], e.g. 0.5"),
              (max_step > 0, "max_step", max_step, "the longest coupled step in s, e.g. 0.001"))
    for ok, key, value, fix in checks:
        if not ok:
            raise InputError(f"{output}: {key}={value!r}: out of range; give {fix}")
    read = [read_part(name, path) for name, path in parts.items()]
    index = {p.name: i for i, p in enumerate(read)}
    wired, fed = [], set()
    for a, out, b, inp in connections:
        for name in (a, b):
            if name not in index:
                raise InputError(f"{output}: connection {a}.{out} -> {b}.{inp}: there is no part {name!r}")
        if (b, inp) in fed:
            raise InputError(f"{output}: {b}.{inp}: connected twice; connect each input once")
        fed.add((b, inp))
        src, dst = read[index[a]].variable(out, "output"), read[index[b]].variable(inp, "input")
        # the magnitude below which a mismatch is measured absolutely: the variables' nominal, else 1
        nominal = next((float(v.nominal) for v in (dst, src) if v.nominal not in (None, "")), 1.0)
        wired.append({"from": [index[a], src.valueReference], "to": [index[b], dst.valueReference],
                      "name": f"{a}.{out} -> {b}.{inp}", "nominal": abs(nominal) or 1.0})
    stateless = [p for p in read if not p.md.coSimulation.canGetAndSetFMUstate]
    if scheme == "implicit" and stateless:
        raise InputError(f"{stateless[0].path}: canGetAndSetFMUstate: the {stateless[0].name} FMU cannot save its "
                         f"state, so it cannot be coupled implicitly; couple it explicitly (scheme='explicit', with "
                         f"relaxation < 1 if it oscillates)")
    implicit = scheme == "implicit" or (scheme == "auto" and not stateless)
    if scheme == "auto" and stateless:
        which = (f"part {stateless[0].name} cannot save its state" if len(stateless) == 1 else
                 f"parts {', '.join(p.name for p in stateless)} cannot save their state")
        log.warning("%s: %s (canGetAndSetFMUstate=\"false\"): the parts are coupled explicitly (Gauss-Seidel at "
                    "steps of at most %g ms, relaxation %g), stable only while no port is much stiffer than the part "
                    "that drives it", ", ".join(dict.fromkeys(str(p.path) for p in stateless)), which, max_step * 1e3,
                    relaxation)
    variables = _own_variables(tolerance, max_iterations, relaxation, max_step)
    for i, part in enumerate(read):
        variables += _part_variables(i, part, {inp for b, inp in fed if b == part.name})
    for vr, v in enumerate(variables):
        v["value_reference"] = vr

    files: dict[str, bytes] = {}
    for part in read:
        with zipfile.ZipFile(part.path) as zf:
            for item in zf.infolist():
                if not item.is_dir():
                    files[f"resources/parts/{part.name}/{item.filename}"] = zf.read(item)
    content = hashlib.sha256()
    for name in sorted(files):
        content.update(name.encode() + b"\0" + files[name])
    for module in SLAVE_MODULES:
        content.update(module.read_bytes())
    content.update(json.dumps([variables, wired, implicit], sort_keys=True).encode())
    digest = content.hexdigest()
    package, slave = f"rom2fmu_coupling_{digest[:16]}", f"rom2fmu_coupling_slave_{digest[:16]}"
    model_identifier = re.sub(r"\W", "_", output.stem) if re.match(r"[A-Za-z_]", output.stem) else f"fmu_{digest[:8]}"
    spec = {"scheme": "implicit" if implicit else "explicit", "content_hash": digest,
            "model_identifier": model_identifier, "connections": wired, "variables": variables,
            "parts": [{"name": p.name, "guid": p.md.guid, "model_identifier": p.md.coSimulation.modelIdentifier,
                       "can_interpolate": bool(p.md.coSimulation.canInterpolateInputs)} for p in read]}
    files["resources/coupling.json"] = json.dumps(spec, indent=1).encode()
    files["resources/slavemodule.txt"] = slave.encode()
    files[f"resources/{slave}.py"] = entry_module(package, "coupling_slave", "Rom2fmuCouplingSlave")
    files[f"resources/{package}/__init__.py"] = b'"""rom2fmu coupling FMU: the slave and its coupling scheme."""\n'
    for module in SLAVE_MODULES:
        files[f"resources/{package}/{module.name}"] = module.read_bytes()
    period = next((p.md.defaultExperiment.stopTime for p in read if p.md.defaultExperiment is not None
                   and p.md.defaultExperiment.stopTime), None)
    kind = "implicit (quasi-Newton from saved states)" if implicit else "explicit Gauss-Seidel"
    text = (f"coupling FMU of {', '.join(f'{p.name} ({p.path.name})' for p in read)}; {kind} coupling, coupled steps "
            f"of at most coupling.max_step; generated by rom2fmu couple")
    progress.stage(f"writing {output}")
    with atomic_path(output) as tmp, tempfile.TemporaryDirectory(prefix="rom2fmu_coupling_") as work:
        loader = Path(work) / "loader.so"
        why_not = compile_loader(loader)
        if why_not is not None:
            log.warning("%s: the C loader was not compiled (%s): Python hosts only", output, why_not)
        add_runtime(files, model_identifier, loader if why_not is None else None)
        files["documentation/rom2fmu.txt"] = (text + "\n").encode()
        guid = seal(files)
        files["modelDescription.xml"] = _model_description(
            variables, read, model_name=output.stem, model_identifier=model_identifier, guid=guid, description=text,
            implicit=implicit, default_experiment={"startTime": 0.0, "stopTime": float(stop_time or period or 10.0),
                                                   "stepSize": max_step})
        write_archive(Path(tmp), files)
    progress.done()
    return output
