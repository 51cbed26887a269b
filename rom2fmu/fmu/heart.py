"""The heart FMUs for closed loops: ``build_heart_fmu("heart.fmu")``, ``rom2fmu heart -o heart.fmu``.

The heart is the network of ``rom2fmu.closed_loop.heart`` (svZeroDSolver's own blocks: a
ValveTanh mitral and aortic valve, a ChamberElastanceInductor ventricle, a BloodVesselCRL
aortic root ending in the port ``ao``). The FMU is written by the network exporter's
packaging (``rom2fmu.fmu.packaging.write_fmu``, the same slave and solver copy) with an
interface of its own: the outlet ``ao`` is the port and the venous side is held at a tunable
pressure:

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

The closed-loop heart (``build_heart_fmu(path, CirculationParameters())``, ``rom2fmu heart
--model closed-loop``) is the network of ``rom2fmu.closed_loop.circulation``:

- inputs ``P_ao`` [dyn/cm2]: aortic pressure, ``Q_ven`` [mL/s]: the systemic venous return
  into the right atrium;
- outputs ``Q_ao`` [mL/s]: aortic flow, ``P_ven`` [dyn/cm2]: the right-atrial pressure (the
  pressure the systemic outlets drain to);
- tunable parameters: every ClosedLoopHeartAndPulmonary parameter by svZeroDSolver's name
  (``Elv_s``, ``Rlv_ao``, ``Cp``...; not the coronary scales ``iml``, ``imr``) with its unit
  and ``min="0"``, ``root.R``, ``dt``; fixed parameter ``period`` [s].

Both interfaces come from one table each (``TUNABLE``, ``PARAMETERS``) that the FMU's
modelDescription.xml and its slave (through the interface JSON) are generated from. CGS units.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rom2fmu.atomic import atomic_path
from rom2fmu.closed_loop.circulation import AORTA as CIRCULATION_AORTA
from rom2fmu.closed_loop.circulation import ROOT as CIRCULATION_ROOT
from rom2fmu.closed_loop.circulation import CORONARY_ONLY, PARAMETERS, VEN, CirculationParameters, \
    circulation_heart_network, is_circulation_heart
from rom2fmu.closed_loop.heart import AORTA, LV, TUNABLE, VENOUS, HeartParameters, heart_network
from rom2fmu.errors import InputError
from rom2fmu.fmu.export import rom2fmu_version
from rom2fmu.fmu.interface import FmuInterface, FmuVariable, parameter_unit
from rom2fmu.fmu.packaging import BuiltFmu, write_fmu
from rom2fmu.network.model import Network
from rom2fmu.network.svzerod_json import network_to_dict
from rom2fmu.network.topology import HEART_NAME
from rom2fmu.physics import MMHG
from rom2fmu.progress import Progress
from rom2fmu.solver.simulator import Simulator

_UNIT_OF_KEY = {"Impedance": "dyn.s2/cm5"}


def heart_timing(data: dict[str, Any]) -> dict[str, tuple[list[list[Any]], float, str]]:
    """The heart's timing as fixed FMU parameters: name -> (the places in the network's JSON that
    hold it, its value there, description). The period is the cardiac period and the end of the
    heart's two constant tables; the left ventricle's contraction is its activation function's
    (the closed-loop heart's timing within the beat is in fractions of the period: tunable).
    ``data`` is the heart's network or a network holding it (a closed loop)."""
    closed_loop = bool(data.get("closed_loop_blocks"))
    tables = (VEN, CIRCULATION_AORTA) if closed_loop else (VENOUS, AORTA)
    period = [["simulation_parameters", "cardiac_period"]] + [
        ["boundary_conditions", i, "bc_values", "t", len(bc["bc_values"]["t"]) - 1]
        for i, bc in enumerate(data["boundary_conditions"]) if bc["bc_name"] in tables]
    description = "heart period [s] (60 / heart rate)"
    if closed_loop:
        return {"period": (period + [["closed_loop_blocks", 0, "cardiac_cycle_period"]],
                           float(data["closed_loop_blocks"][0]["cardiac_cycle_period"]), description)}
    chamber = next(i for i, c in enumerate(data["chambers"]) if c["name"] == LV)
    activation = data["chambers"][chamber]["activation_function"]
    return {
        "period": (period, float(data["simulation_parameters"]["cardiac_period"]), description),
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
    for name, (block, key, description) in TUNABLE.items():
        unit = _UNIT_OF_KEY[key] if key in _UNIT_OF_KEY else parameter_unit(key)
        add(name, "parameter", "tunable", unit, description, ("parameter", block, key))
    for name, (paths, value, description) in heart_timing(network_to_dict(network)).items():
        add(name, "parameter", "fixed", "s", description, ("network_value", paths), value)
    add("dt", "parameter", "tunable", "s", "internal time step of the generalized-alpha solver", ("time_step",))
    return FmuInterface(variables, network, AORTA, [], [AORTA])


def circulation_interface(network: Network) -> FmuInterface:
    """The closed-loop heart FMU's variables: inputs P_ao, Q_ven; outputs Q_ao, P_ven; every
    ClosedLoopHeartAndPulmonary parameter but the coronary scales as a tunable parameter; the
    fixed period; dt."""
    variables: list[FmuVariable] = []

    def add(name: str, causality: str, variability: str, unit: str | None, description: str,
            binding: tuple, start: float = 0.0, minimum: float | None = None) -> None:
        variables.append(FmuVariable(name, len(variables), causality, variability, unit, description, binding,
                                     start, None, minimum))

    add("P_ao", "input", "continuous", "dyn/cm2", "aortic pressure (connect a network's P_in)",
        ("input", CIRCULATION_AORTA))
    add("Q_ven", "input", "continuous", "mL/s", "systemic venous return into the right atrium (the sum of a "
        "network's outlet flows)", ("input", VEN))
    add("Q_ao", "output", "continuous", "mL/s", "aortic flow out of the heart (connect a network's Q_in)",
        ("output_flow", CIRCULATION_AORTA))
    add("P_ven", "output", "continuous", "dyn/cm2", "right-atrial pressure: the venous pressure the systemic "
        "outlets drain to", ("output_pressure", HEART_NAME))
    for key, (unit, _, description) in PARAMETERS.items():
        if key not in CORONARY_ONLY:
            add(key, "parameter", "tunable", unit, description, ("parameter", HEART_NAME, key), minimum=0.0)
    add("root.R", "parameter", "tunable", "dyn.s/cm5", "aortic root resistance between the heart's aortic compliance "
        "Cpa and the port", ("parameter", CIRCULATION_ROOT, "R_poiseuille"))
    for name, (paths, value, description) in heart_timing(network_to_dict(network)).items():
        add(name, "parameter", "fixed", "s", description, ("network_value", paths), value)
    add("dt", "parameter", "tunable", "s", "internal time step of the generalized-alpha solver", ("time_step",))
    return FmuInterface(variables, network, CIRCULATION_AORTA, [], [CIRCULATION_AORTA, VEN])


def interface_of(heart: Network) -> FmuInterface:
    """The heart FMU's interface of either heart network (left heart or closed-loop heart)."""
    return circulation_interface(heart) if is_circulation_heart(heart) else heart_interface(heart)


def fill_start_values(iface: FmuInterface, inputs: dict[str, float]) -> float:
    """Every start value but the fixed network values' (set with the interface): the parameters'
    values, the inputs' (``inputs``: condition -> value) and the outputs after initialisation
    with those inputs held; returns the internal time step [s]."""
    sim = Simulator(iface.network, backend="numpy")
    for var in iface.variables:
        kind = var.binding[0]
        if kind == "parameter":
            var.start = sim.get_parameter(var.binding[1], var.binding[2])
        elif kind == "input":
            var.start = inputs[var.binding[1]]
        elif kind == "time_step":
            var.start = sim.dt
    for bc, value in inputs.items():
        sim.set_input(bc, value)
    sim.initialize()
    for var in iface.variables:
        kind = var.binding[0]
        if kind in ("output_pressure", "output_flow"):
            p_index, q_index = sim.bc_node(var.binding[1])
            var.start = float(sim.y[p_index if kind == "output_pressure" else q_index])
    return float(sim.dt)


def write_loop_fmu(output: Path, iface: FmuInterface, description: str, *, period: float, with_loader: bool,
                   progress: Progress) -> BuiltFmu:
    """Write an FMU of ``iface`` (its start values filled in here, its network's initialisation
    with its inputs held at their conditions' first values: a heart's ``ao`` pressure) atomically;
    its default experiment is 10 beats of ``period`` [s] at 1 ms."""
    inputs = {}
    for var in iface.of_causality("input"):
        bc = iface.network.boundary_condition(var.binding[1])
        inputs[bc.name] = float(bc.values["P" if bc.type == "PRESSURE" else "Q"][0])
    dt = fill_start_values(iface, inputs)
    ver = rom2fmu_version()
    progress.stage(f"writing {output}")
    with atomic_path(output) as tmp:
        built = write_fmu(tmp, iface, network_to_dict(iface.network), model_name=output.stem,
                          description=f"{description}; CGS units; generated by rom2fmu {ver}", version=ver,
                          default_experiment={"startTime": 0.0, "stopTime": 10 * period, "stepSize": 1e-3},
                          dt=dt, with_loader=with_loader)
    progress.done()
    built.path = output
    return built


def build_heart_fmu(output: str | os.PathLike[str], p: HeartParameters | CirculationParameters | None = None, *,
                    with_loader: bool = True, progress: Progress | None = None) -> BuiltFmu:
    """Write the heart FMU to ``output`` (atomically): the left heart (``HeartParameters``, the
    default) or the closed-loop heart (``CirculationParameters``)."""
    p = p or HeartParameters()
    output = Path(output)
    if output.suffix.lower() != ".fmu":
        raise InputError(f"{output}: output: an FMU file must end in .fmu; name it e.g. heart.fmu")
    if isinstance(p, CirculationParameters):
        iface = circulation_interface(circulation_heart_network(p))
        description = (f"Closed-loop heart (svZeroDSolver's ClosedLoopHeartAndPulmonary: four chambers, valves, "
                       f"pulmonary circulation), period {p.period} s; inputs P_ao, Q_ven (venous return), "
                       f"outputs Q_ao, P_ven")
    else:
        iface = heart_interface(heart_network(p))
        description = (f"Left heart (time-varying elastance ventricle, mitral and aortic ValveTanh, venous pressure "
                       f"{p.P_venous / MMHG:.1f} mmHg), period {p.period} s; input P_ao, output Q_ao")
    return write_loop_fmu(output, iface, description, period=p.period, with_loader=with_loader,
                          progress=progress or Progress.silent())
