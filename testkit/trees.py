"""Synthetic arterial trees as svZeroDSolver networks: for tests, benchmarks and demos.

A binary tree of Poiseuille vessels (Murray's law radii, length 10 radii), a pulsatile
inflow, and outlets chosen per leaf (RCR, RESISTANCE or CORONARY). CGS units.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from rom2fmu import physics

EHR = 1e6  # dyn/cm^2, linear wall stiffness Eh/r


def pulsatile_inflow(mean: float = 5.0, points: int = 101, period: float = 1.0) -> dict[str, list[float]]:
    """A smooth systolic-diastolic inflow [mL/s] over one period [s] (t and Q lists)."""
    t = np.linspace(0.0, period, points)
    phase = 2.0 * np.pi * t / period
    q = mean * (1.0 + 1.6 * np.sin(phase) + 0.6 * np.sin(2 * phase + 0.3) - 0.25 * np.cos(3 * phase))
    q[-1] = q[0]
    return {"t": t.tolist(), "Q": q.tolist()}


def binary_tree(levels: int, outlets: str | list[str] = "RCR", stenosis: float | bool = 0.0,
                pts_per_cycle: int = 1000, cycles: int = 10, seed: int | None = None,
                root_radius: float = 1.2, mean_flow: float = 80.0) -> dict[str, Any]:
    """A binary tree with ``2**levels - 1`` vessels and ``2**(levels-1)`` outlets.

    ``outlets``: one of RCR, RESISTANCE, CORONARY, or a list to cycle through (``"mixed"``:
    all three). ``stenosis``: a stenosis coefficient for every vessel, or True for random
    ones (with ``seed``). Outlet resistances are set so that the mean pressure is about
    100 mmHg for ``mean_flow`` mL/s.
    """
    rng = np.random.default_rng(seed)
    kinds = ["RCR", "RESISTANCE", "CORONARY"] if outlets == "mixed" else ([outlets] if isinstance(outlets, str) else outlets)
    n_vessels = 2 ** levels - 1
    vessels, junctions, bcs = [], [], [{"bc_name": "INFLOW", "bc_type": "FLOW",
                                        "bc_values": pulsatile_inflow(mean_flow)}]
    n_leaves = 2 ** (levels - 1)
    r_total = 100.0 * physics.MMHG / mean_flow * n_leaves  # per outlet, so that leaves in parallel give ~100 mmHg
    leaf = 0
    for i in range(n_vessels):
        depth = int(math.log2(i + 1))
        radius = root_radius * 2.0 ** (-depth / 3.0)
        length = 10.0 * radius
        area = math.pi * radius ** 2
        values: dict[str, float] = {
            "R_poiseuille": physics.poiseuille_resistance(physics.BLOOD_VISCOSITY, length, radius),
            "C": physics.capacitance(length, radius, EHR),
            "L": physics.inductance(physics.BLOOD_DENSITY, length, radius),
        }
        if stenosis is True:
            values["stenosis_coefficient"] = float(rng.uniform(0.0, 2.0) * physics.BLOOD_DENSITY / area ** 2)
        elif stenosis:
            values["stenosis_coefficient"] = float(stenosis)
        vessel: dict[str, Any] = {"vessel_id": i, "vessel_name": f"branch{i}_seg0", "vessel_length": length,
                                  "zero_d_element_type": "BloodVessel", "zero_d_element_values": values}
        children = [2 * i + 1, 2 * i + 2]
        bc: dict[str, str] = {}
        if i == 0:
            bc["inlet"] = "INFLOW"
        if children[0] >= n_vessels:
            kind = kinds[leaf % len(kinds)]
            name = f"{kind}_{leaf}"
            bc["outlet"] = name
            bcs.append(_outlet(kind, name, r_total * float(rng.uniform(0.8, 1.2)) if seed is not None else r_total))
            leaf += 1
        else:
            junctions.append({"junction_name": f"J{i}", "junction_type": "NORMAL_JUNCTION",
                              "inlet_vessels": [i], "outlet_vessels": children})
        if bc:
            vessel["boundary_conditions"] = bc
        vessels.append(vessel)
    return {
        "simulation_parameters": {"number_of_cardiac_cycles": cycles, "number_of_time_pts_per_cardiac_cycle": pts_per_cycle,
                                  "output_all_cycles": False},
        "boundary_conditions": bcs, "vessels": vessels, "junctions": junctions,
    }


def _outlet(kind: str, name: str, r_total: float) -> dict[str, Any]:
    if kind == "RCR":
        return {"bc_name": name, "bc_type": "RCR",
                "bc_values": {"Rp": 0.09 * r_total, "C": 1.0 / r_total, "Rd": 0.91 * r_total, "Pd": 0.0}}
    if kind == "RESISTANCE":
        return {"bc_name": name, "bc_type": "RESISTANCE", "bc_values": {"R": r_total, "Pd": 0.0}}
    if kind == "CORONARY":
        t = np.linspace(0.0, 1.0, 21)
        pim = 4000.0 * np.clip(np.sin(2 * np.pi * t), 0.0, None)
        return {"bc_name": name, "bc_type": "CORONARY",
                "bc_values": {"Ra1": 0.32 * r_total, "Ra2": 0.52 * r_total, "Rv1": 0.16 * r_total,
                              "Ca": 0.1 / r_total, "Cc": 0.8 / r_total, "P_v": 0.0,
                              "t": t.tolist(), "Pim": pim.tolist()}}
    raise ValueError(f"unknown outlet kind {kind!r}")
