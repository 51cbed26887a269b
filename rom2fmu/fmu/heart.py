"""A left-heart FMU for closed loops: ``build_heart_fmu("heart.fmu")``, ``rom2fmu heart -o heart.fmu``.

The heart is an ordinary svZeroDSolver network built from the solver's own blocks::

    VENOUS (PRESSURE, P_venous) -> vein -> mitral (ValveTanh) -> LV (ChamberElastanceInductor,
    half-cosine activation) -> aortic (ValveTanh) -> root (BloodVesselCRL: C, R, L) -> ao (the port)

The FMU is written by the network exporter's packaging (``rom2fmu.fmu.packaging.write_fmu``,
the same slave and solver copy) with an interface of its own: the outlet ``ao`` is the port
and the venous side is held at a tunable pressure:

- input ``P_ao`` [dyn/cm2]: aortic pressure (a network FMU's ``P_in``);
- outputs ``Q_ao`` [mL/s]: aortic flow, positive out of the heart (a network FMU's ``Q_in``),
  ``P_lv`` [dyn/cm2]: ventricular pressure, ``Q_mv`` [mL/s]: mitral (venous) inflow;
- tunable parameters ``LV.Emax``, ``LV.Emin``, ``LV.Vrd``, ``LV.Vrs``, ``LV.Impedance``,
  ``mitral.Rmin``/``Rmax``, ``aortic.Rmin``/``Rmax``, ``root.R``, ``root.L``, ``root.C``,
  ``P_venous``, ``dt``;
- fixed parameters ``period``, ``LV.t_active``, ``LV.t_twitch`` [s]: the heart's timing, set
  before fmi2ExitInitializationMode (the slave then solves the network with them; a contraction
  longer than the period is refused). They are fixed, not tunable, because the activation
  functions are periodic in absolute time: a new period in mid-run would jump the phase.

``HeartParameters`` (``rom2fmu heart --period``) gives their defaults, and the initial
ventricular volume, which is fixed when the FMU is written.

Defaults give a resting adult left heart: 75 beats/min, into a typical systemic load (the
outlet FMU's default RCR: Rp 0.05 mmHg s/mL, C 1.6 mL/mmHg, Rd 1.05 mmHg s/mL) a cardiac output
of about 5 L/min and an aortic pressure of about 120/70 mmHg (measured in
tests/test_closed_loop.py). The aortic root is a BloodVesselCRL with no inertance: its
resistance (the aorta's characteristic impedance) sits between the port and its capacitance,
so the output Q_ao depends on the input P_ao through a resistance; a capacitance or an LC pair
at the port makes Gauss-Seidel coupling at 1 ms unstable (seen while building this). CGS units.
"""
from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from rom2fmu.atomic import atomic_path
from rom2fmu.physics import MMHG
from rom2fmu.errors import InputError
from rom2fmu.fmu.export import rom2fmu_version
from rom2fmu.fmu.interface import FmuInterface, FmuVariable, parameter_unit
from rom2fmu.fmu.packaging import BuiltFmu, write_fmu
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
from rom2fmu.progress import Progress
from rom2fmu.solver.simulator import Simulator

#: block names of the heart network
VENOUS, VEIN, MITRAL, LV, AORTIC, ROOT, AORTA = "VENOUS", "heart_vein", "mitral", "LV", "aortic", "heart_root", "ao"


@dataclass
class HeartParameters:
    """The heart's values, CGS (pressure dyn/cm2, volume mL, time s)."""

    period: float = 0.8  #: s (75 beats/min)
    t_active: float = 0.0  #: s, start of ventricular contraction in the cycle
    t_twitch: float = 0.4  #: s, duration of the contraction (half-cosine activation)
    Emax: float = 2.2 * MMHG  #: dyn/cm2/mL, end-systolic elastance
    Emin: float = 0.055 * MMHG  #: dyn/cm2/mL, diastolic elastance
    Vrd: float = 10.0  #: mL, diastolic rest volume
    Vrs: float = 5.0  #: mL, systolic rest volume
    Impedance: float = 0.0  #: dyn s2/cm5, chamber outflow inertance (the root carries it)
    P_venous: float = 6.6 * MMHG  #: dyn/cm2, pulmonary venous (filling) pressure
    R_vein: float = 0.003 * MMHG  #: dyn s/cm5, venous / atrial resistance
    mitral_Rmin: float = 0.004 * MMHG  #: dyn s/cm5, open mitral valve
    aortic_Rmin: float = 0.004 * MMHG  #: dyn s/cm5, open aortic valve
    Rmax: float = 100.0 * MMHG  #: dyn s/cm5, closed valves
    steepness: float = 0.01  #: 1/(dyn/cm2), ValveTanh switch steepness
    R_root: float = 0.04 * MMHG  #: dyn s/cm5, aortic root resistance (about the aorta's characteristic impedance)
    L_root: float = 0.0  #: dyn s2/cm5, aortic root inertance (none: see the module docstring)
    C_root: float = 0.05 / MMHG  #: cm5/dyn, aortic root compliance (at the valve side)
    V_initial: float = 120.0  #: mL, ventricular volume at t = 0 (end diastole)
    P_ao_initial: float = 80.0 * MMHG  #: dyn/cm2, aortic pressure the FMU starts with
    points_per_cycle: int = 801  #: internal time steps per cycle + 1 (1 ms at 0.8 s)

    def check(self, source: str = "heart parameters") -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value):
                raise InputError(f"{source}: {f.name}: {value} is not a finite number; give a number")
            if f.name not in ("t_active", "Impedance", "L_root") and value <= 0.0:
                raise InputError(f"{source}: {f.name}: {value} must be > 0; give a positive value")
        if self.t_active + self.t_twitch > self.period:
            raise InputError(f"{source}: t_twitch: contraction {self.t_active} + {self.t_twitch} s is longer "
                             f"than the period {self.period} s; shorten it or lengthen the period")


def heart_dict(p: HeartParameters, *, ids: int = 0) -> dict[str, Any]:
    """The heart as an svZeroDSolver JSON object; vessel ids start at ``ids``."""
    def vessel(vid: int, name: str, values: dict, bcs: dict) -> dict:
        # BloodVesselCRL: the capacitance at the valve side, the port behind R (and L), so the
        # aortic flow depends on the aortic pressure through a resistance, not its derivative
        return {"vessel_id": vid, "vessel_name": name, "vessel_length": 1.0, "zero_d_element_type": "BloodVesselCRL",
                "zero_d_element_values": values, "boundary_conditions": bcs}

    def valve(name: str, rmin: float, up: str, down: str) -> dict:
        return {"type": "ValveTanh", "name": name,
                "params": {"Rmax": p.Rmax, "Rmin": rmin, "Steepness": p.steepness,
                           "upstream_block": up, "downstream_block": down}}

    return {
        # residuals here are pressures of 1e5 dyn/cm2 and a closed valve's 1e5 resistance: Newton
        # stalls near 1e-8 (the reference's default), so stop at 1e-6 dyn/cm2 (1e-9 mmHg)
        "simulation_parameters": {"number_of_cardiac_cycles": 10, "number_of_time_pts_per_cardiac_cycle":
                                  int(p.points_per_cycle), "cardiac_period": p.period, "steady_initial": False,
                                  "absolute_tolerance": 1e-6},
        # constant tables as svZeroDSolver wants them (two samples over the period)
        "boundary_conditions": [{"bc_name": VENOUS, "bc_type": "PRESSURE",
                                 "bc_values": {"P": [p.P_venous] * 2, "t": [0.0, p.period]}},
                                {"bc_name": AORTA, "bc_type": "PRESSURE",
                                 "bc_values": {"P": [p.P_ao_initial] * 2, "t": [0.0, p.period]}}],
        "vessels": [vessel(ids, VEIN, {"R_poiseuille": p.R_vein}, {"inlet": VENOUS}),
                    vessel(ids + 1, ROOT, {"R_poiseuille": p.R_root, "L": p.L_root, "C": p.C_root}, {"outlet": AORTA})],
        "valves": [valve(MITRAL, p.mitral_Rmin, VEIN, LV), valve(AORTIC, p.aortic_Rmin, LV, ROOT)],
        "chambers": [{"type": "ChamberElastanceInductor", "name": LV,
                      "values": {"Emax": p.Emax, "Emin": p.Emin, "Vrd": p.Vrd, "Vrs": p.Vrs,
                                 "Impedance": p.Impedance},
                      "activation_function": {"type": "half_cosine", "t_active": p.t_active,
                                              "t_twitch": p.t_twitch}}],
        "initial_condition": _initial_state(p),
    }


def _initial_state(p: HeartParameters) -> dict[str, float]:
    """A consistent start at rest (A = 0, valves shut, no flow): the venous side at P_venous,
    the ventricle at Emin (V_initial - Vrd), the root at P_ao_initial. A start with the root
    empty against an aortic pressure makes the first steps a violent transient."""
    p_lv = p.Emin * (p.V_initial - p.Vrd)
    nodes = {(VENOUS, VEIN): p.P_venous, (VEIN, MITRAL): p.P_venous, (MITRAL, LV): p_lv, (LV, AORTIC): p_lv,
             (AORTIC, ROOT): p.P_ao_initial, (ROOT, AORTA): p.P_ao_initial}
    state = {f"pressure:{a}:{b}": value for (a, b), value in nodes.items()}
    state[f"Vc:{LV}"] = p.V_initial
    return state


def heart_network(p: HeartParameters | None = None) -> Network:
    """The heart alone, its aortic end held at ``P_ao_initial`` (a PRESSURE condition)."""
    p = p or HeartParameters()
    p.check()
    return network_from_dict(heart_dict(p), source="rom2fmu heart")


def closed_loop_network(arterial: Network, p: HeartParameters | None = None, *,
                        outlet_conditions: dict[str, dict[str, Any]] | None = None,
                        initial_condition: dict[str, float] | None = None) -> Network:
    """The heart and an arterial network as ONE network (the monolithic reference of a co-simulation).

    The heart's root joins the arterial network's inlet vessel through a junction (equal
    pressure, equal flow: what the coupling ``Q_ao -> Q_in``, ``P_in -> P_ao`` imposes); the
    arterial inlet condition is dropped. ``outlet_conditions`` (bc name -> svZeroDSolver
    ``bc_type``/``bc_values``) replace outlet conditions, e.g. the RCRs an external outlet FMU
    stands for. The time step and period are the heart's. ``initial_condition`` (unknown name ->
    value) overrides the start, e.g. with ``cosimulation_start``.
    """
    p = p or HeartParameters()
    p.check()
    art = network_to_dict(arterial)
    inlet_vessels = [v for v in art["vessels"] if "inlet" in v.get("boundary_conditions", {})]
    if len(inlet_vessels) != 1:
        raise InputError("arterial network: vessels: the heart needs exactly one inlet vessel; "
                         "give the network one inlet condition")
    inlet = inlet_vessels[0]
    inlet_bc = inlet["boundary_conditions"].pop("inlet")
    first_id = max(v["vessel_id"] for v in art["vessels"]) + 1
    heart = heart_dict(p, ids=first_id)
    heart["vessels"][1]["boundary_conditions"] = {}
    bcs = [bc for bc in art["boundary_conditions"] if bc["bc_name"] != inlet_bc]
    for bc in bcs:
        if outlet_conditions and bc["bc_name"] in outlet_conditions:
            bc.update(copy.deepcopy(outlet_conditions[bc["bc_name"]]))
    data = dict(art)
    data["simulation_parameters"] = dict(heart["simulation_parameters"])
    data["boundary_conditions"] = heart["boundary_conditions"][:1] + bcs
    data["vessels"] = art["vessels"] + heart["vessels"]
    data["junctions"] = art.get("junctions", []) + [{
        "junction_name": "J_heart_aorta", "junction_type": "NORMAL_JUNCTION",
        "inlet_vessels": [first_id + 1], "outlet_vessels": [inlet["vessel_id"]]}]
    data["valves"], data["chambers"] = heart["valves"], heart["chambers"]
    data["initial_condition"] = {**art.get("initial_condition", {}), **heart["initial_condition"],
                                 **(initial_condition or {})}
    data.pop("initial_condition_d", None)
    return network_from_dict(data, source="closed loop (heart + arterial network)")


def cosimulation_start(arterial: Network, p: HeartParameters | None = None) -> dict[str, float]:
    """The state a heart FMU and a network FMU of ``arterial`` are in after initialisation, named
    as ``closed_loop_network`` names the unknowns: give it as its ``initial_condition`` and the
    monolithic model starts where the co-simulation does (the network at its steady state for
    the mean inflow, the heart at ``V_initial`` with its aorta at ``P_ao_initial``)."""
    from rom2fmu.fmu.interface import build_interface  # noqa: PLC0415 - only this helper needs it

    p = p or HeartParameters()
    iface = build_interface(arterial)
    net = Simulator(iface.network)
    net.set_input(iface.inlet_bc, iface.mean_inflow)
    net.initialize()
    heart = Simulator(heart_network(p))
    heart.set_input(AORTA, p.P_ao_initial)
    heart.initialize()
    start = {}
    for sim, old, new in ((net, f"{iface.inlet_bc}:", "J_heart_aorta:"), (heart, f":{AORTA}", ":J_heart_aorta")):
        for k, name in enumerate(sim.variable_names):
            start[name.replace(old, new)] = float(sim.y[k])
    return start


def run_monolithic(network: Network, t_end: float, dt: float, names: list[str]) -> tuple[Any, dict[str, Any]]:
    """Step ``network`` to ``t_end`` with step ``dt``; the unknowns ``names`` at every step (t = 0 included)."""
    import numpy as np  # noqa: PLC0415

    sim = Simulator(network, dt=dt)
    sim.initialize()
    idx = [sim.index(n) for n in names]
    steps = int(round(t_end / dt))
    out = np.empty((steps + 1, len(idx)))
    out[0] = sim.y[idx]
    for k in range(steps):
        sim.step()
        out[k + 1] = sim.y[idx]
    return dt * np.arange(steps + 1), {n: out[:, i] for i, n in enumerate(names)}


#: FMU parameter name -> (block, key, description)
_TUNABLE = {
    "LV.Emax": (LV, "Emax", "end-systolic elastance of the ventricle [dyn/cm2/mL]"),
    "LV.Emin": (LV, "Emin", "diastolic elastance of the ventricle [dyn/cm2/mL]"),
    "LV.Vrd": (LV, "Vrd", "diastolic rest volume of the ventricle [mL]"),
    "LV.Vrs": (LV, "Vrs", "systolic rest volume of the ventricle [mL]"),
    "LV.Impedance": (LV, "Impedance", "outflow inertance of the ventricle"),
    "mitral.Rmin": (MITRAL, "Rmin", "resistance of the open mitral valve"),
    "mitral.Rmax": (MITRAL, "Rmax", "resistance of the closed mitral valve"),
    "aortic.Rmin": (AORTIC, "Rmin", "resistance of the open aortic valve"),
    "aortic.Rmax": (AORTIC, "Rmax", "resistance of the closed aortic valve"),
    "root.R": (ROOT, "R_poiseuille", "aortic root resistance"),
    "root.L": (ROOT, "L", "aortic root inertance"),
    "root.C": (ROOT, "C", "aortic root compliance"),
    "P_venous": (VENOUS, "P", "pulmonary venous (filling) pressure"),
}
_UNIT_OF_KEY = {"Impedance": "dyn.s2/cm5"}


def _timing(data: dict[str, Any]) -> dict[str, tuple[list[list[Any]], float, str]]:
    """The heart's timing as fixed FMU parameters: name -> (the places in the network's JSON that
    hold it, its value there, description). The period is the cardiac period and the end of the
    two constant tables; the ventricle's contraction is its activation function's."""
    chamber = next(i for i, c in enumerate(data["chambers"]) if c["name"] == LV)
    activation = data["chambers"][chamber]["activation_function"]
    period = [["simulation_parameters", "cardiac_period"]] + [
        ["boundary_conditions", i, "bc_values", "t", len(bc["bc_values"]["t"]) - 1]
        for i, bc in enumerate(data["boundary_conditions"]) if "t" in bc["bc_values"]]
    return {
        "period": (period, float(data["simulation_parameters"]["cardiac_period"]),
                   "heart period [s] (60 / heart rate)"),
        "LV.t_active": ([["chambers", chamber, "activation_function", "t_active"]], float(activation["t_active"]),
                        "start of the ventricle's contraction in the cycle [s]"),
        "LV.t_twitch": ([["chambers", chamber, "activation_function", "t_twitch"]], float(activation["t_twitch"]),
                        "duration of the ventricle's contraction [s]"),
    }


def heart_interface(network: Network) -> FmuInterface:
    """The heart FMU's variables: input P_ao; outputs Q_ao, P_lv, Q_mv; tunable parameters; dt."""
    variables: list[FmuVariable] = []

    def add(name: str, causality: str, variability: str, unit: str | None, description: str,
            binding: tuple, start: float = 0.0) -> None:
        variables.append(FmuVariable(name, len(variables), causality, variability, unit, description, binding,
                                     start, None if causality == "input" else "exact"))

    add("P_ao", "input", "continuous", "dyn/cm2", "aortic pressure (connect a network's P_in)", ("input", AORTA))
    add("Q_ao", "output", "continuous", "mL/s", "aortic flow out of the heart (connect a network's Q_in)",
        ("output_flow", AORTA))
    add("P_lv", "output", "continuous", "dyn/cm2", "left-ventricular pressure", ("output_pressure", LV))
    add("Q_mv", "output", "continuous", "mL/s", "venous inflow through the mitral valve", ("output_flow", VENOUS))
    for name, (block, key, description) in _TUNABLE.items():
        unit = _UNIT_OF_KEY[key] if key in _UNIT_OF_KEY else parameter_unit(key)
        add(name, "parameter", "tunable", unit, description, ("parameter", block, key))
    for name, (paths, value, description) in _timing(network_to_dict(network)).items():
        add(name, "parameter", "fixed", "s", description, ("network_value", paths), value)
    add("dt", "parameter", "tunable", "s", "internal time step of the generalized-alpha solver", ("time_step",))
    return FmuInterface(variables, network, AORTA, [], [AORTA])


def _start_values(iface: FmuInterface, p: HeartParameters) -> float:
    """Start values of every variable (the timing's are set with the interface): the parameters'
    values and the state after initialisation."""
    sim = Simulator(iface.network)
    for var in iface.variables:
        kind = var.binding[0]
        if kind == "parameter":
            var.start = sim.get_parameter(var.binding[1], var.binding[2])
        elif kind == "input":
            var.start = p.P_ao_initial
        elif kind == "time_step":
            var.start = sim.dt
    sim.set_input(AORTA, p.P_ao_initial)
    sim.initialize()
    for var in iface.variables:
        kind = var.binding[0]
        if kind in ("output_pressure", "output_flow"):
            p_index, q_index = sim.bc_node(var.binding[1])
            var.start = float(sim.y[p_index if kind == "output_pressure" else q_index])
    return float(sim.dt)


def build_heart_fmu(output: str | os.PathLike[str], p: HeartParameters | None = None, *,
                    with_loader: bool = True, progress: Progress | None = None) -> BuiltFmu:
    """Write the heart FMU to ``output`` (atomically)."""
    progress = progress or Progress.silent()
    p = p or HeartParameters()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. heart.fmu")
    network = heart_network(p)
    iface = heart_interface(network)
    dt = _start_values(iface, p)
    ver = rom2fmu_version()
    description = (f"Left heart (time-varying elastance ventricle, mitral and aortic ValveTanh, venous pressure "
                   f"{p.P_venous / MMHG:.1f} mmHg), period {p.period} s; input P_ao, output Q_ao; CGS units; "
                   f"generated by rom2fmu {ver}")
    progress.stage(f"writing {output}")
    with atomic_path(output) as tmp:
        built = write_fmu(tmp, iface, network_to_dict(network), model_name=output.stem, description=description,
                          version=ver, default_experiment={"startTime": 0.0, "stopTime": 10 * p.period,
                                                           "stepSize": 1e-3},
                          dt=dt, with_loader=with_loader)
    progress.done()
    built.path = output
    return built
