"""Compile the ensemble's numba kernel (``kernels.rows_steps``) into numba's cache once, at
installation, and build it ahead of time.

``python -m rom2fmu.ensemble.warm_up`` (``bootstrap.sh`` runs it after the solver's warm-up)
solves two rows of the solver's warm-up network on the compiled rows path with numba's JIT,
so that a user's first ``rom2fmu ensemble`` in a Dask worker loads the kernel instead of
compiling it (about a minute here); then it builds the kernel ahead of time with the argument
types the JIT compiled it for (``solver/ahead_of_time.py``, ``ROWS_ENTRY_POINTS``), which a
process's main thread loads without importing numba.
"""
from __future__ import annotations

import os
import sys
import time

from ..network.svzerod_reader import network_from_dict
from ..solver import ahead_of_time
from ..solver.warm_up import STENOSED_VESSEL, build_ahead_of_time
from .batch import fixed_cycles
from .compiled_rows import Unavailable, solve_rows


def run_jit() -> str | None:
    """Two rows of ``STENOSED_VESSEL`` on the compiled rows path (numba's JIT where the kernel
    built ahead of time is off, ``ROM2FMU_AOT=0``): None when they ran, else why they could not."""
    network = fixed_cycles(network_from_dict(STENOSED_VESSEL, "<warm-up network>"), None)
    try:
        solve_rows(network, [{}, {}], waveforms=False)  # two rows of the network's own values
    except Unavailable as why:
        return str(why)
    return None


def main() -> int:
    """Compile (or load) the kernel, then build it; 0 when it ran, 1 when the compiled rows
    cannot run here."""
    start = time.perf_counter()
    os.environ["ROM2FMU_AOT"] = "0"  # the JIT runs the kernel, which gives its argument types
    why = run_jit()
    if why is not None:
        print(f"rom2fmu: the compiled ensemble rows cannot run here ({why}); ensembles run as copies", file=sys.stderr)
        return 1
    print(f"rom2fmu: the ensemble's kernel is in numba's cache ({time.perf_counter() - start:.0f} s)")
    build_ahead_of_time("the ensemble's kernel", ahead_of_time.ROWS_KIND,
                        "ensembles import numba's JIT (about 1.3 s more per process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
