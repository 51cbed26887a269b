"""Where numba caches the compiled Newton step (``kernels.py``) of an FMU's copy of the solver.

numba's own cache lives beside the source file (``__pycache__``) and is keyed by its folder.
An FMU is unpacked into a new temporary folder each time a master starts it, so its copy of
``kernels.py`` would miss that cache and compile again at every start. A copy of the solver
in an FMU (a package named ``rom2fmu_core_<hash of the FMU's content>``) therefore caches in
a per-user folder named for that package: ``$ROM2FMU_CACHE_DIR/<package>``, by default
``$XDG_CACHE_HOME/rom2fmu/numba/<package>`` (``~/.cache/rom2fmu/numba/...``). The first start
of an FMU on a machine compiles (about 20 s), later starts load the cache (numba checks its
version and the source's hash itself). FMUs cannot share one cache: numba's cached code
refers to the functions it calls by their module, whose name is the FMU's own.
rom2fmu's own package keeps numba's default cache.

numba has no public hook for this: the locator is put first in the list numba's cache
implementation searches (``numba.core.caching.CacheImpl._locator_classes``); where that list
is gone (another numba), the default cache is used and each start compiles.
"""
from __future__ import annotations

import logging
import os
from pathlib import Path

log = logging.getLogger("rom2fmu")

#: the prefix of the package an FMU carries the solver in (packaging.write_fmu names it)
FMU_PACKAGE_PREFIX = "rom2fmu_core_"


def cache_root() -> Path:
    """The per-user folder the FMUs' kernels are cached in."""
    explicit = os.environ.get("ROM2FMU_CACHE_DIR")
    if explicit:
        return Path(explicit)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "rom2fmu" / "numba"


def is_warm(package: str) -> bool:
    """Whether the kernels of the solver copy ``package`` load from a cache (an FMU's copy:
    its folder in ``cache_root()`` holds compiled kernels; rom2fmu's own package: numba's
    index of the Newton step, in ``__pycache__`` beside ``kernels.py`` or under
    ``$NUMBA_CACHE_DIR``, is newer than the source, whose change invalidates it)."""
    if package.startswith(FMU_PACKAGE_PREFIX):
        folder = cache_root() / package.split(".")[0]
        return folder.is_dir() and any(folder.glob("*.nbc"))
    return numba_index_is_fresh(Path(__file__).with_name("kernels.py"))


def numba_index_is_fresh(source: Path) -> bool:
    """Whether numba's default cache holds an index of ``source``'s Newton step written after
    the source's last change (``__pycache__`` beside it or under ``$NUMBA_CACHE_DIR``)."""
    folders = [source.parent / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        folders.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    built = source.stat().st_mtime
    return any(index.stat().st_mtime >= built
               for folder in folders if folder.is_dir() for index in folder.rglob("kernels.newton_step*.nbi"))


def use_stable_cache(package: str) -> bool:
    """Make numba cache the kernels of the solver copy ``package`` (a ``__package__``) in
    ``cache_root()`` if it is an FMU's copy; True when it does (or already did)."""
    if not package.startswith(FMU_PACKAGE_PREFIX):
        return False
    try:
        from numba.core import caching  # noqa: PLC0415 - only when the compiled path runs
        impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl  # renamed in numba 0.61
        locators = impl._locator_classes
    except (ImportError, AttributeError) as err:
        log.warning("numba's cache cannot be moved (%s): an FMU compiles its Newton step at every start", err)
        return False
    if any(getattr(cls, "rom2fmu_fmu_kernels", False) for cls in locators):
        return True  # another FMU's copy registered one; it serves every FMU package

    class FmuKernelLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """numba's locator for the functions of an FMU's ``solver/kernels.py``."""

        rom2fmu_fmu_kernels = True

        def __init__(self, py_func, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(cache_root() / py_func.__module__.split(".")[0])

        def get_cache_path(self) -> str:
            return self._cache_path

        @classmethod
        def from_function(cls, py_func, py_file: str):
            module = getattr(py_func, "__module__", "") or ""
            if not (module.startswith(FMU_PACKAGE_PREFIX) and module.endswith(".solver.kernels")):
                return None
            return super().from_function(py_func, py_file)

    locators.insert(0, FmuKernelLocator)
    return True
