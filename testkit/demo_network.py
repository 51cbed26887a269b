"""A hand-sized 0D network for the FMU tests and benchmarks (``rom2fmu demo`` builds its FMU
from the built-in geometry instead, through the whole surface pipeline).

``demo_network()``: an idealized aorto-iliac bifurcation (aorta 1.0 cm radius, 10 cm; two
iliacs 0.6 cm, 8 cm), Poiseuille R, C and L from the radii (blood 1.06 g/cm^3, 0.04 P; wall
Eh/r from Olufsen's law with k1 = 2e7 dyn/cm^2, k2 = -22.53 1/cm, k3 = 8.65e5 dyn/cm^2), two
RCR outlets sized for a mean pressure of about 90 mmHg, and an inflow of 74 mL/s mean.
Larger networks for speed measurements: ``testkit.trees.binary_tree``.

The inflow table is sampled on the solver's step grid (one point per time step), so a master
that interpolates the same table linearly and sets input derivatives drives the FMU exactly
as the network's own FLOW condition drives the solver.
"""
from __future__ import annotations

import math
from typing import Any

from rom2fmu import physics
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_from_dict

PERIOD = 1.0  # s
#: Olufsen's wall law with the demo's constants: k1 [dyn/cm^2], k2 [1/cm], k3 [dyn/cm^2]
WALL = (2.0e7, -22.53, 8.65e5)


def _vessel(vessel_id: int, radius_cm: float, length_cm: float, bcs: dict[str, str] | None = None) -> dict[str, Any]:
    values = {
        "R_poiseuille": physics.poiseuille_resistance(physics.BLOOD_VISCOSITY, length_cm, radius_cm),
        "C": physics.capacitance(length_cm, radius_cm, physics.olufsen_eh_over_r(radius_cm, *WALL)),
        "L": physics.inductance(physics.BLOOD_DENSITY, length_cm, radius_cm),
        "stenosis_coefficient": 0.0,
    }
    vessel = {"vessel_id": vessel_id, "vessel_name": f"branch{vessel_id}_seg0", "vessel_length": length_cm,
              "zero_d_element_type": "BloodVessel", "zero_d_element_values": values}
    if bcs:
        vessel["boundary_conditions"] = bcs
    return vessel


def inflow_table(points: int, period: float = PERIOD) -> tuple[list[float], list[float]]:
    """A systolic sin^2 pulse on a 5 mL/s base, 74 mL/s mean, sampled at ``points`` times."""
    times = [period * k / (points - 1) for k in range(points)]
    systole = 0.35 * period
    flows = [5.0 + 395.0 * math.sin(math.pi * t / systole) ** 2 if t < systole else 5.0 for t in times]
    return times, flows


def _network(vessels: list[dict], junctions: list[dict], outlets: list[str], total_resistance: float,
             total_compliance: float, points_per_cycle: int, cycles: int) -> Network:
    times, flows = inflow_table(points_per_cycle)
    n = len(outlets)
    bcs = [{"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"t": times, "Q": flows}}]
    for name in outlets:
        r_out = total_resistance * n
        bcs.append({"bc_name": name, "bc_type": "RCR",
                    "bc_values": {"Rp": 0.09 * r_out, "C": total_compliance / n, "Rd": 0.91 * r_out, "Pd": 0.0}})
    data = {
        "simulation_parameters": {"number_of_cardiac_cycles": cycles,
                                  "number_of_time_pts_per_cardiac_cycle": points_per_cycle,
                                  "steady_initial": True},
        "boundary_conditions": bcs, "vessels": vessels, "junctions": junctions,
    }
    return network_from_dict(data, source="rom2fmu built-in network")


def demo_network(points_per_cycle: int = 1001, cycles: int = 5) -> Network:
    """The idealized aorto-iliac bifurcation (3 vessels, outlets RCR_left_iliac, RCR_right_iliac)."""
    outlets = ["RCR_left_iliac", "RCR_right_iliac"]
    vessels = [_vessel(0, 1.0, 10.0, {"inlet": "INFLOW"}),
               _vessel(1, 0.6, 8.0, {"outlet": outlets[0]}),
               _vessel(2, 0.6, 8.0, {"outlet": outlets[1]})]
    junctions = [{"junction_name": "J0", "junction_type": "NORMAL_JUNCTION",
                  "inlet_vessels": [0], "outlet_vessels": [1, 2]}]
    return _network(vessels, junctions, outlets, 90.0 * physics.MMHG / 74.0, 1.2e-3, points_per_cycle, cycles)
