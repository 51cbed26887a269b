"""svZeroDSolver JSON networks, both ways: ``load_network`` / ``network_from_dict`` read and
validate (``svzerod_reader``), ``network_to_dict`` / ``save_network`` write.

A network read and written again loses nothing (comments and keys the solver ignores are kept).
"""
from __future__ import annotations

import json
import os
from typing import Any

from .model import Junction, Network, Vessel
from .svzerod_reader import SIM_FIELDS, load_network, network_from_dict

__all__ = ["load_network", "network_from_dict", "network_to_dict", "save_network"]


def network_to_dict(network: Network) -> dict[str, Any]:
    """The svZeroDSolver JSON object of ``network`` (inverse of ``network_from_dict``)."""
    sim = network.simulation_parameters
    sim_dict: dict[str, Any] = dict(sim.extra)
    for name, field in SIM_FIELDS.items():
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
