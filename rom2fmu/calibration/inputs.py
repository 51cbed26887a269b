"""Reading a calibration input: the network, the observations and which parameters to fit.

A calibration input is an svZeroDSolver network plus

- ``y`` / ``dy``: for every degree of freedom of the vessels and junctions (by name,
  ``flow:<upstream>:<downstream>``, ``pressure:<upstream>:<downstream>``), equal-length
  lists of observed values and time derivatives (CGS: mL/s, dyn/cm^2, and per second);
- ``calibration_parameters``: the stopping rules (``tolerance_gradient``,
  ``tolerance_increment``, ``maximum_iterations``, ``initial_damping_factor``).

Two schemas say which parameters are fitted:

- *global* (svZeroDSolver up to 3.1, the VMR files): every vessel's R, C, L and, when
  ``calibrate_stenosis_coefficient`` (default true), its stenosis coefficient (else it is
  held at 0); every junction with several outlets becomes a BloodVesselJunction whose
  per-outlet R, L (and stenosis coefficient) are fitted; ``set_capacitance_to_zero``
  writes C = 0 on output.
- *per block* (svZeroDSolver 3.2): a vessel or junction lists the parameters to fit in its
  own ``calibrate`` field; the others keep their input values.

As in the reference, the calibration model has only vessels and junctions: a junction with
one outlet is a NORMAL_JUNCTION (no parameters), one with several a BloodVesselJunction.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..network import schema
from ..network.model import Network
from ..network.svzerod_json import network_from_dict

GLOBAL, PER_BLOCK = "calibration_parameters", "calibrate"
#: keys of ``calibration_parameters`` only the global schema has
GLOBAL_KEYS = ("calibrate_stenosis_coefficient", "set_capacitance_to_zero")
#: the block types the calibration model is made of
VESSEL, SPLIT, JOIN = "BloodVessel", "BloodVesselJunction", "NORMAL_JUNCTION"


@dataclass
class Settings:
    """Levenberg-Marquardt stopping rules and damping (the reference's defaults)."""

    tolerance_gradient: float = 1e-5
    tolerance_increment: float = 1e-10
    maximum_iterations: int = 100
    initial_damping_factor: float = 1.0


@dataclass
class BlockSetup:
    """One block of the calibration model.

    ``ports``: the global variable names of its port unknowns, in the solver's local order
    (``P_in, Q_in, P_out, Q_out, P_out1, ...``); ``values``: every parameter's start value
    (a float, or one float per outlet for list parameters); ``active``: the names fitted.
    """

    name: str
    type: str
    section: str
    n_in: int
    n_out: int
    ports: list[str]
    values: dict[str, Any]
    active: tuple[str, ...]


@dataclass
class Problem:
    """A calibration input, read and checked."""

    schema: str
    settings: Settings
    blocks: list[BlockSetup]
    variables: list[str]
    #: observations, shape (observations, variables), in the order of ``variables``
    y: np.ndarray
    dy: np.ndarray
    calibrate_stenosis: bool = True
    zero_capacitance: bool = False


def _where(source: str, item: str, what: str) -> InputError:
    return InputError(f"{source}: {item}: {what}")


def which_schema(config: dict[str, Any], source: str) -> str:
    """``GLOBAL`` or ``PER_BLOCK``; an input mixing both is refused."""
    per_block = [b for key in ("vessels", "junctions") for b in config.get(key, []) if isinstance(b, dict) and PER_BLOCK in b]
    params = config.get("calibration_parameters", {})
    global_keys = [k for k in GLOBAL_KEYS if isinstance(params, dict) and k in params]
    if per_block and global_keys:
        raise _where(source, "calibration_parameters", f"'{global_keys[0]}' belongs to the global schema but blocks also "
                     "have 'calibrate' lists; use one schema (remove either)")
    return PER_BLOCK if per_block else GLOBAL


def read_settings(config: dict[str, Any], source: str) -> tuple[Settings, bool, bool]:
    """The stopping rules and the global schema's two switches (stenosis, zero C)."""
    raw = config.get("calibration_parameters")
    if not isinstance(raw, dict):
        raise _where(source, "calibration_parameters", "missing or not an object; add "
                     "{\"tolerance_gradient\": 1e-5, \"tolerance_increment\": 1e-10, \"maximum_iterations\": 100}")
    settings = Settings()
    for key, default in vars(Settings()).items():
        if key not in raw:
            continue
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise _where(source, f"calibration_parameters.{key}", f"expected a non-negative number, got {value!r}")
        if isinstance(default, int) and value != int(value):
            raise _where(source, f"calibration_parameters.{key}", f"expected an integer, got {value!r}")
        setattr(settings, key, type(default)(value))
    flags = []
    for key, default in zip(GLOBAL_KEYS, (True, False)):
        value = raw.get(key, default)
        if not isinstance(value, bool):
            raise _where(source, f"calibration_parameters.{key}", f"expected true or false, got {value!r}")
        flags.append(value)
    return settings, flags[0], flags[1]


def read_network(config: dict[str, Any], source: str) -> Network:
    """The network without the calibration keys, read (and checked) by the network reader."""
    plain = {k: v for k, v in config.items() if k not in ("y", "dy", "calibration_parameters")}
    for key in ("vessels", "junctions"):
        if key in plain and isinstance(plain[key], list):
            plain[key] = [{k: v for k, v in b.items() if k != PER_BLOCK} if isinstance(b, dict) else b for b in plain[key]]
    return network_from_dict(plain, source)


def _calibrate_list(raw: dict[str, Any], block_type: str, item: str, source: str) -> tuple[str, ...]:
    """A block's own ``calibrate`` list, each name checked against the block's parameters."""
    names = raw.get(PER_BLOCK, [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise _where(source, f"{item}.calibrate", f"expected a list of parameter names, got {names!r}")
    known = [p.name for p in schema.BLOCK_PARAMETERS[block_type]]
    for name in names:
        if name not in known:
            raise _where(source, f"{item}.calibrate", f"'{name}' is no parameter of a {block_type} "
                         f"(it has {', '.join(known)}); fix the name or remove it")
    return tuple(n for n in known if n in names)


def model_blocks(network: Network, config: dict[str, Any], kind: str, calibrate_stenosis: bool, source: str) -> list[BlockSetup]:
    """The vessels and junctions of the calibration model with their start values."""
    inlet_node: dict[str, str] = {}
    outlet_node: dict[str, str] = {}
    for v in network.vessels:
        if v.inlet_bc is not None:
            inlet_node[v.name] = f"{v.inlet_bc}:{v.name}"
        if v.outlet_bc is not None:
            outlet_node[v.name] = f"{v.name}:{v.outlet_bc}"
    for j in network.junctions:
        for name in j.inlets:
            outlet_node[name] = f"{name}:{j.name}"
        for name in j.outlets:
            inlet_node[name] = f"{j.name}:{name}"
    raw_vessels = {b.get("vessel_name"): b for b in config.get("vessels", [])}
    raw_junctions = {b.get("junction_name"): b for b in config.get("junctions", [])}
    out = []
    vessel_names = {v.name for v in network.vessels}
    for v in network.vessels:
        item = f"vessel '{v.name}'"
        if v.type != VESSEL:
            raise _where(source, item, f"calibration handles BloodVessel vessels only, not {v.type}")
        for side, nodes in (("inlet", inlet_node), ("outlet", outlet_node)):
            if v.name not in nodes:
                raise _where(source, item, f"its {side} is connected to neither a boundary condition nor a junction")
        values = {p.name: float(v.values.get(p.name, 0.0)) for p in schema.BLOCK_PARAMETERS[VESSEL]}
        if kind == GLOBAL:
            active = tuple(values) if calibrate_stenosis else ("R_poiseuille", "C", "L")
            if not calibrate_stenosis:
                values["stenosis_coefficient"] = 0.0
        else:
            active = _calibrate_list(raw_vessels[v.name], VESSEL, item, source)
        ports = []
        for node in (inlet_node[v.name], outlet_node[v.name]):
            ports += [f"pressure:{node}", f"flow:{node}"]
        out.append(BlockSetup(v.name, VESSEL, "vessels", 1, 1, ports, values, active))
    for j in network.junctions:
        item = f"junction '{j.name}'"
        for name in j.inlets + j.outlets:
            if name not in vessel_names:
                raise _where(source, item, f"connects '{name}', which is no vessel "
                             "(calibration models vessels and junctions only)")
        nodes = [f"{n}:{j.name}" for n in j.inlets] + [f"{j.name}:{n}" for n in j.outlets]
        ports = [f"{q}:{node}" for node in nodes for q in ("pressure", "flow")]
        if len(j.outlets) == 1:
            out.append(BlockSetup(j.name, JOIN, "junctions", len(j.inlets), 1, ports, {}, ()))
            continue
        if len(j.inlets) != 1:
            raise _where(source, item, f"has {len(j.inlets)} inlets and {len(j.outlets)} outlets; calibration turns a "
                         "junction with several outlets into a BloodVesselJunction, which has exactly one inlet")
        n = len(j.outlets)
        start = j.values if j.type == SPLIT else {}
        values = {p.name: [float(x) for x in start.get(p.name, [0.0] * n)] for p in schema.BLOCK_PARAMETERS[SPLIT]}
        if kind == GLOBAL:
            active = tuple(values) if calibrate_stenosis else ("R_poiseuille", "L")
            if not calibrate_stenosis:
                values["stenosis_coefficient"] = [0.0] * n
        else:
            active = _calibrate_list(raw_junctions[j.name], SPLIT, item, source)
        out.append(BlockSetup(j.name, SPLIT, "junctions", 1, n, ports, values, active))
    return out


def _observations(config: dict[str, Any], variables: list[str], source: str) -> tuple[np.ndarray, np.ndarray]:
    """``y`` and ``dy`` as arrays (observations, variables), every variable checked."""
    arrays = []
    length: tuple[str, int] | None = None
    for key in ("y", "dy"):
        table = config.get(key)
        if not isinstance(table, dict):
            raise _where(source, key, "missing or not an object mapping each degree of freedom to a list of observations")
        columns = []
        for var in variables:
            if var not in table:
                raise _where(source, f"{key}['{var}']", "missing: every flow and pressure of the vessels and junctions "
                             "needs observations (add the degree of freedom, e.g. from a 0D result with from_results=)")
            try:
                column = np.asarray(table[var], dtype=float)
            except (TypeError, ValueError):
                raise _where(source, f"{key}['{var}']", "expected a list of numbers") from None
            if column.ndim != 1 or column.size == 0:
                raise _where(source, f"{key}['{var}']", "expected a non-empty list of numbers")
            bad = np.flatnonzero(~np.isfinite(column))
            if bad.size:
                raise _where(source, f"{key}['{var}'][{bad[0]}]", f"observation {float(column[bad[0]])} is not finite; "
                             "remove the sample (from every degree of freedom) or fill it in")
            if length is None:
                length = (f"{key}['{var}']", column.size)
            elif column.size != length[1]:
                raise _where(source, f"{key}['{var}']", f"has {column.size} observations but {length[0]} has {length[1]}; "
                             "give every degree of freedom the same samples")
            columns.append(column)
        arrays.append(np.stack(columns, axis=1))
    return arrays[0], arrays[1]


def read_problem(config: dict[str, Any], source: str = "<calibration input>") -> Problem:
    """Read and check a calibration input of either schema (see the module docstring)."""
    if not isinstance(config, dict):
        raise InputError(f"{source}: top level: expected a JSON object")
    kind = which_schema(config, source)
    settings, calibrate_stenosis, zero_capacitance = read_settings(config, source)
    network = read_network(config, source)
    blocks = model_blocks(network, config, kind, calibrate_stenosis, source)
    if not any(b.active for b in blocks):
        raise InputError(f"{source}: vessels/junctions: no parameter is selected for calibration; list parameter names "
                         "in the 'calibrate' field of at least one vessel or junction")
    variables = list(dict.fromkeys(v for b in blocks for v in b.ports))
    y, dy = _observations(config, variables, source)
    return Problem(kind, settings, blocks, variables, y, dy, calibrate_stenosis, zero_capacitance)


def per_block_config(config: dict[str, Any], source: str = "<calibration input>") -> dict[str, Any]:
    """The same calibration in the per-block schema (svZeroDSolver 3.2's ``calibrate`` lists).

    Only the blocks' lists and the settings change (``y``/``dy`` are shared, not copied).
    ``set_capacitance_to_zero`` has no per-block equivalent and is refused.
    """
    if which_schema(config, source) == PER_BLOCK:
        return config
    settings, calibrate_stenosis, zero_capacitance = read_settings(config, source)
    if zero_capacitance:
        raise _where(source, "calibration_parameters.set_capacitance_to_zero",
                     "has no equivalent in the per-block schema; set it to false to convert")
    out = dict(config)
    out["calibration_parameters"] = dict(vars(settings))
    vessel_params = ["R_poiseuille", "C", "L"] + (["stenosis_coefficient"] if calibrate_stenosis else [])
    vessels = []
    for raw in config.get("vessels", []):
        raw = dict(raw, calibrate=vessel_params)
        if not calibrate_stenosis:
            raw["zero_d_element_values"] = dict(raw.get("zero_d_element_values", {}), stenosis_coefficient=0.0)
        vessels.append(raw)
    junctions = []
    for raw in config.get("junctions", []):
        raw = dict(raw)
        if len(raw.get("outlet_vessels", raw.get("outlet_blocks", []))) > 1:
            raw["calibrate"] = [p for p in vessel_params if p != "C"]
            if not calibrate_stenosis and raw.get("junction_type") == SPLIT:
                n = len(raw["outlet_vessels"] if "outlet_vessels" in raw else raw["outlet_blocks"])
                raw["junction_values"] = dict(raw.get("junction_values", {}), stenosis_coefficient=[0.0] * n)
        junctions.append(raw)
    out["vessels"], out["junctions"] = vessels, junctions
    return out
