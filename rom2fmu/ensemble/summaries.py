"""Per-row summaries of a run: pressure and flow at every cap over the last cardiac cycle.

A cap is a boundary condition attached to a vessel end (the inflow and every outlet). Its
pressure and flow are the unknowns of the node between the vessel and the condition
(``pressure:<vessel>:<cap>`` at an outlet, ``pressure:<cap>:<vessel>`` at the inlet): the
vessel's ``pressure_out``/``flow_out`` (``pressure_in``/``flow_in``) in svZeroDSolver's output.

Columns ``P_<cap>_min``, ``P_<cap>_mean``, ``P_<cap>_max`` [dyn/cm^2 in CGS networks; the
maximum and minimum of an outlet pressure are its systolic and diastolic values] and
``Q_<cap>_...`` [mL/s], over the time points of the last cycle that svZeroDSolver writes (both
ends included); the mean is the plain mean of those points, as its ``output_mean_only`` takes it.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..network.model import Network

STATISTICS = ("min", "mean", "max")
QUANTITIES = ("P", "Q")


@dataclass(frozen=True)
class Cap:
    """A cap: its name (the boundary condition's) and its node's unknowns, by variable name."""

    name: str
    pressure: str
    flow: str


def caps(network: Network, rename: Callable[[str], str] = str) -> list[Cap]:
    """The caps of ``network`` in vessel order; ``rename`` maps block names (for a copy of the network)."""
    out = []
    for v in network.vessels:
        for bc, up, down in ((v.inlet_bc, v.inlet_bc, v.name), (v.outlet_bc, v.name, v.outlet_bc)):
            if bc is not None:
                node = f"{rename(up)}:{rename(down)}"
                out.append(Cap(bc, f"pressure:{node}", f"flow:{node}"))
    return out


def summary_columns(cap_list: list[Cap]) -> list[str]:
    """The summary column names, quantity by quantity, cap by cap, statistic by statistic."""
    return [f"{q}_{c.name}_{s}" for q in QUANTITIES for c in cap_list for s in STATISTICS]


def summarise(pressure: np.ndarray, flow: np.ndarray) -> np.ndarray:
    """(rows, columns) summaries from (time points, rows, caps) pressures and flows, in the
    order of ``summary_columns``."""
    parts = []
    for series in (pressure, flow):
        stats = np.stack([series.min(axis=0), series.mean(axis=0), series.max(axis=0)], axis=-1)  # rows, caps, 3
        parts.append(stats.reshape(stats.shape[0], -1))
    return np.concatenate(parts, axis=1)


def summaries_of_table(network: Network, table) -> dict[str, float]:
    """The same summaries from a vessel-based result table of one run (``rom2fmu.simulate``'s
    ``ResultTable`` or svzerod's DataFrame: ``name`` and ``pressure_in``... columns), read from
    the cap vessels' columns: what a single run says, to compare an ensemble's row with."""
    names = np.asarray(table["name"])
    out: dict[str, float] = {}
    found: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for v in network.vessels:
        rows = names == v.name
        for cap, end in ((v.inlet_bc, "in"), (v.outlet_bc, "out")):
            if cap is not None:
                found[cap] = (np.asarray(table[f"pressure_{end}"], dtype=float)[rows],
                              np.asarray(table[f"flow_{end}"], dtype=float)[rows])
    for q, k in zip(QUANTITIES, (0, 1)):
        for cap, series in found.items():
            values = series[k]
            out.update({f"{q}_{cap}_min": float(values.min()), f"{q}_{cap}_mean": float(values.mean()),
                        f"{q}_{cap}_max": float(values.max())})
    return out
