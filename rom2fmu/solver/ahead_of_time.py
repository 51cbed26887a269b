"""The compiled Newton step built ahead of time, so that a run need not import numba.

A fresh process that runs ``kernels.py`` through numba's JIT spends 0.5-0.9 s before its first
step: importing numba (about 0.25 s), then loading the cached kernels, which installs numba's
typing and lowering registries and imports scipy.linalg for its BLAS check. On a network that
solves in 0.03 s that start-up is the whole command's time. So at installation
(``python -m rom2fmu.solver.warm_up``) numba's ahead-of-time compiler (``numba.pycc``) also
builds the five entry points the single run calls (``ENTRY_POINTS``), with the argument types
the JIT compiled them for, into an extension module beside ``kernels.py``; importing it takes
under a millisecond and needs only numpy. The ensemble's warm-up builds the ensemble's kernel
the same way, into a module of its own (``ROWS_ENTRY_POINTS``).

The module is named for a hash of ``kernels.py`` and one of the CPU's feature flags line
(``_aot_<source>_<cpu>``): an edited ``kernels.py``, or the install copied to a CPU with other
features, finds no module of its own and runs on the JIT until the next build, which also
removes the modules of other names. Its file name carries Python's ABI tag, so another Python
(an FMU's host) does not load it either. The build writes it in a scratch folder first and
renames it into place. ``ROM2FMU_AOT=0`` turns it off (the JIT runs).

Why pycc, which numba marks as pending deprecation: it is the one compiler that turns these
numba functions into machine code loadable without numba. Where it is gone or fails, the build
says so and the JIT path runs as before; both compile the same functions from the same
source with the same flags (the product's multiply-add contraction in ``_residual`` included)
for this machine's CPU, so their results are bit for bit the same (``tests/test_ahead_of_time.py``).
An FMU carries the module (``fmu/packaging.py``); its host loads it only where both names match.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import os
import shutil
import tempfile
from pathlib import Path
from types import ModuleType

#: the kernels a single run calls (``compiled.CompiledNetwork``)
ENTRY_POINTS = ("newton_step", "newton_step_kept", "newton_steps", "factorise", "workspace")
#: the ensemble's kernel, in a module of its own (``_aot_rows_...``, built by the ensemble's
#: warm-up, ``rom2fmu.ensemble.warm_up``) that FMUs do not carry; it saves an ensemble's process
#: numba's import and the kernel's load, about 1.3 s. A pycc function holds the GIL while it
#: runs (pycc has no ``nogil``), so ``compiled_rows`` calls it on a process's main thread only
ROWS_ENTRY_POINTS = ("rows_steps",)
ROWS_KIND = "rows_"
KERNELS_SOURCE = Path(__file__).with_name("kernels.py")
MODULE_PREFIX = "_aot_"
#: a build's scratch folder beside the module (renamed from there when complete)
SCRATCH_PREFIX = ".aot-build-"


def entry_points(kind: str = "") -> tuple[str, ...]:
    """The kernels the module of ``kind`` ("" the single run's, ``ROWS_KIND`` the ensemble's) holds."""
    return ROWS_ENTRY_POINTS if kind == ROWS_KIND else ENTRY_POINTS


def cpu_key(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """A hash of this CPU's feature flags (the first ``flags``/``Features`` line of
    ``cpuinfo``); OSError where there is none (not Linux: no module is built or loaded)."""
    with open(cpuinfo, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith(("flags", "Features")):
                return hashlib.sha256(line.split(":", 1)[-1].strip().encode()).hexdigest()[:8]
    raise OSError(f"{cpuinfo} lists no CPU flags")


def module_name(source: Path = KERNELS_SOURCE, cpuinfo: Path = Path("/proc/cpuinfo"), kind: str = "") -> str:
    """The extension module's name for ``source``'s current text on this CPU: the module is
    compiled for the CPU it is built on, so a copy of the install on a CPU with other
    features (a container image moved to an older machine) looks for another name and runs
    the JIT instead of faulting on an instruction its CPU lacks. ``kind``: "" the single run's
    module, ``ROWS_KIND`` the ensemble's."""
    return name_for(source.read_bytes(), cpuinfo, kind)


def name_for(source_text: bytes, cpuinfo: Path = Path("/proc/cpuinfo"), kind: str = "") -> str:
    """``module_name`` of a ``kernels.py`` whose bytes are ``source_text`` (an FMU's copy)."""
    return f"{MODULE_PREFIX}{kind}{hashlib.sha256(source_text).hexdigest()[:16]}_{cpu_key(cpuinfo)}"


@functools.cache
def _name_at_import(kind: str = "") -> str | None:
    """``module_name()`` of ``kernels.py`` as this process first read it. Read once: an FMU's
    copy is imported from the folder its master unpacked, which a master may delete while the
    module stays imported (fmpy does, and a later FMU of the same content reuses the module);
    None when the source cannot be read."""
    try:
        return module_name(kind=kind)
    except OSError:
        return None


def enabled() -> bool:
    """False where ``ROM2FMU_AOT=0`` (the host's environment, for an FMU) turns it off."""
    return os.environ.get("ROM2FMU_AOT", "1") != "0"


def load() -> ModuleType | None:
    """The ahead-of-time kernels of the current ``kernels.py``, or None (not built for this
    source and Python, or ``ROM2FMU_AOT=0``)."""
    return _load("")


def load_rows() -> ModuleType | None:
    """``load`` of the ensemble's kernel (``ROWS_ENTRY_POINTS``)."""
    return _load(ROWS_KIND)


def _load(kind: str) -> ModuleType | None:
    name = _name_at_import(kind)
    if not enabled() or name is None:
        return None
    try:
        return importlib.import_module(f".{name}", __package__)
    except Exception:  # not built here, or it does not load (built against another numpy): the JIT runs
        return None


def built_path() -> Path | None:
    """The file of ``load()``'s module (an FMU carries it, ``fmu/packaging.py``), or None."""
    module = load()
    return None if module is None else Path(module.__file__)


def build(signatures: dict[str, object], folder: Path = KERNELS_SOURCE.parent, kind: str = "") -> Path:
    """Compile ``entry_points(kind)`` of ``kernels.py`` with their numba ``signatures`` (name ->
    ``Dispatcher.nopython_signatures[0]`` after the JIT ran them) into ``folder``, for this
    machine's CPU; returns the module's path and removes the modules of other names (other
    sources, other CPUs: an install shared by machines of different CPUs keeps only the last
    builder's, and the others run the JIT)."""
    import warnings  # noqa: PLC0415 - the build runs once, at installation

    from numba.core.errors import NumbaPendingDeprecationWarning  # noqa: PLC0415
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumbaPendingDeprecationWarning)
        from numba.pycc import CC  # noqa: PLC0415

    from . import kernels  # noqa: PLC0415

    name = module_name(kind=kind)
    cc = CC(name)
    cc.target_cpu = "host"  # as the JIT compiles: built where it runs (hence cpu_key in the name)
    cc.verbose = False
    for entry in entry_points(kind):
        cc.export(entry, signatures[entry])(getattr(kernels, entry).py_func)
    with tempfile.TemporaryDirectory(dir=folder, prefix=SCRATCH_PREFIX) as scratch:
        cc.output_dir = scratch
        cc.compile()
        built = [p for p in Path(scratch).glob(f"{name}.*") if p.suffix in (".so", ".pyd")]
        if not built:
            raise RuntimeError(f"numba's pycc wrote no module {name} in {scratch}")
        target = folder / built[0].name
        os.replace(built[0], target)  # a run never imports a half-written module
    remove_stale(folder)
    importlib.invalidate_caches()
    return target


def remove_stale(folder: Path = KERNELS_SOURCE.parent) -> list[Path]:
    """Remove the modules in ``folder`` of other names (other sources or CPUs) and the scratch
    folders of builds that were killed; returns what it removed."""
    keep = tuple(module_name(kind=kind) + "." for kind in ("", ROWS_KIND))
    stale = [p for p in folder.glob(f"{MODULE_PREFIX}*") if not p.name.startswith(keep)]
    for path in stale:
        path.unlink()
    scratch = list(folder.glob(f"{SCRATCH_PREFIX}*"))
    for path in scratch:
        shutil.rmtree(path, ignore_errors=True)
    return stale + scratch
