"""The monolithic reference run: a joined network (``rom2fmu.closed_loop.compose``) stepped by
rom2fmu's solver at a fixed step, the unknowns a co-simulation is compared with recorded."""
from __future__ import annotations

import numpy as np

from rom2fmu.network.model import Network
from rom2fmu.solver.simulator import Simulator


def run_monolithic(network: Network, t_end: float, dt: float, names: list[str],
                   backend: str | None = None) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Step ``network`` to ``t_end`` [s] with step ``dt`` [s] from its initial condition (no steady
    start unless the network asks for one): the times and the unknowns ``names`` (svZeroDSolver's
    names, ``pressure:<a>:<b>``...) at every step, t = 0 included, in the network's units.
    ``backend``: the solver's (``Simulator``'s; default: its choice, which is an FMU's too where
    it carries the step built for this machine, ``rom2fmu info``); the closed-loop heart's ideal
    valves make a run depend on round-off at the steps where they switch, so only the same
    backend gives an FMU's values to round-off."""
    sim = Simulator(network, dt=dt, backend=backend)
    sim.initialize()
    idx = [sim.index(n) for n in names]
    steps = int(round(t_end / dt))
    out = np.empty((steps + 1, len(idx)))
    out[0] = sim.y[idx]
    for k in range(steps):
        sim.step()
        out[k + 1] = sim.y[idx]
    return dt * np.arange(steps + 1), {n: out[:, i] for i, n in enumerate(names)}
