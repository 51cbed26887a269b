"""Read svZeroDSolver JSON networks, validated before any work, with errors a user can act on.

Reading follows the reference reader (see ../shared/docs/svzerod-schema.md), stricter where
the reference would simulate nonsense. One ``InputError`` line names the file, the block, the
key and the fix for: a key that is unknown at any level (with the nearest valid name; keys
starting with ``_`` are comments), a missing required key, a wrong type, a non-finite number,
a negative resistance, capacitance or inductance (``schema.NONNEGATIVE``), simulation
parameters out of range, a block name that cannot be a CSV field or a file-name part
(``names.unsafe_name``), and the topology errors of ``topology.check_topology``.
Connections may be given by vessel ids or by block names.
"""
from __future__ import annotations

import math
import os
from typing import Any

from ..errors import InputError
from . import schema
from .jsonfile import read_json
from .model import (
    BoundaryCondition,
    Chamber,
    ClosedLoopHeart,
    CouplingBlock,
    Junction,
    Network,
    SimulationParameters,
    Valve,
    Vessel,
)
from .names import nearest, unsafe_name
from .simulation_checks import check_periods, check_simulation_parameters
from .topology import check_topology

SIM_FIELDS = {
    name: field for name, field in SimulationParameters.__dataclass_fields__.items() if name != "extra"
}


def load_network(path: str | os.PathLike[str]) -> Network:
    """Read an svZeroDSolver JSON file into a validated ``Network``."""
    data = read_json(path, "the network file", "the path of an svZeroDSolver JSON network")
    return network_from_dict(data, source=str(path))


def network_from_dict(data: Any, source: str = "<network>") -> Network:
    """Validate an svZeroDSolver JSON object and turn it into a ``Network``."""
    return _Reader(source).network(data)


class _Reader:
    """One pass over a JSON object, raising an ``InputError`` at the first problem."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.periods: list[tuple[str, float]] = []

    def fail(self, where: str, what: str) -> InputError:
        return InputError(f"{self.source}: {where}: {what}")

    def keys(self, where: str, raw: dict[str, Any], allowed: tuple[str, ...] | set[str]) -> None:
        """An unknown key (not a ``_`` comment) is an error naming the nearest allowed one."""
        for key in raw:
            if not isinstance(key, str) or key.startswith("_") or key in allowed:
                continue
            raise self.fail(where, f"unknown key '{key}'{nearest(key, allowed)}; allowed: "
                                   f"{', '.join(sorted(allowed))} (keys starting with '_' are comments)")

    # -- top level -------------------------------------------------------------------
    def network(self, data: Any) -> Network:
        if not isinstance(data, dict):
            raise self.fail("top level", "expected a JSON object with simulation_parameters and boundary_conditions")
        self.keys("top level", data, set(schema.SECTIONS) | set(schema.TOP_LEVEL_EXTRAS))
        for key in ("simulation_parameters", "boundary_conditions"):
            if key not in data:
                raise self.fail("top level", f"missing required key '{key}'; add it (see svZeroDSolver's input format)")
        sim = self.simulation_parameters(data["simulation_parameters"])
        if sim.cardiac_period is not None:
            self.periods.append(("simulation_parameters.cardiac_period", float(sim.cardiac_period)))
        vessels = [self.vessel(i, v) for i, v in enumerate(self.entries(data, "vessels"))]
        id_to_name = {}
        for v in vessels:
            if v.id in id_to_name:
                raise self.fail(f"vessel '{v.name}'",
                                f"vessel_id {v.id} is also used by '{id_to_name[v.id]}'; ids must be unique")
            id_to_name[v.id] = v.name
        coupling = [self.coupling(i, c) for i, c in enumerate(self.entries(data, "external_solver_coupling_blocks"))]
        bcs = [self.boundary_condition(i, b) for i, b in enumerate(self.entries(data, "boundary_conditions"))]
        junctions = [self.junction(i, j, id_to_name) for i, j in enumerate(self.entries(data, "junctions"))]
        hearts = self.entries(data, "closed_loop_blocks")
        if len(hearts) > 1:
            raise self.fail("closed_loop_blocks", "only one ClosedLoopHeartAndPulmonary block is allowed")
        heart = self.heart(hearts[0]) if hearts else None
        valves = [self.valve(i, v) for i, v in enumerate(self.entries(data, "valves"))]
        chambers = [self.chamber(i, c) for i, c in enumerate(self.entries(data, "chambers"))]
        network = Network(
            simulation_parameters=sim, boundary_conditions=bcs, vessels=vessels, junctions=junctions,
            chambers=chambers, valves=valves, closed_loop_heart=heart, coupling_blocks=coupling,
            initial_condition=self.initial("initial_condition", data.get("initial_condition", {})),
            initial_condition_d=self.initial("initial_condition_d", data.get("initial_condition_d", {})),
            extra={k: v for k, v in data.items() if k not in schema.SECTIONS},
        )
        problem = check_periods(self.periods, chambers)
        if problem:
            raise self.fail(*problem)
        check_topology(network, self.source)
        return network

    def entries(self, data: dict[str, Any], key: str) -> list[Any]:
        value = data.get(key, [])
        if not isinstance(value, list):
            raise self.fail(key, "expected a list of objects")
        for i, item in enumerate(value):
            if not isinstance(item, dict):
                raise self.fail(f"{key}[{i}]", "expected a JSON object")
        return value

    def simulation_parameters(self, raw: Any) -> SimulationParameters:
        where = "simulation_parameters"
        if not isinstance(raw, dict):
            raise self.fail(where, "expected a JSON object")
        self.keys(where, raw, set(SIM_FIELDS) | set(schema.SIMULATION_EXTRAS))
        sim = SimulationParameters()
        for key, value in raw.items():
            if key not in SIM_FIELDS:
                if key in ("density", "viscosity"):
                    value = self.number(f"{where}.{key}", value)
                    if value <= 0:
                        raise self.fail(f"{where}.{key}", f"{value!r} must be positive; give the blood's {key}")
                sim.extra[key] = value
                continue
            if key in schema.SIMULATION_BOOL_KEYS:
                if not isinstance(value, bool):
                    raise self.fail(f"{where}.{key}", f"expected true or false, got {value!r}")
            elif key in schema.SIMULATION_INT_KEYS:
                value = self.number(f"{where}.{key}", value)
                if value != int(value) or abs(value) > schema.INT_MAX:
                    raise self.fail(f"{where}.{key}", f"expected an integer up to {schema.INT_MAX}, got {value!r}")
                value = int(value)
            else:
                value = self.number(f"{where}.{key}", value)
            setattr(sim, key, value)
        problem = check_simulation_parameters(sim)
        if problem:
            raise self.fail(*problem)
        return sim

    # -- values ----------------------------------------------------------------------
    def number(self, where: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {value!r}")
        try:
            finite = float(value) - float(value) == 0.0
        except OverflowError:
            finite = False
        if not finite:
            raise self.fail(where, f"value {value!r:.40} is not finite; give a finite number")
        return value

    def values(self, where: str, block_type: str, raw: Any, params: tuple[schema.Param, ...],
               series_period: bool = True) -> dict[str, Any]:
        """Validate a block's value object against its parameter list."""
        if not isinstance(raw, dict):
            raise self.fail(where, "expected a JSON object of values")
        known = {p.name for p in params}
        has_series = any(p.kind == "series" for p in params)
        allowed = known | ({"t"} if has_series else set())
        for key in raw:
            if isinstance(key, str) and not key.startswith("_") and key not in allowed:
                raise self.fail(where, f"unknown parameter '{key}'{nearest(key, allowed)} for a {block_type} block "
                                       f"(allowed: {', '.join(sorted(allowed)) or 'none'})")
        times = None
        if has_series and "t" in raw:
            times = self.number_list(f"{where}.t", raw["t"])
        out: dict[str, Any] = {}
        for p in params:
            if p.name not in raw:
                if p.required:
                    raise self.fail(where, f"missing required parameter '{p.name}' for a {block_type} block")
                continue
            key_where = f"{where}.{p.name}"
            value = raw[p.name]
            if p.kind == "flag":
                if not isinstance(value, bool):
                    raise self.fail(key_where, f"expected true or false, got {value!r}")
                out[p.name] = value
                continue
            if p.kind == "name":
                out[p.name] = self.text(where, raw, p.name)
                continue
            numbers = [self.number(key_where, value)] if p.kind == "scalar" else \
                self.number_list(key_where, value, allow_scalar=True)
            if p.name in schema.NONNEGATIVE and min(numbers) < 0:
                raise self.fail(key_where, f"{min(numbers)!r} is negative; a resistance, capacitance or "
                                           "inductance is zero or positive")
            if p.kind == "scalar":
                out[p.name] = numbers[0]
            elif p.kind == "list":
                out[p.name] = numbers
            else:  # series
                out[p.name] = self.series(where, p.name, numbers, times, value, series_period)
        if times is not None:
            out["t"] = raw["t"]
        return out

    def series(self, where: str, name: str, series: list[float], times: list[float] | None, value: Any,
               periodic: bool) -> Any:
        """A time-dependent value: a constant, or a list over the block's strictly increasing ``t``."""
        if len(series) > 1 and times is not None and len(set(series)) == 1 and len(set(times)) == 1:
            return series[0]  # a placeholder an external solver overwrites (t = [1, 1]): a constant
        if len(series) > 1:
            if times is None:
                raise self.fail(where, f"'{name}' varies in time but the block has no 't' list")
            if len(times) != len(series):
                raise self.fail(where, f"'{name}' has {len(series)} values but 't' has {len(times)}")
            if any(b <= a for a, b in zip(times, times[1:])):
                raise self.fail(f"{where}.t", "times must increase strictly")
            if periodic:
                self.periods.append((where, times[-1] - times[0]))
        return value

    def number_list(self, where: str, value: Any, allow_scalar: bool = False) -> list[float]:
        if allow_scalar and not isinstance(value, list):
            return [self.number(where, value)]
        if not isinstance(value, list) or not value:
            raise self.fail(where, f"expected a non-empty list of numbers, got {value!r:.60}")
        try:  # the common case, fast: plain finite numbers
            if all(type(v) in (int, float) for v in value) and all(map(math.isfinite, value)):
                return list(value)
        except OverflowError:  # an integer too large for a float: named below
            pass
        return [self.number(f"{where}[{i}]", v) for i, v in enumerate(value)]

    def text(self, where: str, raw: dict[str, Any], key: str) -> str:
        """The name under ``key``: required, non-empty, safe as a CSV field and a file-name part."""
        if key not in raw:
            raise self.fail(where, f"missing required key '{key}'")
        return self.name(f"{where}.{key}", raw[key])

    def name(self, where: str, value: Any) -> str:
        if not isinstance(value, str) or not value:
            raise self.fail(where, f"expected a non-empty name, got {value!r:.60}")
        problem = unsafe_name(value)
        if problem:
            raise self.fail(where, f"name {value!r} {problem}; names become CSV fields and file "
                                   "names: rename it without commas, quotes, slashes or line breaks")
        return value

    def names(self, where: str, raw: dict[str, Any], key: str) -> list[str]:
        value = raw[key]
        if not isinstance(value, list):
            raise self.fail(f"{where}.{key}", f"expected a list of block names, got {value!r:.60}")
        return [self.name(f"{where}.{key}[{i}]", v) for i, v in enumerate(value)]

    def block_type(self, where: str, raw: dict[str, Any], key: str, allowed: tuple[str, ...]) -> str:
        name = self.text(where, raw, key)
        if name not in allowed:
            raise self.fail(where, f"unknown {key} '{name}'{nearest(name, allowed)} (known: {', '.join(allowed)})")
        return name

    # -- sections --------------------------------------------------------------------
    def vessel(self, i: int, raw: dict[str, Any]) -> Vessel:
        name = self.text(f"vessels[{i}]", raw, "vessel_name")
        where = f"vessel '{name}'"
        self.keys(where, raw, schema.ENTRY_KEYS["vessels"])
        vid = raw.get("vessel_id")
        if isinstance(vid, bool) or not isinstance(vid, int):
            raise self.fail(where, f"'vessel_id' is {vid!r:.40}; give an integer id")
        vtype = self.block_type(where, raw, "zero_d_element_type", schema.VESSEL_TYPES)
        if "zero_d_element_values" not in raw:
            raise self.fail(where, "missing required key 'zero_d_element_values'")
        values = self.values(where, vtype, raw["zero_d_element_values"], schema.BLOCK_PARAMETERS[vtype])
        bcs = raw.get("boundary_conditions", {})
        if not isinstance(bcs, dict):
            raise self.fail(where, "boundary_conditions must be an object with 'inlet' and/or 'outlet' names")
        self.keys(f"{where}.boundary_conditions", bcs, ("inlet", "outlet"))
        ends = {end: self.text(f"{where}.boundary_conditions", bcs, end) for end in ("inlet", "outlet") if end in bcs}
        length = raw.get("vessel_length")
        if length is not None and self.number(f"{where}.vessel_length", length) < 0:
            raise self.fail(f"{where}.vessel_length", f"{length!r} is negative; give the length (or leave it out)")
        return Vessel(id=vid, name=name, type=vtype, values=values, inlet_bc=ends.get("inlet"),
                      outlet_bc=ends.get("outlet"), length=length)

    def named_block(self, section: str, i: int, raw: dict[str, Any], label: str, keys: tuple[str, str, str],
                    types: tuple[str, ...], values_required: bool = True, periodic: bool = True):
        """(name, where, type, values) of a section entry whose keys are (name, type, values)."""
        name_key, type_key, values_key = keys
        name = self.text(f"{section}[{i}]", raw, name_key)
        where = f"{label} '{name}'"
        self.keys(where, raw, schema.ENTRY_KEYS[section])
        btype = self.block_type(where, raw, type_key, types)
        if values_required and values_key not in raw:
            raise self.fail(where, f"missing required key '{values_key}'")
        values = self.values(where, btype, raw.get(values_key, {}), schema.BLOCK_PARAMETERS[btype], series_period=periodic)
        return name, where, btype, values

    def boundary_condition(self, i: int, raw: dict[str, Any]) -> BoundaryCondition:
        name, _, bctype, values = self.named_block("boundary_conditions", i, raw, "boundary condition",
                                                   ("bc_name", "bc_type", "bc_values"), schema.BC_TYPES)
        return BoundaryCondition(name=name, type=bctype, values=values)

    def junction(self, i: int, raw: dict[str, Any], id_to_name: dict[int, str]) -> Junction:
        name, where, jtype, values = self.named_block("junctions", i, raw, "junction",
                                                      ("junction_name", "junction_type", "junction_values"),
                                                      schema.JUNCTION_TYPES, values_required=False)
        if "inlet_vessels" in raw and "outlet_vessels" in raw:
            sides = []
            for key in ("inlet_vessels", "outlet_vessels"):
                ids = raw[key]
                if not isinstance(ids, list):
                    raise self.fail(where, f"'{key}' must be a list of vessel ids")
                for vid in ids:
                    if isinstance(vid, bool) or not isinstance(vid, int) or vid not in id_to_name:
                        raise self.fail(where, f"'{key}' names vessel id {vid!r:.40}, which no vessel has; "
                                               "give the vessel_id of an existing vessel")
                sides.append([id_to_name[vid] for vid in ids])
            inlets, outlets, by_ids = sides[0], sides[1], True
        elif "inlet_blocks" in raw and "outlet_blocks" in raw:
            inlets, outlets = self.names(where, raw, "inlet_blocks"), self.names(where, raw, "outlet_blocks")
            by_ids = False
        else:
            raise self.fail(where, "give both inlet_vessels and outlet_vessels (ids) or inlet_blocks and outlet_blocks (names)")
        if not inlets or not outlets:
            raise self.fail(where, "a junction needs at least one inlet and one outlet")
        if jtype == "BloodVesselJunction":
            if len(inlets) != 1:
                raise self.fail(where, f"a BloodVesselJunction has exactly one inlet, not {len(inlets)}")
            for key, value in values.items():
                if len(value) != len(outlets):
                    raise self.fail(where, f"'{key}' has {len(value)} entries for {len(outlets)} outlets")
        if jtype == "resistive_junction" and len(values["R"]) not in (1, len(inlets) + len(outlets)):
            raise self.fail(where, f"'R' needs one value per inlet and outlet ({len(inlets) + len(outlets)}) or a single value")
        return Junction(name=name, type=jtype, inlets=inlets, outlets=outlets, values=values, by_vessel_ids=by_ids)

    def heart(self, raw: dict[str, Any]) -> ClosedLoopHeart:
        where = "closed_loop_blocks[0]"
        self.keys(where, raw, schema.ENTRY_KEYS["closed_loop_blocks"])
        self.block_type(where, raw, "closed_loop_type", ("ClosedLoopHeartAndPulmonary",))
        for key in ("cardiac_cycle_period", "outlet_blocks", "parameters"):
            if key not in raw:
                raise self.fail(where, f"missing required key '{key}'")
        period = self.number(f"{where}.cardiac_cycle_period", raw["cardiac_cycle_period"])
        if period <= 0:
            raise self.fail(f"{where}.cardiac_cycle_period", "must be positive")
        self.periods.append((f"{where}.cardiac_cycle_period", period))
        params = self.values("ClosedLoopHeartAndPulmonary block 'CLH'", "ClosedLoopHeartAndPulmonary",
                             raw["parameters"], schema.BLOCK_PARAMETERS["ClosedLoopHeartAndPulmonary"])
        return ClosedLoopHeart(cardiac_cycle_period=period, outlet_blocks=self.names(where, raw, "outlet_blocks"),
                               parameters=params)

    def valve(self, i: int, raw: dict[str, Any]) -> Valve:
        name, _, vtype, values = self.named_block("valves", i, raw, "valve", ("name", "type", "params"),
                                                  schema.VALVE_TYPES)
        up, down = values.pop("upstream_block"), values.pop("downstream_block")
        return Valve(name=name, type=vtype, values=values, upstream=up, downstream=down)

    def chamber(self, i: int, raw: dict[str, Any]) -> Chamber:
        name, where, ctype, values = self.named_block("chambers", i, raw, "chamber", ("name", "type", "values"),
                                                      schema.CHAMBER_TYPES, values_required=False)
        activation = None
        if "activation_function" in raw:
            act = raw["activation_function"]
            if not isinstance(act, dict):
                raise self.fail(where, "activation_function must be an object")
            atype = self.block_type(f"{where}.activation_function", act, "type", tuple(schema.ACTIVATION_PARAMETERS))
            body = {k: v for k, v in act.items() if k != "type"}
            activation = {"type": atype, **self.values(f"{where}.activation_function", atype, body,
                                                        schema.ACTIVATION_PARAMETERS[atype])}
        elif ctype != "ChamberElastanceInductor":
            raise self.fail(where, "missing required key 'activation_function'")
        return Chamber(name=name, type=ctype, values=values, activation=activation)

    def coupling(self, i: int, raw: dict[str, Any]) -> CouplingBlock:
        name = self.text(f"external_solver_coupling_blocks[{i}]", raw, "name")
        where = f"coupling block '{name}'"
        self.keys(where, raw, schema.ENTRY_KEYS["external_solver_coupling_blocks"])
        ctype = self.block_type(where, raw, "type", schema.COUPLING_TYPES)
        location = self.text(where, raw, "location")
        if location not in ("inlet", "outlet"):
            raise self.fail(f"{where}.location", f"must be 'inlet' or 'outlet', not {location!r}")
        connected = self.text(where, raw, "connected_block")
        periodic = raw.get("periodic", True)
        if not isinstance(periodic, bool):
            raise self.fail(f"{where}.periodic", "expected true or false")
        if "values" not in raw:
            raise self.fail(where, "missing required key 'values'")
        values = self.values(where, ctype, raw["values"], schema.BLOCK_PARAMETERS[ctype], series_period=periodic)
        return CouplingBlock(name=name, type=ctype, location=location, connected_block=connected,
                             values=values, periodic=periodic)

    def initial(self, key: str, raw: Any) -> dict[str, float]:
        if not isinstance(raw, dict):
            raise self.fail(key, "expected an object of variable names and values")
        return {name: self.number(f"{key}.{name}", v) for name, v in raw.items() if not name.startswith("_")}
