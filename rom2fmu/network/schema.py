"""Which values each svZeroDSolver block type takes: names, kinds, defaults.

The one table both the JSON reader (to reject unknown or missing keys) and the solver's
blocks (to read their parameters) use. Kinds:

- ``scalar``: a number;
- ``series``: a number or a list of numbers over the block's ``t`` list (time-dependent,
  linearly interpolated, periodic in the cardiac period);
- ``list``: a list of numbers, one per junction outlet (BloodVesselJunction) or port;
- ``flag``: a boolean; ``name``: a block name (valves' ``upstream_block``...).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

REQUIRED = object()


@dataclass(frozen=True)
class Param:
    """One input value of a block type."""

    name: str
    kind: str = "scalar"
    default: Any = REQUIRED

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


def _p(spec: str) -> Param:
    """Parse ``"name:kind=default"`` (kind and default optional; no default = required)."""
    name, _, default = spec.partition("=")
    name, _, kind = name.partition(":")
    if not default:
        return Param(name, kind or "scalar")
    value: Any = {"true": True, "false": False}.get(default, None)
    if value is None:
        value = float(default)
    return Param(name, kind or "scalar", value)


def _params(*specs: str) -> tuple[Param, ...]:
    return tuple(_p(s) for s in specs)


_VESSEL = _params("R_poiseuille", "C=0", "L=0", "stenosis_coefficient=0")

#: block type -> its parameters, in the order the reference reads them.
BLOCK_PARAMETERS: dict[str, tuple[Param, ...]] = {
    # vessels
    "BloodVessel": _VESSEL,
    "BloodVesselCRL": _VESSEL,
    "BloodVesselRC": _params("Rpd", "Cp"),
    "ChamberSphere": _params(
        "rho", "thick0", "radius0", "W1", "W2", "eta", "sigma_max", "alpha_max", "alpha_min",
        "tsys", "tdias", "steepness",
    ),
    # junctions
    "NORMAL_JUNCTION": (),
    "BloodVesselJunction": _params("R_poiseuille:list", "L:list", "stenosis_coefficient:list"),
    "resistive_junction": _params("R:list"),
    # boundary conditions
    "FLOW": _params("Q:series"),
    "PRESSURE": _params("P:series"),
    "RESISTANCE": _params("R:series", "Pd:series"),
    "RCR": _params("Rp:series", "C:series", "Rd:series", "Pd:series=0"),
    "CORONARY": _params(
        "Ra1", "Ra2", "Rv1", "Ca", "Cc", "Pim:series", "P_v", "closed_loop_outlet:flag=false",
    ),
    "CORONARY_VAR_RES": _params(
        "Ra1", "Ra2_min", "Ra2_max", "Rv1", "Ca", "Cc", "Pim:series", "P_v", "T_vc", "T_vr",
        "closed_loop_outlet:flag=false",
    ),
    "ClosedLoopRCR": _params("Rp", "C", "Rd", "closed_loop_outlet:flag=false"),
    "ClosedLoopCoronaryLeft": _params("Ra", "Ram", "Rv", "Ca", "Cim"),
    "ClosedLoopCoronaryRight": _params("Ra", "Ram", "Rv", "Ca", "Cim"),
    # heart
    "ClosedLoopHeartAndPulmonary": _params(
        "Tsa", "tpwave", "Erv_s", "Elv_s", "iml", "imr", "Lra_v", "Rra_v", "Lrv_a", "Rrv_a",
        "Lla_v", "Rla_v", "Llv_a", "Rlv_ao", "Vrv_u", "Vlv_u", "Rpd", "Cp", "Cpa", "Kxp_ra",
        "Kxv_ra", "Kxp_la", "Kxv_la", "Emax_ra", "Emax_la", "Vaso_ra", "Vaso_la",
    ),
    # valves (upstream_block / downstream_block are read by the network reader)
    "ValveTanh": _params("Rmax", "Rmin", "Steepness", "upstream_block:name", "downstream_block:name"),
    "PiecewiseValve": _params("Rmax", "Rmin", "upstream_block:name", "downstream_block:name"),
    # chambers
    "ChamberElastanceInductor": _params("Emax", "Emin", "Vrd", "Vrs", "Impedance"),
    "ChamberElastanceInductorExponential": _params("Emax", "Impedance", "Kxp", "Kxv", "Vaso"),
    "LinearElastanceChamber": _params("Emax", "Epass", "Vrest"),
}

#: activation function type -> its parameters (chambers' ``activation_function``).
ACTIVATION_PARAMETERS: dict[str, tuple[Param, ...]] = {
    "half_cosine": _params("t_active", "t_twitch"),
    "piecewise_cosine": _params("contract_start", "relax_start", "contract_duration", "relax_duration"),
    "two_hill": _params("t_shift", "tau_1", "tau_2", "m1", "m2"),
    "fourier": (),
    "wrapping_cosine": _params("Tsa", "tpwave"),
}

VESSEL_TYPES = ("BloodVessel", "BloodVesselCRL", "BloodVesselRC", "ChamberSphere")
JUNCTION_TYPES = ("NORMAL_JUNCTION", "BloodVesselJunction", "resistive_junction")
BC_TYPES = (
    "FLOW", "PRESSURE", "RESISTANCE", "RCR", "CORONARY", "CORONARY_VAR_RES", "ClosedLoopRCR",
    "ClosedLoopCoronaryLeft", "ClosedLoopCoronaryRight",
)
VALVE_TYPES = ("ValveTanh", "PiecewiseValve")
CHAMBER_TYPES = ("ChamberElastanceInductor", "ChamberElastanceInductorExponential", "LinearElastanceChamber")
COUPLING_TYPES = ("FLOW", "PRESSURE")
#: boundary conditions that attach to the heart's inlet junction when a heart block exists
CLOSED_LOOP_BC_TYPES = ("ClosedLoopCoronaryLeft", "ClosedLoopCoronaryRight")

#: Parameters that are resistances, capacitances or inductances, by name (a name means the same
#: in every block type): they must not be negative. Not the stenosis coefficient: networks
#: calibrated to 3D results carry small negative ones (svZeroDSolver's VMR cases 0080_0001 and
#: 0104_0001), and the reference simulates them.
NONNEGATIVE = frozenset({
    "R_poiseuille", "C", "L", "Rpd", "Cp", "R", "Rp", "Rd",
    "Ra1", "Ra2", "Rv1", "Ca", "Cc", "Ra2_min", "Ra2_max", "Ra", "Ram", "Rv", "Cim", "Rmax", "Rmin",
    "Lra_v", "Rra_v", "Lrv_a", "Rrv_a", "Lla_v", "Rla_v", "Llv_a", "Rlv_ao", "Cpa",
})

#: The keys of each section's entries (besides comments, keys starting with ``_``).
ENTRY_KEYS: dict[str, tuple[str, ...]] = {
    "vessels": ("vessel_id", "vessel_name", "zero_d_element_type", "zero_d_element_values",
                "boundary_conditions", "vessel_length"),
    "boundary_conditions": ("bc_name", "bc_type", "bc_values"),
    "junctions": ("junction_name", "junction_type", "junction_values", "inlet_vessels", "outlet_vessels",
                  "inlet_blocks", "outlet_blocks"),
    "valves": ("name", "type", "params"),
    "chambers": ("name", "type", "values", "activation_function"),
    "closed_loop_blocks": ("closed_loop_type", "cardiac_cycle_period", "outlet_blocks", "parameters"),
    "external_solver_coupling_blocks": ("name", "type", "location", "connected_block", "periodic", "values"),
}
SECTIONS = ("simulation_parameters", "boundary_conditions", "vessels", "junctions", "chambers", "valves",
            "closed_loop_blocks", "external_solver_coupling_blocks", "initial_condition", "initial_condition_d")
#: top-level keys the solver ignores but files carry (svZeroDSolver's calibration cases: y, dy,
#: calibration_parameters), kept as the network's ``extra``
TOP_LEVEL_EXTRAS = ("description", "y", "dy", "calibration_parameters")
#: ``simulation_parameters`` keys other tools read (rom2fmu's builders write density, viscosity
#: and model_name; svZeroDSolver 3.2 reads max_iter_error_to_warning), kept as its ``extra``
SIMULATION_EXTRAS = ("density", "viscosity", "model_name", "max_iter_error_to_warning")

#: ``simulation_parameters`` keys by type (the others are numbers)
SIMULATION_INT_KEYS = frozenset({
    "number_of_cardiac_cycles", "number_of_time_pts_per_cardiac_cycle", "maximum_nonlinear_iterations",
    "output_interval", "number_of_time_pts",
})
SIMULATION_BOOL_KEYS = frozenset({
    "steady_initial", "output_variable_based", "output_all_cycles", "output_mean_only",
    "output_derivative", "use_cycle_to_cycle_error", "coupled_simulation",
})
INT_MAX = 2**31 - 1
"""The largest integer parameter: svZeroDSolver reads them as C ints."""
