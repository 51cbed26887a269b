"""Assemble the FMU archive: the slave module, the solver copy, the loader, the model description.

Layout of a rom2fmu network FMU (FMI 2.0 co-simulation, linux64)::

    modelDescription.xml
    binaries/linux64/<id>.so      the C loader (fmu_templates/fmu_*.c), or, without a C
                                  compiler, pythonfmu's binary itself
    resources/slavemodule.txt     name of the slave module, read by pythonfmu's binary
    resources/<slave>.py          fmu_templates/slave_module.py with the package name filled in: it
                                  names the slave class (network_slave.py) for pythonfmu's binary
    resources/<package>/          rom2fmu's network model and solver, renamed (relative imports),
                                  and the slave (fmu_templates/network_slave.py, slave_protocol.py,
                                  slave_state.py, slave_calls.py, slave_values.py)
    resources/<package>/solver/_aot_*.so
                                  the Newton step built ahead of time on this machine, when it is
                                  (solver/ahead_of_time.py): a host with the same CPU features
                                  and Python runs it without numba; any other ignores it
    resources/pythonfmu/          pythonfmu's Python runtime (base class of the slave)
    resources/network.json        the network the FMU simulates (svZeroDSolver JSON)
    resources/interface.json      every value reference and what it is bound to
    resources/guid.txt            the GUID (fmuGUID must match it), of the content of every other file
    resources/pythonfmu_export.so pythonfmu's binary, loaded by the loader
    resources/libpython.txt, pythonhome.txt
                                  the exporting interpreter, for hosts without Python (the loader
                                  starts it while it has numpy and scipy, else another: fmu_python.c)
    resources/pythonpath.txt      the folders the exporting environment has numpy and scipy in (and
                                  its site-packages); a Python host without them borrows them
    resources/pythonversion.txt   the exporting Python's major.minor (which hosts may borrow them)

We zip it ourselves instead of calling ``pythonfmu build``: the builder imports and
instantiates the slave in the exporting process (leaving its module in ``sys.modules`` and its
folder on ``sys.path``) and writes a model description without units, dependencies or
``initial`` that we would replace anyway; its runtime files and binary are reused as is.
"""
from __future__ import annotations

import ast
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from xml.dom import minidom
from xml.etree import ElementTree as ET

import numpy
import pythonfmu
import scipy

from rom2fmu.fmu.interface import UNITS, FmuInterface
from rom2fmu.solver import ahead_of_time

PACKAGE_ROOT = Path(__file__).resolve().parents[1]  # rom2fmu/


def _templates_dir() -> Path:
    """The project's ``fmu_templates/`` folder: inside the package in a normal install (setup.py
    maps it to ``rom2fmu/fmu_templates`` in a wheel), beside the package in a source tree or an
    editable install."""
    candidates = (PACKAGE_ROOT / "fmu_templates", PACKAGE_ROOT.parent / "fmu_templates")
    for candidate in candidates:
        if (candidate / "slave_module.py").is_file():
            return candidate
    return candidates[0]  # missing: write_fmu says so


TEMPLATES = _templates_dir()
SLAVE_TEMPLATE = TEMPLATES / "slave_module.py"
#: Modules of the slave carried into the FMU's package as they are (they import relatively).
SLAVE_MODULES = tuple(TEMPLATES / name for name in ("network_slave.py", "slave_protocol.py", "slave_state.py",
                                                     "slave_calls.py", "slave_values.py"))
#: The loader's sources and headers (rom2fmu_protocol.h: the struct shared with slave_protocol.py).
LOADER_SOURCES = tuple(TEMPLATES / name for name in ("fmu_loader.c", "fmu_instance.c", "fmu_values.c", "fmu_states.c",
                                                     "fmu_python.c"))
LOADER_HEADERS = tuple(TEMPLATES / name for name in ("fmu_loader.h", "rom2fmu_protocol.h"))
PYTHONFMU_DIR = Path(pythonfmu.__file__).resolve().parent
PYTHONFMU_BINARY = PYTHONFMU_DIR / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
FMI_HEADERS = Path(__import__("fmpy").__file__).resolve().parent / "c-code"

#: What an FMU carries of rom2fmu, relative to rom2fmu/: these modules, every module they
#: import relatively, and the __init__.py of each package on the way. The one place that decides.
CARRIED_ROOTS: tuple[str, ...] = ("errors.py", "network/model.py", "network/svzerod_json.py", "solver/simulator.py",
                                  "solver/compiled.py")
#: Top-level modules the carried code may import absolutely (besides the standard library):
#: numpy and scipy, and numba, which only the compiled Newton step imports, when the host's
#: Python has it (``compiled.numba_available``; else the FMU runs the numpy path).
CARRIED_THIRD_PARTY = frozenset({"numpy", "scipy", "numba"})
PACKAGE_PLACEHOLDER = "__ROM2FMU_PACKAGE__"


def _relative_imports(path: Path, rel: Path) -> tuple[set[Path], set[str]]:
    """Modules ``path`` imports relatively (as paths relative to rom2fmu/) and absolute top names."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = rel.parent
    relative: set[Path] = set()
    absolute: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            absolute.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                absolute.add((node.module or "").split(".")[0])
                continue
            base = package
            for _ in range(node.level - 1):
                base = base.parent
            parts = node.module.split(".") if node.module else []
            target = base.joinpath(*parts)
            candidates = [target.with_suffix(".py"), target / "__init__.py"]
            if not parts:  # from . import name: each name is a module of the package
                candidates = [base / f"{a.name}.py" for a in node.names] + [base / "__init__.py"]
            else:
                candidates += [target / f"{a.name}.py" for a in node.names]
            relative.update(c for c in candidates if (PACKAGE_ROOT / c).is_file())
    return relative, absolute


def carried_sources() -> list[Path]:
    """The rom2fmu modules an FMU carries (paths relative to rom2fmu/), import-closed.

    Raises RuntimeError if one of them imports anything but the standard library, numpy,
    scipy, numba (the compiled path's, optional) or another carried module: the FMU must run in a host with only numpy and scipy.
    """
    todo: list[Path] = []
    for pattern in CARRIED_ROOTS:
        todo += sorted(p.relative_to(PACKAGE_ROOT) for p in PACKAGE_ROOT.glob(pattern))
    seen: set[Path] = set()
    allowed = CARRIED_THIRD_PARTY | set(sys.stdlib_module_names) | {"__future__"}
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        for parent in rel.parents:
            if parent != Path(".") and (PACKAGE_ROOT / parent / "__init__.py").is_file():
                todo.append(parent / "__init__.py")
        relative, absolute = _relative_imports(PACKAGE_ROOT / rel, rel)
        bad = sorted(absolute - allowed)
        if bad:
            raise RuntimeError(f"rom2fmu/{rel} imports {', '.join(bad)}: the FMU's solver copy may "
                               f"import only the standard library, numpy, scipy, numba and relative modules")
        todo += sorted(relative - seen)
    return sorted(seen)


@dataclass
class BuiltFmu:
    """What ``write_fmu`` made: names and the capability it could provide."""

    path: Path
    model_identifier: str
    guid: str
    slave_module: str
    package: str
    loader_compiled: bool


def _identifier(name: str) -> str:
    ident = re.sub(r"\W", "_", name)
    return ident if re.match(r"[A-Za-z_]", ident) else f"fmu_{ident}"


def _python_library() -> str | None:
    """Path of the exporting interpreter's shared libpython, if it has one."""
    libdir, ldlib = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    if not (libdir and ldlib and ".so" in ldlib):
        return None  # a statically linked interpreter: C hosts cannot load it
    path = Path(libdir) / ldlib
    return str(path) if path.is_file() else None


def _numpy_and_scipy_paths() -> str:
    """The folders the exporting environment imports numpy and scipy from, then its site-packages
    (os.pathsep-separated): where an FMU finds them again while this environment exists."""
    found = [str(Path(module.__file__).parent.parent) for module in (numpy, scipy)]
    return os.pathsep.join(dict.fromkeys(found + [sysconfig.get_paths()[k] for k in ("purelib", "platlib")]))


def compile_loader(target: Path) -> str | None:
    """Compile the loader into ``target``; returns None on success, else why it was not built."""
    compiler = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        return "no C compiler (cc or gcc, or $CC) found"
    cmd = [compiler, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-o", str(target),
           *map(str, LOADER_SOURCES), f"-I{FMI_HEADERS}", f"-I{TEMPLATES}", "-ldl", "-lpthread", "-lm"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as err:
        return f"{compiler} failed: {err}"
    if proc.returncode != 0:
        return f"{compiler} failed: {proc.stderr.strip()[:500]}"
    return None


def add_log_categories(root: ET.Element) -> None:
    """The model description's LogCategories: the statuses the slaves log with."""
    categories = ET.SubElement(root, "LogCategories")
    for name, text in (("logStatusWarning", "messages with status warning"),
                       ("logStatusDiscard", "refused steps (status discard)"),
                       ("logStatusError", "refused calls (status error)"),
                       ("logStatusFatal", "fatal errors"), ("logAll", "all messages")):
        ET.SubElement(categories, "Category", {"name": name, "description": text})


def _model_description(iface: FmuInterface, *, model_name: str, model_identifier: str, guid: str,
                       description: str, generation_tool: str, can_interpolate: bool,
                       default_experiment: dict[str, float], timestamp: str | None) -> bytes:
    attrib = {"fmiVersion": "2.0", "modelName": model_name, "guid": guid, "description": description,
              "generationTool": generation_tool, "variableNamingConvention": "flat",
              "numberOfEventIndicators": "0"}
    if timestamp:
        attrib["generationDateAndTime"] = timestamp
    root = ET.Element("fmiModelDescription", attrib)
    ET.SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "canInterpolateInputs": str(can_interpolate).lower(),
        "maxOutputDerivativeOrder": "0",
        "canRunAsynchronuously": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true",
        "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false",
    })
    used_units = sorted({v.unit for v in iface.variables if v.unit})
    if used_units:
        units = ET.SubElement(root, "UnitDefinitions")
        for name in used_units:
            exponents, factor = UNITS[name]
            unit = ET.SubElement(units, "Unit", {"name": name})
            ET.SubElement(unit, "BaseUnit", {**{k: str(e) for k, e in exponents.items()}, "factor": repr(factor)})
    add_log_categories(root)
    ET.SubElement(root, "DefaultExperiment", {k: repr(float(v)) for k, v in default_experiment.items()})
    variables = ET.SubElement(root, "ModelVariables")
    for var in iface.variables:
        attrs = {"name": var.name, "valueReference": str(var.value_reference), "description": var.description,
                 "causality": var.causality, "variability": var.variability}
        if var.initial:
            attrs["initial"] = var.initial
        sv = ET.SubElement(variables, "ScalarVariable", attrs)
        real = {"start": repr(float(var.start))}
        if var.unit:
            real["unit"] = var.unit
        if var.minimum is not None:
            real["min"] = repr(float(var.minimum))
        ET.SubElement(sv, "Real", real)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = ET.SubElement(structure, "Outputs")
    output_indices = [index for index, var in enumerate(iface.variables, start=1) if var.causality == "output"]
    for index in output_indices:
        # Outputs are the state after the last doStep: no direct feedthrough of any input.
        ET.SubElement(outputs, "Unknown", {"index": str(index), "dependencies": ""})
    initial = ET.SubElement(structure, "InitialUnknowns")
    for index in output_indices:  # initial="approx": computed at initialisation from every parameter
        ET.SubElement(initial, "Unknown", {"index": str(index)})
    text = ET.tostring(root, encoding="unicode")
    return minidom.parseString(text).toprettyxml(indent="  ", encoding="UTF-8")


def write_fmu(target: Path, iface: FmuInterface, network_dict: dict, *, model_name: str, description: str,
              version: str, default_experiment: dict[str, float], dt: float,
              with_loader: bool = True) -> BuiltFmu:
    """Write the FMU archive for ``iface`` to ``target`` (the caller makes it atomic)."""
    templates = (SLAVE_TEMPLATE, *SLAVE_MODULES, *LOADER_SOURCES, *LOADER_HEADERS)
    if not all(path.is_file() for path in templates):
        raise RuntimeError(f"rom2fmu's FMU templates are missing (looked for {SLAVE_TEMPLATE}); "
                           f"reinstall rom2fmu (pip install .) from a complete source tree")
    sources = carried_sources()
    built_step = ahead_of_time.built_path()
    network_json = json.dumps(network_dict, indent=1, sort_keys=True)
    content = hashlib.sha256()
    for part in [version, network_json, *(path.read_text(encoding="utf-8") for path in templates),
                 json.dumps(iface.to_json_dict(), sort_keys=True), repr(dt), model_name, description,
                 built_step.name if built_step else ""]:
        content.update(part.encode("utf-8"))
    for rel in sources:
        content.update(str(rel).encode() + b"\0" + (PACKAGE_ROOT / rel).read_bytes())
    digest = content.hexdigest()
    package = f"rom2fmu_core_{digest[:16]}"
    slave = f"rom2fmu_slave_{digest[:16]}"
    model_identifier = _identifier(model_name)
    spec = iface.to_json_dict()
    spec.update(dt=dt, package=package, model_identifier=model_identifier, content_hash=digest)

    with tempfile.TemporaryDirectory(prefix="rom2fmu_fmu_") as tmp:
        loader = Path(tmp) / "loader.so"
        why_not = compile_loader(loader) if with_loader else "disabled"
        has_loader = why_not is None
        files: dict[str, bytes] = {
            "resources/slavemodule.txt": slave.encode(),
            f"resources/{slave}.py": entry_module(package, "network_slave", "Rom2fmuNetworkSlave"),
            "resources/network.json": network_json.encode(),
            "resources/interface.json": json.dumps(spec, indent=1).encode(),
            f"resources/{package}/__init__.py": f'"""rom2fmu {version}: network model and solver."""\n'.encode(),
        }
        for rel in sources:
            files[f"resources/{package}/{rel.as_posix()}"] = (PACKAGE_ROOT / rel).read_bytes()
        if built_step is not None:
            files[f"resources/{package}/solver/{built_step.name}"] = built_step.read_bytes()
        for module in SLAVE_MODULES:
            files[f"resources/{package}/{module.name}"] = module.read_bytes()
        add_runtime(files, model_identifier, loader if has_loader else None)
        files["documentation/rom2fmu.txt"] = (
            f"{description}\n\nGenerated by rom2fmu {version} with pythonfmu {pythonfmu.__version__}.\n"
            + ("Loader: compiled (input derivatives, C hosts).\n" if has_loader
               else f"Loader: not compiled ({why_not}); Python hosts only, no input derivatives.\n")).encode()

        guid = seal(files)
        timestamp = datetime.now(timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")
        files["modelDescription.xml"] = _model_description(
            iface, model_name=model_name, model_identifier=model_identifier, guid=guid, description=description,
            generation_tool=f"rom2fmu {version} (pythonfmu {pythonfmu.__version__})", can_interpolate=has_loader,
            default_experiment=default_experiment, timestamp=timestamp)
        write_archive(target, files)
    return BuiltFmu(target, model_identifier, guid, slave, package, has_loader)


def entry_module(package: str, module: str, cls: str) -> bytes:
    """``resources/<slave>.py``: fmu_templates/slave_module.py naming the slave class ``cls`` of
    ``<package>.<module>`` for pythonfmu's binary."""
    text = SLAVE_TEMPLATE.read_text(encoding="utf-8").replace(PACKAGE_PLACEHOLDER, package)
    return text.replace("__ROM2FMU_SLAVE_MODULE__", module).replace("__ROM2FMU_SLAVE_CLASS__", cls).encode()


def add_runtime(files: dict[str, bytes], model_identifier: str, loader: Path | None) -> None:
    """Add an FMU's binary and Python runtime to ``files`` (archive name -> content): the compiled
    ``loader`` in front of pythonfmu's binary with the exporting interpreter's paths, or, without
    a loader, pythonfmu's binary itself; pythonfmu's Python files either way."""
    for py in sorted(PYTHONFMU_DIR.glob("*.py")):
        files[f"resources/pythonfmu/{py.name}"] = py.read_bytes()
    binary = f"binaries/linux64/{model_identifier}.so"
    # where numpy and scipy were imported from: the C loader's first choice, a Python host's loan
    files["resources/pythonpath.txt"] = _numpy_and_scipy_paths().encode()
    files["resources/pythonversion.txt"] = f"{sys.version_info.major}.{sys.version_info.minor}".encode()
    if loader is None:
        files[binary] = PYTHONFMU_BINARY.read_bytes()
        return
    files[binary] = loader.read_bytes()
    files["resources/pythonfmu_export.so"] = PYTHONFMU_BINARY.read_bytes()
    libpython = _python_library()
    if libpython:
        files["resources/libpython.txt"] = libpython.encode()
    files["resources/pythonhome.txt"] = sys.base_prefix.encode()


def seal(files: dict[str, bytes]) -> str:
    """The GUID of an FMU's content (every file but the model description), also written to
    ``resources/guid.txt``, against which the loader checks fmi2Instantiate's."""
    guid_hash = hashlib.sha256()
    for name in sorted(files):
        guid_hash.update(name.encode() + b"\0" + files[name])
    guid = "{" + str(_uuid_from(guid_hash.digest())) + "}"
    files["resources/guid.txt"] = guid.encode()
    return guid


def write_archive(target: Path, files: dict[str, bytes]) -> None:
    """Zip ``files`` to ``target`` with fixed dates (the same content gives the same archive)."""
    with zipfile.ZipFile(target, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.endswith(".so") else 0o644) << 16
            zf.writestr(info, files[name])


def _uuid_from(digest: bytes) -> uuid.UUID:
    """A name-based (version 5 layout) UUID from a content digest."""
    return uuid.UUID(bytes=digest[:16], version=5)
