"""A whole svZeroDSolver run: steady start, cycles, cycle-to-cycle convergence, output table
(its files: :mod:`results`).

The loop reproduces the reference's (which states it keeps, when, and how the times of the
last cycle are shifted), so that its results and ours can be compared row by row.
"""
from __future__ import annotations

import math

import numpy as np

from ..network.model import Network
from ..network.topology import blocks
from .results import ResultTable
from .simulator import Simulator

#: block types written in the vessel-based output, as the reference writes them
VESSEL_OUTPUT_TYPES = ("BloodVessel", "BloodVesselCRL", "ChamberSphere", "LinearElastanceChamber", "PiecewiseValve")
VESSEL_COLUMNS = ("flow_in", "flow_out", "pressure_in", "pressure_out")
#: time steps run in one call (``Simulator.run_steps``: on the compiled path one kernel call)
CHUNK_STEPS = 1000


def _cycle_settings(network: Network, sim: Simulator) -> tuple[int, int]:
    """(time points per cycle, number of cycles), as the reference chooses them."""
    sp = network.simulation_parameters
    if sp.coupled_simulation:
        return sp.number_of_time_pts, 1
    pts, cycles = sp.number_of_time_pts_per_cardiac_cycle, sp.number_of_cardiac_cycles
    rcrs = [bc for bc in network.boundary_conditions if bc.type == "RCR"]
    if sp.use_cycle_to_cycle_error and rcrs:
        tau = max(_scalar(bc.values["Rd"]) * _scalar(bc.values["C"]) for bc in rcrs)
        cycles = int(math.ceil(-tau / sim.period * math.log(sp.sim_cycle_to_cycle_percent_error / 100.0)))
    return pts, cycles


def _scalar(value) -> float:
    return float(value[0] if isinstance(value, list) else value)


def _cap_dofs(network: Network, sim: Simulator) -> list[tuple[int, int]]:
    """(flow, pressure) unknowns at the vessel caps, as the reference's cycle-to-cycle check picks them."""
    out = []
    for v in network.vessels:
        if v.outlet_bc is not None:  # the reference's vessel type ends as "outlet" when both are set
            p, q = sim.index(f"pressure:{v.name}:{v.outlet_bc}"), sim.index(f"flow:{v.name}:{v.outlet_bc}")
        elif v.inlet_bc is not None:
            p, q = sim.index(f"pressure:{v.inlet_bc}:{v.name}"), sim.index(f"flow:{v.inlet_bc}:{v.name}")
        else:
            continue
        out.append((q, p))
    return out


def _converged(states: list[np.ndarray], pts: int, caps: list[tuple[int, int]], tol: float) -> bool:
    ys = np.array(states)
    for q, p in caps:
        for k in (q, p):
            prev, last = ys[:pts, k].sum() / pts, ys[pts - 1:, k].sum() / pts
            if abs((last - prev) / prev) > tol:
                return False
    return True


def run(network: Network, progress=None, backend: str | None = None) -> tuple[Simulator, np.ndarray, np.ndarray, np.ndarray]:
    """Simulate as the reference does: returns the simulator and the kept times, y and ydot
    (``backend``: see ``Simulator``)."""
    sp = network.simulation_parameters
    sim = Simulator(network, backend=backend)
    pts, cycles = _cycle_settings(network, sim)
    num_steps = (pts - 1) * cycles + 1 if not sp.coupled_simulation else pts
    if progress is not None:
        progress.stage(f"simulating {num_steps - 1} time steps")
    sim.initialize()
    times: list[np.ndarray] = []
    ys: list[np.ndarray] = []
    yds: list[np.ndarray] = []
    all_cycles, interval = sp.output_all_cycles, sp.output_interval
    start_last = num_steps - pts

    if all_cycles or start_last <= 0:
        times.append(np.zeros(1))
        ys.append(sim.y[None, :].copy())
        yds.append(sim.ydot[None, :].copy())
    c2c = sp.use_cycle_to_cycle_error and not sp.coupled_simulation
    two = 2 * (pts - 1) + 1
    window: list[np.ndarray] = []
    time, counter = 0.0, 0

    def advance(first: int, last: int, collect: bool, report: bool) -> None:
        """Steps i = first..last of a cycle loop, keeping states as the reference does: step
        i starts at the clock (``time``, then dt (i - 1)) and ends at dt i. Their states go
        into the cycle-to-cycle ``window`` when ``collect``; ``report``: to ``progress``."""
        nonlocal time, counter
        for lo in range(first, last + 1, CHUNK_STEPS):
            hi = min(lo + CHUNK_STEPS - 1, last)
            starts = sim.dt * np.arange(lo - 1, hi, dtype=float)
            starts[0] = time
            states, rates = sim.run_steps(starts)
            kept = []
            for i in range(lo, hi + 1):
                counter += 1
                if counter == interval or (not all_cycles and i == start_last):
                    if all_cycles or i >= start_last:
                        kept.append(i)
                    counter = 0
            if kept:
                rows = np.array(kept) - lo
                times.append(sim.dt * np.array(kept, dtype=float))
                ys.append(states[rows])
                yds.append(rates[rows])
            if collect:
                window.extend(states)
            time = sim.dt * hi
            if report and progress is not None:
                progress.update(hi / num_steps)

    opens = num_steps - two + 1  # the cycle-to-cycle window: the state before this step on
    if c2c and 1 <= opens < num_steps:
        advance(1, opens - 1, False, True)
        window.append(sim.y.copy())
        advance(opens, num_steps - 1, True, True)
    else:
        advance(1, num_steps - 1, False, True)
    has_rcr = any(bc.type == "RCR" for bc in network.boundary_conditions)
    if c2c and not has_rcr:
        caps = _cap_dofs(network, sim)
        tol = sp.sim_cycle_to_cycle_percent_error / 100.0
        while not _converged(window, pts, caps, tol):
            window = window[pts - 1:]
            advance(1, pts - 1, True, False)  # the reference restarts its clock each extra cycle
    if progress is not None:
        progress.done()
    t = np.concatenate(times)
    if not all_cycles and t.size:
        t = t - t[0]
    return sim, t, np.concatenate(ys), np.concatenate(yds)


def simulate_network(network: Network, progress=None, backend: str | None = None) -> ResultTable:
    """Run ``network`` and return svZeroDSolver's output table for its output options
    (``backend``: which path runs the Newton step, see ``Simulator``)."""
    sim, t, ys, yds = run(network, progress, backend)
    return result_table(network, sim, t, ys, yds)


def result_table(network: Network, sim: Simulator, t: np.ndarray, ys: np.ndarray, yds: np.ndarray) -> ResultTable:
    sp = network.simulation_parameters
    mean, deriv = sp.output_mean_only, sp.output_derivative
    if sp.output_variable_based:
        series = [(name, [k]) for k, name in enumerate(sim.variable_names)]
        value_cols = ["y"]
    else:
        series = []
        for spec in blocks(network):
            if spec.type in VESSEL_OUTPUT_TYPES:
                local = sim.block_unknowns(spec.name)
                idx = [local[n] for n in ("Q_in", "Q_out", "P_in", "P_out")]
                series.append((spec.name, idx))
        value_cols = list(VESSEL_COLUMNS)
    names: list[str] = []
    time_col: list[np.ndarray] = []
    values = {c: [] for c in value_cols}
    rates = {c: [] for c in value_cols}
    for name, idx in series:
        n = 1 if mean else t.size
        names += [name] * n
        time_col.append(np.full(1, np.nan) if mean else t)
        for c, k in zip(value_cols, idx):
            values[c].append(np.array([ys[:, k].mean()]) if mean else ys[:, k])
            rates[c].append(np.array([yds[:, k].mean()]) if mean else yds[:, k])
    columns: dict[str, np.ndarray] = {"name": np.array(names, dtype=object), "time": _cat(time_col)}
    for c in value_cols:
        columns[c] = _cat(values[c])
    if deriv:
        for c in value_cols:
            columns["ydot" if c == "y" else f"d_{c}"] = _cat(rates[c])
    return ResultTable(columns)


def _cat(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0)
