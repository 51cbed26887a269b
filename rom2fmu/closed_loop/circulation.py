"""The whole circulation's heart: svZeroDSolver's ClosedLoopHeartAndPulmonary with a venous return port.

The block (``rom2fmu.solver.blocks.heart``, Sankaran et al. 2012) holds both atria and
ventricles, the four valves and an RC pulmonary bed; its inlet takes the systemic venous
return into the right atrium, its outlet gives the aortic flow. Alone (the heart FMU of
``rom2fmu heart --model closed-loop``, ``circulation_heart_network``) it is

    ven (FLOW, the venous return) -> heart_vein -> venous_return (ClosedLoopRCR without R or C)
        -> CLH (ClosedLoopHeartAndPulmonary) -> heart_root (R_root) -> ao (PRESSURE, the aortic pressure)

(``heart_vein`` is a vessel without resistance: svZeroDSolver attaches conditions to vessels
only, and drains into the heart only through closed-loop conditions). ``heart_root`` is the
aorta's characteristic impedance between the block's aortic compliance ``Cpa`` and the port, as
in the left heart (``rom2fmu.closed_loop.heart``): without it a stiff patient network's inlet
sits right on the valve, and the pulse pressure goes to 80-95 mmHg (systolic 160-180 mmHg on
VMR networks, seen while building this).

Joined to an arterial network (``circulation_network``), the heart's root feeds the network's
inlet vessel through the junction ``J_heart_aorta`` and every outlet of the network drains into
the right atrium: an RCR outlet becomes a ``ClosedLoopRCR`` with the same Rp, C, Rd whose
distal pressure is the right-atrial pressure instead of its ``Pd``, a RESISTANCE outlet a
``ClosedLoopRCR`` with Rp = R and no C or Rd. That is how svZeroDSolver closes a loop, and the
joined network is plain svZeroDSolver input (tests/test_circulation.py solves it with svzerod).
The systemic veins are the outlets' distal resistances and compliances. The blood volume is
what the start holds: the network at the steady state with about ``P_ao_initial`` at its
inlet, the chambers at ``V_RA``..., the pulmonary bed at ``P_pul``.

Parameters are in CGS (dyn/cm2, mL, s) as in every rom2fmu network; ``PARAMETERS`` lists them
with their units and the reference's values (svZeroDSolver's test case, in mmHg and mL), and
the defaults give, into a typical systemic load (Rp 0.05 mmHg s/mL, C 1.6 mL/mmHg, Rd 1.05 mmHg
s/mL), a cardiac output of 4.9 L/min and an aortic pressure of 112/81 mmHg
(tests/test_circulation.py).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from rom2fmu.closed_loop.compose import initialized_state, inlet_condition, port_vessel, renamed_unknowns
from rom2fmu.errors import InputError
from rom2fmu.fmu.interface import build_interface
from rom2fmu.network.model import BoundaryCondition, ClosedLoopHeart, Junction, Network, SimulationParameters, Vessel
from rom2fmu.network.topology import HEART_INLET, HEART_NAME, HEART_OUTLET
from rom2fmu.physics import MMHG

log = logging.getLogger("rom2fmu")

#: block names of the heart alone (``CLH`` is the solver's name of the heart block)
VEN, VEIN, RETURN, ROOT, AORTA = "ven", "heart_vein", "venous_return", "heart_root", "ao"
#: the junction between the heart's root and a network's inlet vessel
ROOT_JUNCTION = "J_heart_aorta"

#: unit -> factor from the reference's mmHg, mL, s to CGS
_FACTOR = {None: 1.0, "mL": 1.0, "1/mL": 1.0, "dyn/cm2": MMHG, "dyn/cm5": MMHG, "dyn.s/cm5": MMHG,
           "dyn.s2/cm5": MMHG, "cm5/dyn": 1.0 / MMHG}

#: svZeroDSolver parameter of ClosedLoopHeartAndPulmonary -> (unit, default in mmHg / mL / s, description).
#: The defaults are svZeroDSolver's closed-loop test case (59 beats/min) with the left
#: ventricle's elastance 1.5 times the case's and the aortic compliance a proximal aorta's
#: (0.35 mL/mmHg, as the left heart's root), retuned for 75 beats/min into a typical systemic load.
PARAMETERS: dict[str, tuple[str | None, float, str]] = {
    "Tsa": (None, 0.40742, "atrial systole as a fraction of the period"),
    "tpwave": (None, 8.976868, "start of the P wave: period / tpwave into the cycle"),
    "Erv_s": ("dyn/cm5", 2.125279, "right-ventricular elastance scale (x the normalised Fourier elastance)"),
    "Elv_s": ("dyn/cm5", 4.69, "left-ventricular elastance scale (x the normalised Fourier elastance)"),
    "iml": (None, 0.509365, "scale of the left ventricle's pressure on left coronary beds"),
    "imr": (None, 0.806369, "scale of the right ventricle's pressure on right coronary beds"),
    "Lra_v": ("dyn.s2/cm5", 0.000217032, "tricuspid valve inertance"),
    "Rra_v": ("dyn.s/cm5", 0.007887459, "tricuspid valve resistance"),
    "Lrv_a": ("dyn.s2/cm5", 0.000186865, "pulmonary valve inertance"),
    "Rrv_a": ("dyn.s/cm5", 0.035061704, "pulmonary valve resistance"),
    "Lla_v": ("dyn.s2/cm5", 0.000351787, "mitral valve inertance"),
    "Rla_v": ("dyn.s/cm5", 0.005310825, "mitral valve resistance"),
    "Llv_a": ("dyn.s2/cm5", 0.000110776, "aortic valve inertance"),
    "Rlv_ao": ("dyn.s/cm5", 0.034320234, "aortic valve resistance"),
    "Vrv_u": ("mL", 9.424629, "right-ventricular unstressed volume"),
    "Vlv_u": ("mL", 5.606007, "left-ventricular unstressed volume"),
    "Rpd": ("dyn.s/cm5", 0.098865401, "pulmonary vascular resistance"),
    "Cp": ("cm5/dyn", 1.090989, "pulmonary compliance"),
    "Cpa": ("cm5/dyn", 0.35, "aortic compliance at the heart's outlet"),
    "Kxp_ra": ("dyn/cm2", 9.22244, "right-atrial passive pressure scale"),
    "Kxv_ra": ("1/mL", 0.004837, "right-atrial passive stiffness exponent"),
    "Kxp_la": ("dyn/cm2", 9.194992, "left-atrial passive pressure scale"),
    "Kxv_la": ("1/mL", 0.008067, "left-atrial passive stiffness exponent"),
    "Emax_ra": ("dyn/cm5", 0.208858, "right-atrial active elastance"),
    "Emax_la": ("dyn/cm5", 0.303119, "left-atrial active elastance"),
    "Vaso_ra": ("mL", 4.848742, "right-atrial unstressed volume"),
    "Vaso_la": ("mL", 9.355754, "left-atrial unstressed volume"),
}

#: parameters that scale coronary beds (ClosedLoopCoronary conditions) only: not an FMU's
CORONARY_ONLY = ("iml", "imr")

#: the heart's start: unknown of the CLH block -> (unit, value in mmHg / mL); the case's
#: volumes 1.15 times (the blood a resting adult's loop holds with a typical systemic load)
START: dict[str, tuple[str, float]] = {
    "V_RA": ("mL", 44.2), "V_RV": ("mL", 110.5), "V_LA": ("mL", 44.2), "V_LV": ("mL", 110.5),
    "P_pul": ("dyn/cm2", 12.0),
}


def default_values() -> dict[str, float]:
    """``PARAMETERS``' defaults in CGS."""
    return {key: value * _FACTOR[unit] for key, (unit, value, _) in PARAMETERS.items()}


def default_start() -> dict[str, float]:
    """``START`` in CGS."""
    return {key: value * _FACTOR[unit] for key, (unit, value) in START.items()}


@dataclass
class CirculationParameters:
    """The closed-loop heart's values, CGS (dyn/cm2, mL, s).

    ``values``: ClosedLoopHeartAndPulmonary parameters (``PARAMETERS``; missing keys take the
    defaults); ``start``: the chambers' volumes [mL] and pulmonary pressure [dyn/cm2] at t = 0
    (``START``; missing keys likewise);
    ``start_flow`` [mL/s]: the venous return the heart alone starts with; ``P_ao_initial``
    [dyn/cm2]: the aortic pressure the loop starts at (the heart alone's port; a network joined
    to it starts at the steady state with about that pressure at its inlet, which sets the blood
    volume of the loop whatever the network's resistance).
    """

    period: float = 0.8  #: s (75 beats/min)
    values: dict[str, float] = field(default_factory=default_values)
    start: dict[str, float] = field(default_factory=default_start)
    R_root: float = 0.04 * MMHG  #: dyn s/cm5, aortic root resistance (the aorta's characteristic impedance)
    start_flow: float = 83.3  #: mL/s (5 L/min)
    P_ao_initial: float = 94.0 * MMHG  #: dyn/cm2
    points_per_cycle: int = 801  #: internal time steps per cycle + 1 (1 ms at 0.8 s)

    def check(self, source: str = "closed-loop heart parameters") -> None:
        """InputError naming the first unknown key or value that is not finite and positive."""
        unknown = sorted(set(self.values) - set(PARAMETERS)) + sorted(set(self.start) - set(START))
        if unknown:
            raise InputError(f"{source}: {unknown[0]}: not a ClosedLoopHeartAndPulmonary value or start; "
                             f"use one of {', '.join([*PARAMETERS, *START])}")
        scalars = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("values", "start")}
        for name, value in {**scalars, **self.values, **self.start}.items():
            if not math.isfinite(value) or value <= 0.0:
                raise InputError(f"{source}: {name}: {value} must be a finite number > 0; give a positive value")
        if self.values.get("Tsa", PARAMETERS["Tsa"][1]) >= 1.0:
            raise InputError(f"{source}: Tsa: {self.values['Tsa']} is the atrial systole as a fraction of the "
                             f"period; give a value below 1")


def _constant(key: str, value: float, period: float) -> dict[str, list[float]]:
    return {key: [value, value], "t": [0.0, period]}


def _heart_block(p: CirculationParameters, outlet: str) -> ClosedLoopHeart:
    return ClosedLoopHeart(cardiac_cycle_period=p.period, outlet_blocks=[outlet],
                           parameters={**default_values(), **p.values})


def _simulation(p: CirculationParameters) -> SimulationParameters:
    # residuals are pressures of 1e5 dyn/cm2: Newton stalls near 1e-8, stop at 1e-6 dyn/cm2
    return SimulationParameters(number_of_cardiac_cycles=10, number_of_time_pts_per_cardiac_cycle=int(
        p.points_per_cycle), cardiac_period=p.period, steady_initial=False, absolute_tolerance=1e-6)


def _heart_start(p: CirculationParameters) -> dict[str, float]:
    """The chambers' start, and the right atrium's pressure at rest (its passive curve at V_RA)."""
    v, start = {**default_values(), **p.values}, {**default_start(), **p.start}
    p_ra = v["Kxp_ra"] * (math.exp((start["V_RA"] - v["Vaso_ra"]) * v["Kxv_ra"]) - 1.0)
    return {**{f"{key}:{HEART_NAME}": value for key, value in start.items()},
            f"pressure:{HEART_INLET}:{HEART_NAME}": p_ra}


def _root(p: CirculationParameters, vessel_id: int, outlet_bc: str | None = None) -> Vessel:
    return Vessel(vessel_id, ROOT, "BloodVessel", {"R_poiseuille": p.R_root}, outlet_bc=outlet_bc, length=1.0)


def circulation_heart_network(p: CirculationParameters | None = None) -> Network:
    """The heart alone: venous return ``ven`` (FLOW, ``start_flow``) in, aortic pressure ``ao``
    (PRESSURE, ``P_ao_initial``) out."""
    p = p or CirculationParameters()
    p.check()
    return Network(
        simulation_parameters=_simulation(p),
        boundary_conditions=[
            BoundaryCondition(VEN, "FLOW", _constant("Q", p.start_flow, p.period)),
            BoundaryCondition(RETURN, "ClosedLoopRCR", {"Rp": 0.0, "C": 0.0, "Rd": 0.0, "closed_loop_outlet": True}),
            BoundaryCondition(AORTA, "PRESSURE", _constant("P", p.P_ao_initial, p.period))],
        vessels=[Vessel(0, VEIN, "BloodVessel", {"R_poiseuille": 0.0}, inlet_bc=VEN, outlet_bc=RETURN, length=1.0),
                 _root(p, 1, outlet_bc=AORTA)],
        closed_loop_heart=_heart_block(p, ROOT),
        initial_condition={**_heart_start(p), f"pressure:{HEART_OUTLET}:{ROOT}": p.P_ao_initial,
                           f"pressure:{ROOT}:{AORTA}": p.P_ao_initial})


def is_circulation_heart(network: Network) -> bool:
    """Whether ``network`` is a closed-loop heart alone (``circulation_heart_network``'s shape)."""
    names = {bc.name for bc in network.boundary_conditions}
    return network.closed_loop_heart is not None and {VEN, AORTA} <= names


def parameters_of(heart: Network) -> CirculationParameters:
    """The parameters a closed-loop heart network was made with (e.g. a heart FMU's)."""
    if not is_circulation_heart(heart):
        raise InputError("heart: not a closed-loop heart (rom2fmu heart --model closed-loop); give one")
    block = heart.closed_loop_heart
    ven = heart.boundary_condition(VEN).values["Q"]
    ao = heart.boundary_condition(AORTA).values["P"]
    start = {key: float(heart.initial_condition[f"{key}:{HEART_NAME}"]) for key in START}
    sim = heart.simulation_parameters
    return CirculationParameters(
        period=float(block.cardiac_cycle_period), values={k: float(v) for k, v in block.parameters.items()},
        start=start, start_flow=float(ven[0] if isinstance(ven, list) else ven),
        P_ao_initial=float(ao[0] if isinstance(ao, list) else ao),
        points_per_cycle=int(sim.number_of_time_pts_per_cardiac_cycle))


def _draining(bc: BoundaryCondition, source: str) -> dict[str, Any]:
    """The ClosedLoopRCR values that drain outlet ``bc`` into the right atrium."""
    v = bc.values
    if bc.type == "RCR":
        values = {"Rp": v["Rp"], "C": v["C"], "Rd": v["Rd"]}
        distal = v.get("Pd", 0.0)
    elif bc.type == "RESISTANCE":
        values = {"Rp": v["R"], "C": 0.0, "Rd": 0.0}
        distal = v.get("Pd", 0.0)
    elif bc.type == "ClosedLoopRCR":
        return {**v, "closed_loop_outlet": True}
    else:
        raise InputError(f"{source}: boundary condition {bc.name}: a {bc.type} outlet cannot drain into the "
                         f"closed-loop heart; give the network RCR or RESISTANCE outlets")
    if any(not isinstance(x, (int, float)) for x in values.values()):
        raise InputError(f"{source}: boundary condition {bc.name}: time-varying values cannot drain into the "
                         f"closed-loop heart; give constant Rp, C, Rd")
    if isinstance(distal, (int, float)) and distal != 0.0:
        log.warning("%s: outlet %s: its distal pressure Pd %.4g dyn/cm2 becomes the right-atrial pressure in "
                    "the closed loop", source, bc.name, distal)
    return {**values, "closed_loop_outlet": True}


#: unknowns of an RCR -> of the ClosedLoopRCR that replaces it
_RCR_INTERNAL = "pressure_c"


def _steady_start(network: Network, inlet: str, flow: float, pressure: float, node: str) -> dict[str, float]:
    """The network's steady state for the inflow that puts about ``pressure`` at its inlet node:
    the state for ``flow`` scaled once by the pressure ratio (exact for a linear network)."""
    first = initialized_state(network, {inlet: flow})
    if not first[node] > 0.0:
        return first
    return initialized_state(network, {inlet: flow * pressure / first[node]})


def circulation_network(arterial: Network, heart: CirculationParameters | Network | None = None, *,
                        source: str = "arterial network") -> Network:
    """The closed-loop heart and an arterial network as ONE svZeroDSolver network.

    ``heart``: its parameters (default ``CirculationParameters()``) or the heart alone
    (``circulation_heart_network``, e.g. a heart FMU's). The heart's outlet feeds the vessel of
    the network's inlet condition (dropped); every outlet condition drains into the right atrium
    (module docstring). Timing and time step are the heart's; the start is the network's
    steady state with about ``P_ao_initial`` at its inlet, and the heart's ``start``."""
    p = parameters_of(heart) if isinstance(heart, Network) else (heart or CirculationParameters())
    p.check()
    inlet = inlet_condition(arterial, source)
    inlet_vessel, _ = port_vessel(arterial, inlet, source)
    iface = build_interface(arterial, source=source)
    steady = _steady_start(iface.network, inlet, p.start_flow, p.P_ao_initial, f"pressure:{inlet}:{inlet_vessel}")
    outlets = set(iface.outlet_bcs)
    bcs = []
    for bc in arterial.boundary_conditions:
        if bc.name == inlet:
            continue
        if bc.name in outlets:
            bc = BoundaryCondition(bc.name, "ClosedLoopRCR", _draining(bc, source))
        bcs.append(bc)
    vessels = [replace(v, inlet_bc=None) if v.name == inlet_vessel else v for v in arterial.vessels]
    vessels.append(_root(p, max(v.id for v in vessels) + 1))
    heart_start = _heart_start(p)
    start = {}
    for key, value in renamed_unknowns(steady, {inlet: ROOT_JUNCTION}).items():
        kind, *blocks = key.split(":")
        start[f"P_c:{blocks[0]}" if kind == _RCR_INTERNAL else key] = value
    # the heart's aortic compliance at the network's inlet pressure, its valve shut
    p_in = start[f"pressure:{ROOT_JUNCTION}:{inlet_vessel}"]
    for node in (f"{HEART_NAME}:{HEART_OUTLET}", f"{HEART_OUTLET}:{ROOT}", f"{ROOT}:{ROOT_JUNCTION}"):
        start[f"pressure:{node}"], start[f"flow:{node}"] = p_in, 0.0
    for bc in outlets:
        start[f"pressure:{bc}:{HEART_INLET}"] = heart_start[f"pressure:{HEART_INLET}:{HEART_NAME}"]
        start[f"flow:{bc}:{HEART_INLET}"] = steady.get(f"flow:{port_vessel(arterial, bc, source)[0]}:{bc}", 0.0)
    root = Junction(ROOT_JUNCTION, "NORMAL_JUNCTION", [ROOT], [inlet_vessel])
    return Network(simulation_parameters=_simulation(p), boundary_conditions=bcs, vessels=vessels,
                   junctions=arterial.junctions + [root], chambers=list(arterial.chambers),
                   valves=list(arterial.valves), closed_loop_heart=_heart_block(p, ROOT),
                   initial_condition={**start, **heart_start}, extra=arterial.extra)
