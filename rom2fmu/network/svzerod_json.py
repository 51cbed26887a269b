"""Read and write svZeroDSolver JSON networks, with errors a user can act on.

Reading follows the reference reader (see ../shared/docs/svzerod-schema.md): keys starting
with ``_`` inside a block's values are comments; any other unknown key, a missing required
key, a wrong type or a non-finite number is an ``InputError`` naming the file, the block and
the key. Connections may be given by vessel ids or by block names.
"""
from __future__ import annotations

import json
import math
import os
from typing import Any

from ..errors import InputError
from . import schema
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
from .jsonfile import read_json
from .topology import check_topology

_SIM_FIELDS = {
    name: field for name, field in SimulationParameters.__dataclass_fields__.items() if name != "extra"
}
_INT_SIM_KEYS = {
    "number_of_cardiac_cycles", "number_of_time_pts_per_cardiac_cycle", "maximum_nonlinear_iterations",
    "output_interval", "number_of_time_pts",
}
_BOOL_SIM_KEYS = {
    "steady_initial", "output_variable_based", "output_all_cycles", "output_mean_only",
    "output_derivative", "use_cycle_to_cycle_error", "coupled_simulation",
}


def load_network(path: str | os.PathLike[str]) -> Network:
    """Read an svZeroDSolver JSON file into a validated ``Network``."""
    data = read_json(path, "the network file", "the path of an svZeroDSolver JSON network")
    return network_from_dict(data, source=str(path))


def network_from_dict(data: Any, source: str = "<network>") -> Network:
    """Validate an svZeroDSolver JSON object and turn it into a ``Network``."""
    reader = _Reader(source)
    return reader.network(data)


def network_to_dict(network: Network) -> dict[str, Any]:
    """The svZeroDSolver JSON object of ``network`` (inverse of ``network_from_dict``)."""
    sim = network.simulation_parameters
    sim_dict: dict[str, Any] = dict(sim.extra)
    for name, field in _SIM_FIELDS.items():
        value = getattr(sim, name)
        if value is not None and (value != field.default or name.startswith("number_of")):
            sim_dict[name] = value
    out: dict[str, Any] = dict(network.extra)
    out["simulation_parameters"] = sim_dict
    out["boundary_conditions"] = [
        {"bc_name": bc.name, "bc_type": bc.type, "bc_values": dict(bc.values)}
        for bc in network.boundary_conditions
    ]
    if network.vessels:
        out["vessels"] = [_vessel_dict(v) for v in network.vessels]
    if network.junctions:
        ids = {v.name: v.id for v in network.vessels}
        out["junctions"] = [_junction_dict(j, ids) for j in network.junctions]
    if network.chambers:
        out["chambers"] = [
            {"type": c.type, "name": c.name, "values": dict(c.values),
             **({"activation_function": dict(c.activation)} if c.activation is not None else {})}
            for c in network.chambers
        ]
    if network.valves:
        out["valves"] = [
            {"type": v.type, "name": v.name,
             "params": {**v.values, "upstream_block": v.upstream, "downstream_block": v.downstream}}
            for v in network.valves
        ]
    if network.closed_loop_heart is not None:
        h = network.closed_loop_heart
        out["closed_loop_blocks"] = [{
            "closed_loop_type": h.type, "cardiac_cycle_period": h.cardiac_cycle_period,
            "outlet_blocks": list(h.outlet_blocks), "parameters": dict(h.parameters),
        }]
    if network.coupling_blocks:
        out["external_solver_coupling_blocks"] = [
            {"name": c.name, "type": c.type, "location": c.location, "connected_block": c.connected_block,
             "periodic": c.periodic, "values": dict(c.values)}
            for c in network.coupling_blocks
        ]
    if network.initial_condition:
        out["initial_condition"] = dict(network.initial_condition)
    if network.initial_condition_d:
        out["initial_condition_d"] = dict(network.initial_condition_d)
    return out


def save_network(network: Network, path: str | os.PathLike[str]) -> None:
    """Write ``network`` as svZeroDSolver JSON, atomically."""
    from ..atomic import write_text_atomic  # noqa: PLC0415 - atomic.py is not part of an FMU's copy

    write_text_atomic(path, json.dumps(network_to_dict(network), indent=2) + "\n")


def _vessel_dict(v: Vessel) -> dict[str, Any]:
    d: dict[str, Any] = {"vessel_id": v.id, "vessel_name": v.name, "zero_d_element_type": v.type,
                         "zero_d_element_values": dict(v.values)}
    bcs = {k: n for k, n in (("inlet", v.inlet_bc), ("outlet", v.outlet_bc)) if n is not None}
    if bcs:
        d["boundary_conditions"] = bcs
    if v.length is not None:
        d["vessel_length"] = v.length
    return d


def _junction_dict(j: Junction, ids: dict[str, int]) -> dict[str, Any]:
    d: dict[str, Any] = {"junction_name": j.name, "junction_type": j.type}
    if j.by_vessel_ids:
        d["inlet_vessels"] = [ids[n] for n in j.inlets]
        d["outlet_vessels"] = [ids[n] for n in j.outlets]
    else:
        d["inlet_blocks"] = list(j.inlets)
        d["outlet_blocks"] = list(j.outlets)
    if j.values:
        d["junction_values"] = dict(j.values)
    return d


class _Reader:
    """One pass over a JSON object, raising an ``InputError`` at the first problem."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.periods: list[tuple[str, float]] = []

    def fail(self, where: str, what: str) -> InputError:
        return InputError(f"{self.source}: {where}: {what}")

    # -- top level -------------------------------------------------------------------
    def network(self, data: Any) -> Network:
        if not isinstance(data, dict):
            raise self.fail("top level", "expected a JSON object with simulation_parameters and boundary_conditions")
        for key in ("simulation_parameters", "boundary_conditions"):
            if key not in data:
                raise self.fail("top level", f"missing required key '{key}'; add it (see svZeroDSolver's input format)")
        sim = self.simulation_parameters(data["simulation_parameters"])
        if sim.cardiac_period is not None and sim.cardiac_period > 0:
            self.periods.append(("simulation_parameters.cardiac_period", float(sim.cardiac_period)))
        vessels = [self.vessel(i, v) for i, v in enumerate(self.entries(data, "vessels"))]
        id_to_name = {}
        for v in vessels:
            if v.id in id_to_name:
                raise self.fail(f"vessel '{v.name}'", f"vessel_id {v.id} is also used by '{id_to_name[v.id]}'; ids must be unique")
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
            extra={k: v for k, v in data.items() if k not in _SECTIONS},
        )
        self.check_periods()
        self.check_contractions(chambers)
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
        if not isinstance(raw, dict):
            raise self.fail("simulation_parameters", "expected a JSON object")
        sim = SimulationParameters()
        for key, value in raw.items():
            if key not in _SIM_FIELDS:
                sim.extra[key] = value
                continue
            where = f"simulation_parameters.{key}"
            if key in _BOOL_SIM_KEYS:
                if not isinstance(value, bool):
                    raise self.fail(where, f"expected true or false, got {value!r}")
            elif key in _INT_SIM_KEYS:
                if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value):
                    raise self.fail(where, f"expected an integer, got {value!r}")
                value = int(value)
                if value < 1:
                    raise self.fail(where, f"must be at least 1, got {value}")
            else:
                value = self.number(where, value)
            setattr(sim, key, value)
        if not sim.coupled_simulation:
            for key in ("number_of_cardiac_cycles", "number_of_time_pts_per_cardiac_cycle"):
                if getattr(sim, key) is None:
                    raise self.fail("simulation_parameters", f"missing required key '{key}'")
            if sim.number_of_time_pts_per_cardiac_cycle < 2:
                raise self.fail("simulation_parameters.number_of_time_pts_per_cardiac_cycle",
                                "must be at least 2 (both ends of the cycle)")
            if sim.use_cycle_to_cycle_error and sim.number_of_cardiac_cycles < 2:
                raise self.fail("simulation_parameters.number_of_cardiac_cycles",
                                "use_cycle_to_cycle_error needs at least 2 cycles")
        elif sim.number_of_time_pts is None:
            raise self.fail("simulation_parameters", "coupled_simulation needs 'number_of_time_pts'")
        return sim

    # -- values ----------------------------------------------------------------------
    def number(self, where: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {value!r}")
        if not math.isfinite(value):
            raise self.fail(where, f"value {value!r} is not finite; give a finite number")
        return value

    def values(self, where: str, block_type: str, raw: Any, params: tuple[schema.Param, ...],
               series_period: bool = True) -> dict[str, Any]:
        """Validate a block's value object against its parameter list."""
        if not isinstance(raw, dict):
            raise self.fail(where, "expected a JSON object of values")
        known = {p.name for p in params}
        has_series = any(p.kind == "series" for p in params)
        out: dict[str, Any] = {}
        for key, value in raw.items():
            if key.startswith("_"):
                continue
            if key == "t" and has_series:
                continue
            if key not in known:
                allowed = ", ".join(sorted(known | ({"t"} if has_series else set()))) or "none"
                raise self.fail(where, f"unknown parameter '{key}' for a {block_type} block (allowed: {allowed})")
        times = None
        if has_series and "t" in raw:
            times = self.number_list(f"{where}.t", raw["t"])
        for p in params:
            key_where = f"{where}.{p.name}"
            if p.name not in raw:
                if p.required:
                    raise self.fail(where, f"missing required parameter '{p.name}' for a {block_type} block")
                continue
            value = raw[p.name]
            if p.kind == "scalar":
                out[p.name] = self.number(key_where, value)
            elif p.kind == "flag":
                if not isinstance(value, bool):
                    raise self.fail(key_where, f"expected true or false, got {value!r}")
                out[p.name] = value
            elif p.kind == "name":
                if not isinstance(value, str):
                    raise self.fail(key_where, f"expected a block name, got {value!r}")
                out[p.name] = value
            elif p.kind == "list":
                out[p.name] = self.number_list(key_where, value, allow_scalar=True)
            else:  # series
                series = self.number_list(key_where, value, allow_scalar=True)
                if len(series) > 1 and times is not None and len(set(series)) == 1 and len(set(times)) == 1:
                    # a placeholder an external solver overwrites (t = [1, 1]): a constant
                    out[p.name] = series[0]
                    continue
                if len(series) > 1:
                    if times is None:
                        raise self.fail(where, f"'{p.name}' varies in time but the block has no 't' list")
                    if len(times) != len(series):
                        raise self.fail(where, f"'{p.name}' has {len(series)} values but 't' has {len(times)}")
                    if any(b <= a for a, b in zip(times, times[1:])):
                        raise self.fail(f"{where}.t", "times must increase strictly")
                    if series_period:
                        self.periods.append((where, times[-1] - times[0]))
                out[p.name] = value
        if times is not None:
            out["t"] = raw["t"]
        return out

    def number_list(self, where: str, value: Any, allow_scalar: bool = False) -> list[float]:
        if allow_scalar and not isinstance(value, list):
            return [self.number(where, value)]
        if not isinstance(value, list) or not value:
            raise self.fail(where, f"expected a non-empty list of numbers, got {value!r}")
        return [self.number(f"{where}[{i}]", v) for i, v in enumerate(value)]

    def text(self, where: str, raw: dict[str, Any], key: str) -> str:
        if key not in raw:
            raise self.fail(where, f"missing required key '{key}'")
        if not isinstance(raw[key], str) or not raw[key]:
            raise self.fail(f"{where}.{key}", f"expected a non-empty name, got {raw[key]!r}")
        return raw[key]

    def block_type(self, where: str, raw: dict[str, Any], key: str, allowed: tuple[str, ...]) -> str:
        name = self.text(where, raw, key)
        if name not in allowed:
            raise self.fail(where, f"unknown {key} '{name}' (known: {', '.join(allowed)})")
        return name

    # -- sections --------------------------------------------------------------------
    def vessel(self, i: int, raw: dict[str, Any]) -> Vessel:
        where = f"vessels[{i}]"
        name = self.text(where, raw, "vessel_name")
        where = f"vessel '{name}'"
        if "vessel_id" not in raw or isinstance(raw["vessel_id"], bool) or not isinstance(raw["vessel_id"], int):
            raise self.fail(where, "missing or non-integer 'vessel_id'")
        vtype = self.block_type(where, raw, "zero_d_element_type", schema.VESSEL_TYPES)
        if "zero_d_element_values" not in raw:
            raise self.fail(where, "missing required key 'zero_d_element_values'")
        values = self.values(where, vtype, raw["zero_d_element_values"], schema.BLOCK_PARAMETERS[vtype])
        bcs = raw.get("boundary_conditions", {})
        if not isinstance(bcs, dict) or any(k not in ("inlet", "outlet") for k in bcs if not k.startswith("_")):
            raise self.fail(where, "boundary_conditions must be an object with 'inlet' and/or 'outlet' names")
        length = raw.get("vessel_length")
        return Vessel(id=raw["vessel_id"], name=name, type=vtype, values=values,
                      inlet_bc=bcs.get("inlet"), outlet_bc=bcs.get("outlet"),
                      length=None if length is None else self.number(f"{where}.vessel_length", length))

    def named_block(self, section: str, i: int, raw: dict[str, Any], label: str, keys: tuple[str, str, str],
                    types: tuple[str, ...], values_required: bool = True, periodic: bool = True):
        """(name, where, type, values) of a section entry whose keys are (name, type, values)."""
        name_key, type_key, values_key = keys
        name = self.text(f"{section}[{i}]", raw, name_key)
        where = f"{label} '{name}'"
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
        name = self.text(f"junctions[{i}]", raw, "junction_name")
        where = f"junction '{name}'"
        jtype = self.block_type(where, raw, "junction_type", schema.JUNCTION_TYPES)
        values = self.values(where, jtype, raw.get("junction_values", {}), schema.BLOCK_PARAMETERS[jtype])
        if "inlet_vessels" in raw and "outlet_vessels" in raw:
            names = []
            for key in ("inlet_vessels", "outlet_vessels"):
                ids = raw[key]
                if not isinstance(ids, list):
                    raise self.fail(where, f"'{key}' must be a list of vessel ids")
                for vid in ids:
                    if vid not in id_to_name:
                        raise self.fail(where, f"'{key}' names vessel id {vid!r}, which no vessel has")
                names.append([id_to_name[vid] for vid in ids])
            inlets, outlets, by_ids = names[0], names[1], True
        elif "inlet_blocks" in raw and "outlet_blocks" in raw:
            inlets, outlets, by_ids = list(raw["inlet_blocks"]), list(raw["outlet_blocks"]), False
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
        return ClosedLoopHeart(cardiac_cycle_period=period, outlet_blocks=list(raw["outlet_blocks"]), parameters=params)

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

    def check_periods(self) -> None:
        if not self.periods:
            return
        first_where, first = self.periods[0]
        for where, period in self.periods[1:]:
            if period != first:
                raise InputError(
                    f"{self.source}: inconsistent cardiac cycle period: {first_where} gives {first:g} s "
                    f"but {where} gives {period:g} s; make all time-dependent inputs share one period"
                )

    def check_contractions(self, chambers: list[Chamber]) -> None:
        """A half-cosine contraction must end within its cycle: the activation is evaluated at
        the time within the cycle, so a longer one would be cut off, its elastance dropping to
        diastole in one step."""
        if not self.periods:
            return
        where, period = self.periods[0]
        for c in chambers:
            act = c.activation or {}
            if act.get("type") == "half_cosine" and act["t_active"] + act["t_twitch"] > period:
                raise self.fail(f"chamber '{c.name}'.activation_function",
                                f"contraction t_active + t_twitch = {act['t_active'] + act['t_twitch']:g} s is longer "
                                f"than the cardiac period {period:g} s ({where}); shorten t_twitch or lengthen the period")


_SECTIONS = {
    "simulation_parameters", "boundary_conditions", "vessels", "junctions", "chambers", "valves",
    "closed_loop_blocks", "external_solver_coupling_blocks", "initial_condition", "initial_condition_d",
}
