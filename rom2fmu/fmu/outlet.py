"""A small outlet-condition FMU: a three-element Windkessel, ``rom2fmu rcr -o out.fmu``.

The outlet is an svZeroDSolver network of its own (a FLOW condition, a zero-resistance vessel,
an RCR) exported by ``rom2fmu.fmu.export.build_fmu``, so it is stepped by the same solver as
the network it closes:

- input ``Q_in`` [mL/s]: the flow into the Windkessel (connect a network FMU's ``Q_<cap>``
  of an outlet exported with ``--outlets external``, or a heart FMU's ``Q_ao``);
- output ``P_in`` [dyn/cm2]: the pressure at its entrance (connect to ``P_<cap>`` or ``P_ao``);
- tunable parameters ``RCR.Rp`` [dyn s/cm5], ``RCR.C`` [cm5/dyn], ``RCR.Rd``, ``RCR.Pd`` [dyn/cm2].

An external outlet of a network FMU takes a pressure and gives a flow, so its boundary model
takes the flow and gives the pressure; ``pressure_input=True`` swaps the port (input ``P_in``,
output ``Q_in``) for masters that drive the Windkessel with a pressure.

Defaults: a typical adult systemic load, Rp 0.05 mmHg s/mL, C 1.6 mL/mmHg, Rd 1.05 mmHg s/mL.
"""
from __future__ import annotations

import os

from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.packaging import BuiltFmu
from rom2fmu.physics import MMHG
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_from_dict
from rom2fmu.progress import Progress

#: name of the Windkessel condition (its parameters are ``RCR.<key>``)
RCR_NAME = "RCR"
SYSTEMIC = {"Rp": 0.05 * MMHG, "C": 1.6 / MMHG, "Rd": 1.05 * MMHG, "Pd": 0.0}


def rcr_network(Rp: float = SYSTEMIC["Rp"], C: float = SYSTEMIC["C"], Rd: float = SYSTEMIC["Rd"],
                Pd: float = SYSTEMIC["Pd"], *, mean_flow: float = 83.3, period: float = 1.0,
                points_per_cycle: int = 1001) -> Network:
    """Inflow -> vessel without resistance -> RCR; ``mean_flow`` [mL/s] sets the FMU's steady start."""
    data = {
        "simulation_parameters": {"number_of_cardiac_cycles": 1, "number_of_time_pts_per_cardiac_cycle":
                                  points_per_cycle, "cardiac_period": period, "steady_initial": True},
        "boundary_conditions": [
            {"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"Q": [mean_flow, mean_flow], "t": [0.0, period]}},
            {"bc_name": RCR_NAME, "bc_type": "RCR", "bc_values": {"Rp": Rp, "C": C, "Rd": Rd, "Pd": Pd}}],
        "vessels": [{"vessel_id": 0, "vessel_name": "outlet", "vessel_length": 1.0,
                     "zero_d_element_type": "BloodVessel", "zero_d_element_values": {"R_poiseuille": 0.0},
                     "boundary_conditions": {"inlet": "INFLOW", "outlet": RCR_NAME}}],
    }
    return network_from_dict(data, source="rom2fmu rcr")


def build_rcr_fmu(output: str | os.PathLike[str], Rp: float = SYSTEMIC["Rp"], C: float = SYSTEMIC["C"],
                  Rd: float = SYSTEMIC["Rd"], Pd: float = SYSTEMIC["Pd"], *, mean_flow: float = 83.3,
                  dt: float = 1e-3, pressure_input: bool = False, with_loader: bool = True,
                  progress: Progress | None = None) -> BuiltFmu:
    """Write the Windkessel FMU to ``output`` (atomically); ``dt`` is its internal step [s]."""
    network = rcr_network(Rp, C, Rd, Pd, mean_flow=mean_flow, period=1.0, points_per_cycle=int(round(1.0 / dt)) + 1)
    return build_fmu(network, output, source="rom2fmu rcr", inlet_pressure=pressure_input,
                     with_loader=with_loader, progress=progress)
