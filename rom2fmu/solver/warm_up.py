"""Compile the solver's numba kernels into numba's cache once, at installation.

``python -m rom2fmu.solver.warm_up`` (``bootstrap.sh`` runs it) takes a few steps of a
one-vessel network with a stenosis on the compiled path, one at a time (the FMU's calls) and
in runs (``simulate``'s), so that a user's first compiled run loads the
kernels (about a second) instead of compiling them (about a minute). The kernels' argument
types are the same for every network, so one tiny network compiles what all of them use.
Then the single run's entry points are built ahead of time (``ahead_of_time.py``), so that a
run loads them without importing numba. An FMU's copy of the solver has its own cache
(``kernel_cache.py``), filled at its first start;
the ensemble's kernel has its warm-up in ``rom2fmu.ensemble.warm_up``.
"""
from __future__ import annotations

import os
import sys
import time

import numpy as np

from ..network.svzerod_reader import network_from_dict
from . import ahead_of_time
from .block import Context
from .compiled import compiled_unavailable
from .simulator import Simulator

#: the network whose few steps compile the kernels (the ensemble's warm-up runs it too)
STENOSED_VESSEL = {
    "boundary_conditions": [
        {"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"Q": [5.0, 6.0, 5.0], "t": [0.0, 0.5, 1.0]}},
        {"bc_name": "OUT", "bc_type": "RESISTANCE", "bc_values": {"Pd": 100.0, "R": 100.0}},
    ],
    "simulation_parameters": {"number_of_cardiac_cycles": 1, "number_of_time_pts_per_cardiac_cycle": 11},
    "vessels": [{
        "boundary_conditions": {"inlet": "INFLOW", "outlet": "OUT"}, "vessel_id": 0, "vessel_length": 1.0,
        "vessel_name": "branch0_seg0", "zero_d_element_type": "BloodVessel",
        "zero_d_element_values": {"R_poiseuille": 100.0, "C": 1e-4, "stenosis_coefficient": 10.0},
    }],
}


def run_jit() -> bool:
    """A few steps of ``STENOSED_VESSEL`` on numba's JIT, one at a time (as a small and as a
    large network takes them), in a run and a factorisation: every entry point the single run
    calls compiles (or loads from the cache). The step built ahead of time must be off
    (``ROM2FMU_AOT=0``). False when numba failed to compile and the step was redone on numpy
    (logged)."""
    sim = Simulator(network_from_dict(STENOSED_VESSEL, "<warm-up network>"), backend="numba")
    sim.initialize()
    sim.step()
    sim.integrator.compiled.keeps_workspace = True  # a large network's single step
    sim.step()
    sim.run_steps(sim.t + sim.dt * np.arange(1, 4, dtype=float))
    sim.integrator.factorise(sim.y, sim.ydot, Context(sim.t, False, sim.period), sim.dt)
    return sim.backend == "numba"


def jit_signatures(kind: str = "") -> dict[str, object]:
    """The argument types the JIT compiled each of ``ahead_of_time.entry_points(kind)`` for
    (after ``run_jit``, or the ensemble's)."""
    from . import kernels  # noqa: PLC0415 - imports numba

    return {name: getattr(kernels, name).nopython_signatures[0] for name in ahead_of_time.entry_points(kind)}


def build_ahead_of_time(what: str, kind: str, without: str) -> None:
    """Build the module of ``kind`` (``ahead_of_time.build``) from the types the JIT compiled its
    entry points for, and say so; where it cannot be built (pycc missing in a later numba, no C
    compiler) say why and ``without``, what runs instead."""
    start = time.perf_counter()
    try:
        built = ahead_of_time.build(jit_signatures(kind), kind=kind)
    except Exception as err:  # the JIT serves
        print(f"rom2fmu: {what} was not built ahead of time ({type(err).__name__}: {err}); {without}", file=sys.stderr)
        return
    print(f"rom2fmu: {what} is built ahead of time in {built.name} ({time.perf_counter() - start:.0f} s)")


def main() -> int:
    """Compile (or load) the kernels; 0 when they ran, 1 when numba cannot run here."""
    start = time.perf_counter()
    sim = Simulator(network_from_dict(STENOSED_VESSEL, "<warm-up network>"), backend="numpy")
    reason = compiled_unavailable(sim.assembly)
    if reason is not None:
        print(f"rom2fmu: the compiled solver cannot run here ({reason}); runs take the numpy path", file=sys.stderr)
        return 1
    os.environ["ROM2FMU_AOT"] = "0"  # the JIT runs the entry points, which gives their argument types
    if not run_jit():
        print("rom2fmu: the compiled solver did not compile here; runs take the numpy path", file=sys.stderr)
        return 1
    print(f"rom2fmu: the compiled solver's kernels are in numba's cache ({time.perf_counter() - start:.0f} s)")
    build_ahead_of_time("the Newton step", "", "compiled runs import numba's JIT (about 0.6 s more per process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
