"""Compile the ensemble's numba kernel (``kernels.rows_steps``) into numba's cache once, at
installation.

``python -m rom2fmu.ensemble.warm_up`` (``bootstrap.sh`` runs it after the solver's warm-up)
solves two rows of the solver's warm-up network on the compiled rows path, so that a user's
first ``rom2fmu ensemble`` loads the kernel instead of compiling it (about a minute here).
"""
from __future__ import annotations

import sys
import time

from ..network.svzerod_reader import network_from_dict
from ..solver.warm_up import STENOSED_VESSEL
from .batch import fixed_cycles
from .compiled_rows import Unavailable, solve_rows


def main() -> int:
    """Compile (or load) the kernel; 0 when it ran, 1 when the compiled rows cannot run here."""
    start = time.perf_counter()
    network = fixed_cycles(network_from_dict(STENOSED_VESSEL, "<warm-up network>"), None)
    try:
        solve_rows(network, [{}, {}], waveforms=False)  # two rows of the network's own values
    except Unavailable as why:
        print(f"rom2fmu: the compiled ensemble rows cannot run here ({why}); ensembles run as copies", file=sys.stderr)
        return 1
    print(f"rom2fmu: the ensemble's kernel is in numba's cache ({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
