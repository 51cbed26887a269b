"""Which FMI variables a 0D network offers: names, value references, units, causalities.

One cap per boundary condition attached to a vessel end, named by its face where the network
records it (``_rom2fmu_caps``, written by the builders for networks made from a surface), else
by the boundary condition's ``bc_name``. The interface of a network with inflow ``INFLOW``:

- input ``Q_in`` [mL/s]: the inlet flow, positive into the model;
- outputs ``P_<cap>`` [dyn/cm2] for every cap including the inlet, ``P_in`` (the inlet
  pressure again), ``Q_<cap>`` [mL/s] for every outlet, positive out of the model;
- tunable parameters ``<cap>.<key>`` for every scalar value of every outlet condition
  (``RCR_1.Rp``, ``RCR_1.C`` ...), the internal time step ``dt`` [s];
- fixed parameter ``Q_init`` [mL/s]: the inflow of the steady initial state.

``inlet_pressure=True`` swaps the inlet: input ``P_in``, output ``Q_in``, parameter ``P_init``.
``outlets_external=True`` removes every outlet condition and makes the outlet a port: input
``P_<cap>``, output ``Q_<cap>``, so an external boundary model closes the loop.

The result is plain data (``FmuInterface``), written into the FMU as JSON; the slave module
inside the FMU reads it and needs no logic of its own to decide what a variable means.
"""
from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass
from typing import Any

from rom2fmu.errors import InputError
from rom2fmu.network.model import BoundaryCondition, Network

#: FMI unit name -> (SI base-unit exponents, factor to SI): CGS units of SimVascular models.
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "s": ({"s": 1}, 1.0),
    "mL/s": ({"m": 3, "s": -1}, 1e-6),
    "dyn/cm2": ({"kg": 1, "m": -1, "s": -2}, 0.1),
    "dyn.s/cm5": ({"kg": 1, "m": -4, "s": -1}, 1e5),
    "cm5/dyn": ({"kg": -1, "m": 4, "s": 2}, 1e-5),
    "dyn.s2/cm5": ({"kg": 1, "m": -4}, 1e5),
    "dyn/cm5": ({"kg": 1, "m": -4, "s": -2}, 1e5),
    "mL": ({"m": 3}, 1e-6),
    "1/mL": ({"m": -3}, 1e6),
}

#: Units of values that are never negative (resistances, compliances, inertances, elastances,
#: volumes, times): such parameters get ``min="0"`` and the FMU refuses values below it.
NONNEGATIVE_UNITS = frozenset({"dyn.s/cm5", "cm5/dyn", "dyn.s2/cm5", "dyn/cm5", "mL", "1/mL", "s"})

_KIND_OF_FIRST_LETTER = {"R": "dyn.s/cm5", "C": "cm5/dyn", "P": "dyn/cm2", "L": "dyn.s2/cm5",
                         "T": "s", "Q": "mL/s", "E": "dyn/cm5", "V": "mL"}


def parameter_unit(key: str) -> str | None:
    """The unit of a block or boundary-condition value by svZeroDSolver's naming (Rp, C, Pd, L,
    T_vc, Emax, Vrd...)."""
    return _KIND_OF_FIRST_LETTER.get(key[:1])


@dataclass
class FmuVariable:
    """One FMI 2.0 scalar Real variable and what it is bound to inside the network.

    ``binding`` is one of ``("input", bc)``, ``("output_pressure", bc)``,
    ``("output_flow", bc)``, ``("parameter", bc, key)``, ``("time_step",)``,
    ``("initial_input", bc)``, ``("network_value", paths)`` (a fixed value written into the
    network's JSON at every path before the network is solved, e.g. a heart's period); flows
    follow ``Simulator.bc_node``'s sign (inlet: into the model, outlet: out of it).
    """

    name: str
    value_reference: int
    causality: str  # input | output | parameter
    variability: str  # continuous | tunable | fixed
    unit: str | None
    description: str
    binding: tuple
    start: float = 0.0
    initial: str | None = None  #: derived from the causality (see __post_init__); any value given is replaced
    minimum: float | None = None  #: derived from the unit for parameters unless given

    def __post_init__(self) -> None:
        # Outputs are computed at initialisation from the parameters (their start is the steady
        # state with the defaults: an approximation once a parameter changes); parameters are
        # what they are set to; inputs have no ``initial``. The unit decides what cannot be negative.
        self.initial = {"output": "approx", "parameter": "exact"}.get(self.causality)
        if self.minimum is None and self.causality == "parameter" and self.unit in NONNEGATIVE_UNITS:
            self.minimum = 0.0


@dataclass
class FmuInterface:
    """Every variable of the FMU, plus the boundary conditions that the inputs drive.

    ``network`` is the network the FMU simulates: the source network with the inlet and, for
    external outlets, the outlet conditions replaced by PRESSURE or FLOW conditions that the
    inputs drive. ``input_bcs`` lists those conditions.
    """

    variables: list[FmuVariable]
    network: Network
    inlet_bc: str
    outlet_bcs: list[str]
    input_bcs: list[str]
    inlet_pressure: bool = False
    outlets_external: bool = False
    mean_inflow: float = 0.0

    def of_causality(self, causality: str) -> list[FmuVariable]:
        return [v for v in self.variables if v.causality == causality]

    def to_json_dict(self) -> dict[str, Any]:
        """The part the slave module reads at run time (the network travels separately)."""
        return {
            "inlet_bc": self.inlet_bc,
            "outlet_bcs": self.outlet_bcs,
            "input_bcs": self.input_bcs,
            "inlet_pressure": self.inlet_pressure,
            "outlets_external": self.outlets_external,
            "variables": [asdict(v) for v in self.variables],
        }


def _series_mean(values: list[float]) -> float:
    """The steady value of a table as svZeroDSolver's steady start takes it: the plain mean of
    all its samples (not the time average), so ``Q_init`` reproduces that start exactly."""
    return sum(values) / len(values)


def _as_list(value: Any) -> list[float]:
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else [float(value)]


def _inflow_mean(bc: BoundaryCondition, source: str) -> float:
    key = "Q" if bc.type == "FLOW" else "P"
    if key not in bc.values:
        raise InputError(f"{source}: boundary condition {bc.name}: no '{key}' values; "
                         f"give the {bc.type} table as '{key}' and 't'")
    return _series_mean(_as_list(bc.values[key]))


def _constant_table(key: str, value: float) -> dict[str, Any]:
    """A constant FLOW/PRESSURE value (no table: a table would take part in the period)."""
    return {key: value}


def find_caps(network: Network, source: str = "network") -> tuple[str, list[str]]:
    """The inlet condition (the one FLOW or PRESSURE at a vessel inlet) and the outlet conditions."""
    inlets = [v.inlet_bc for v in network.vessels if v.inlet_bc]
    outlets = [v.outlet_bc for v in network.vessels if v.outlet_bc]
    by_name = {bc.name: bc for bc in network.boundary_conditions}
    for name in inlets + outlets:
        if name not in by_name:
            raise InputError(f"{source}: vessel boundary condition '{name}' is not defined; "
                             f"add it to 'boundary_conditions' or fix the vessel's name for it")
    flow_inlets = [n for n in inlets if by_name[n].type in ("FLOW", "PRESSURE")]
    if len(flow_inlets) != 1 or len(inlets) != 1:
        raise InputError(
            f"{source}: boundary_conditions: the FMU needs exactly one inlet condition of type FLOW "
            f"(found inlets {inlets or 'none'}); keep one FLOW condition at the inlet vessel")
    if not outlets:
        raise InputError(f"{source}: vessels: no outlet boundary condition; "
                         f"attach a condition (RCR, RESISTANCE...) to every outlet vessel")
    return flow_inlets[0], list(dict.fromkeys(outlets))


def cap_names(network: Network) -> dict[str, str]:
    """bc_name -> cap (face) name, from the ``_rom2fmu_caps`` record of networks built from a surface."""
    caps = network.extra.get("_rom2fmu_caps") or {}
    return {entry["bc_name"]: cap for cap, entry in caps.items()
            if isinstance(entry, dict) and isinstance(entry.get("bc_name"), str)}


def build_interface(network: Network, *, inlet_pressure: bool = False, outlets_external: bool = False,
                    input_extrapolation: bool = True, source: str = "network") -> FmuInterface:
    """The FMU interface of ``network`` (start values of outputs are filled in later by export).

    ``input_extrapolation`` is the start value of the fixed parameter of that name: see
    ``rom2fmu.fmu.export.build_fmu``."""
    inlet, outlets = find_caps(network, source)
    faces = cap_names(network)
    cap = {bc: faces.get(bc, bc) for bc in [inlet] + outlets}
    net = copy.deepcopy(network)
    by_name = {bc.name: bc for bc in net.boundary_conditions}
    inlet_cond = by_name[inlet]
    mean_in = _inflow_mean(inlet_cond, source)
    if inlet_cond.type != "FLOW" and not inlet_pressure:
        raise InputError(f"{source}: boundary condition {inlet}: the inlet is {inlet_cond.type}, the "
                         f"FMU's input Q_in needs FLOW; use --inlet-pressure for a pressure inlet")
    if inlet_pressure and inlet_cond.type == "FLOW":
        # The steady inlet pressure for the mean inflow is found at export (start of P_in, P_init).
        inlet_cond.type, inlet_cond.values = "PRESSURE", _constant_table("P", 0.0)
    if outlets_external:
        for name in outlets:
            by_name[name].type, by_name[name].values = "PRESSURE", _constant_table("P", 0.0)

    variables: list[FmuVariable] = []

    def add(name: str, causality: str, variability: str, unit: str | None, description: str,
            binding: tuple, start: float = 0.0, minimum: float | None = None) -> None:
        if any(v.name == name for v in variables):
            raise InputError(f"{source}: boundary conditions: two FMU variables would be called "
                             f"'{name}'; rename one of the boundary conditions")
        variables.append(FmuVariable(name, len(variables), causality, variability, unit, description,
                                     binding, float(start), minimum=minimum))

    # inputs first, then outputs, then parameters (value references in that order)
    if inlet_pressure:
        add("P_in", "input", "continuous", "dyn/cm2", f"inlet pressure at {cap[inlet]}", ("input", inlet))
    else:
        add("Q_in", "input", "continuous", "mL/s", f"inlet flow at {cap[inlet]}, positive into the model",
            ("input", inlet), mean_in)
    if outlets_external:
        for name in outlets:
            add(f"P_{cap[name]}", "input", "continuous", "dyn/cm2", f"pressure imposed at outlet {cap[name]}",
                ("input", name))

    if inlet_pressure:
        add("Q_in", "output", "continuous", "mL/s", f"inlet flow at {cap[inlet]}, positive into the model",
            ("output_flow", inlet))
    else:
        add("P_in", "output", "continuous", "dyn/cm2", f"inlet pressure (same as P_{cap[inlet]})",
            ("output_pressure", inlet))
        add(f"P_{cap[inlet]}", "output", "continuous", "dyn/cm2", f"pressure at inlet cap {cap[inlet]}",
            ("output_pressure", inlet))
    for name in outlets:
        if not outlets_external:
            add(f"P_{cap[name]}", "output", "continuous", "dyn/cm2", f"pressure at outlet cap {cap[name]}",
                ("output_pressure", name))
        add(f"Q_{cap[name]}", "output", "continuous", "mL/s", f"flow out of the model at outlet cap {cap[name]}",
            ("output_flow", name))

    if not outlets_external:
        for name in outlets:
            bc = by_name[name]
            for key, value in bc.values.items():
                if isinstance(value, bool) or not isinstance(value, (int, float)) or key.startswith("_"):
                    continue  # tables and flags stay as in the network
                add(f"{cap[name]}.{key}", "parameter", "tunable", parameter_unit(key),
                    f"{bc.type} outlet {cap[name]}: {key}", ("parameter", name, key), float(value))
    add("dt", "parameter", "tunable", "s", "internal time step of the generalized-alpha solver",
        ("time_step",))
    if inlet_pressure:
        add("P_init", "parameter", "fixed", "dyn/cm2", "inlet pressure of the steady initial state",
            ("initial_input", inlet))
    else:
        add("Q_init", "parameter", "fixed", "mL/s",
            "inlet flow of the steady initial state (default: mean of the source inflow)",
            ("initial_input", inlet), mean_in)

    table = inlet_cond.values.get("Q")
    if not inlet_pressure and isinstance(table, (list, tuple)) and len(table) > 1:
        add("inflow_source", "parameter", "fixed", None,
            "0: the inlet flow is the input Q_in; 1: the source network's own inflow table, repeated "
            "(Q_in is then ignored): `fmpy simulate` alone shows the cycle", ("inflow_source", inlet), 0.0,
            minimum=0.0)
    add("input_extrapolation", "parameter", "fixed", None,
        "1 (default): an input given without derivative is extrapolated over a step from its last two "
        "communication points (masters that give no derivatives stay within 1 % of the solver); 0: it is "
        "held over the step (set before initialisation)", ("input_extrapolation",),
        float(input_extrapolation), minimum=0.0)

    for var in variables:
        if not math.isfinite(var.start):
            raise InputError(f"{source}: {var.name}: value {var.start} is not finite; give a number")
    input_bcs = [inlet] + (outlets if outlets_external else [])
    return FmuInterface(variables, net, inlet, outlets, input_bcs, inlet_pressure, outlets_external, mean_in)
