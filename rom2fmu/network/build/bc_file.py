"""rom2fmu's own boundary-condition file (``.json``, ``.yaml`` or ``.yml``; docs/boundary-conditions.md).

YAML is read with YAML 1.2's rules for numbers and booleans (PyYAML follows YAML 1.1, where
``1.0e5`` is a string and ``no`` a boolean), so what a reader of the file sees is what it means.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from rom2fmu import physics
from rom2fmu.errors import InputError
from rom2fmu.network.build.conditions import (
    RCR,
    BoundaryConditions,
    Coronary,
    Inflow,
    OutletBC,
    Resistance,
    check_outlet,
    check_waveform,
    finite_number,
)
from rom2fmu.network.build.simvascular import FLOW_UNITS_ML_S, inflow_from_samples, read_inflow
from rom2fmu.network.jsonfile import read_json, read_text
from rom2fmu.network.names import nearest

_PRESSURE_UNITS = {"dyn/cm2": 1.0, "mmHg": physics.MMHG}
_FIELDS = {"RCR": ("Rp", "C", "Rd"), "RESISTANCE": ("R",), "CORONARY": ("Ra1", "Ra2", "Ca", "Cc", "Rv1")}
_OPTIONAL = {"RCR": ("Pd",), "RESISTANCE": ("Pd",), "CORONARY": ("P_v", "t", "Pim")}
_TOP_KEYS = ("pressure_unit", "inflow", "outlets")
_INFLOW_KEYS = ("file", "flow_unit", "t", "Q", "sign")
_EXPECTED = "a rom2fmu BC file (docs/boundary-conditions.md)"

#: YAML 1.2 core schema: floats (``1e5``, ``1.0e5``, ``.5``, ``.inf``) and booleans (true/false only)
_YAML12_FLOAT = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                           r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_YAML12_BOOL = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")


def _yaml_loader() -> type:
    """PyYAML's safe loader with YAML 1.2's float and boolean resolvers instead of 1.1's, and a
    key given twice in a mapping an error (PyYAML silently keeps the last)."""
    import yaml  # noqa: PLC0415 - only YAML files need it

    class Loader(yaml.SafeLoader):
        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=True)
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} appears twice in one mapping", key_node.start_mark)
                seen.add(key)
            return super().construct_mapping(node, deep)

    replaced = {"tag:yaml.org,2002:float", "tag:yaml.org,2002:bool"}
    Loader.yaml_implicit_resolvers = {
        first: [(tag, regexp) for tag, regexp in resolvers if tag not in replaced]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }
    Loader.add_implicit_resolver("tag:yaml.org,2002:bool", _YAML12_BOOL, list("tTfF"))
    Loader.add_implicit_resolver("tag:yaml.org,2002:float", _YAML12_FLOAT, list("-+.0123456789"))
    return Loader


def _value(d: dict, key: str, where: str) -> float:
    if key not in d:
        raise InputError(f"{where}: key {key!r} missing; add it")
    return finite_number(d[key], f"{where}: {key}")


def _series(d: dict, key: str, where: str) -> np.ndarray:
    v = d.get(key)
    if not isinstance(v, list) or not v:
        raise InputError(f"{where}: {key}: expected a non-empty list of numbers")
    return np.array([_value({key: x}, key, f"{where}: {key}[{i}]") for i, x in enumerate(v)])


def _unknown_keys(d: dict, allowed: tuple[str, ...], where: str) -> None:
    for key in d:
        if key not in allowed:
            raise InputError(f"{where}: unknown key {key!r}{nearest(str(key), allowed)}; "
                             f"allowed: {', '.join(allowed)}")


def _outlet_from_dict(cap: str, d: object, where: str, pu: float) -> OutletBC:
    """One outlet entry; resistances in pressure-unit s/mL, capacitances in mL/pressure-unit."""
    where = f"{where}: outlets: {cap}"
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a mapping with 'type' and its values")
    kind = str(d.get("type", "")).upper()
    if kind not in _FIELDS:
        raise InputError(f"{where}: type {d.get('type')!r} unknown; use RCR, RESISTANCE or CORONARY")
    _unknown_keys(d, ("type", *_FIELDS[kind], *_OPTIONAL[kind]), f"{where} ({kind})")
    v = {k: _value(d, k, where) for k in _FIELDS[kind]}
    if kind == "RCR":
        bc: OutletBC = RCR(v["Rp"] * pu, v["C"] / pu, v["Rd"] * pu,
                           _value(d, "Pd", where) * pu if "Pd" in d else 0.0)
    elif kind == "RESISTANCE":
        bc = Resistance(v["R"] * pu, _value(d, "Pd", where) * pu if "Pd" in d else 0.0)
    else:
        t = _series(d, "t", where)
        pim = _series(d, "Pim", where)
        if len(t) != len(pim):
            raise InputError(f"{where}: t and Pim have different lengths ({len(t)}, {len(pim)}); make them equal")
        check_waveform(t, pim, where)
        bc = Coronary(v["Ra1"] * pu, v["Ra2"] * pu, v["Ca"] / pu, v["Cc"] / pu, v["Rv1"] * pu,
                      _value(d, "P_v", where) * pu if "P_v" in d else 0.0, tuple(t), tuple(pim * pu))
    return check_outlet(bc, where)


def _load_mapping(path: Path) -> dict:
    suffix = path.suffix.lower()
    if suffix == ".json":
        data = read_json(path, "the boundary-condition file", _EXPECTED)
    elif suffix in (".yaml", ".yml"):
        import yaml  # noqa: PLC0415

        text = read_text(path, "the boundary-condition file", _EXPECTED)
        try:
            data = yaml.load(text, Loader=_yaml_loader())  # noqa: S506 - a SafeLoader subclass
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            if "appears twice" in str(getattr(err, "problem", "")):
                raise InputError(f"{path}: {err.problem}{at}; keep one") from None
            raise InputError(f"{path}: invalid YAML{at}; fix the syntax there") from None
        except RecursionError:
            raise InputError(f"{path}: YAML nested too deeply; give {_EXPECTED}") from None
    else:
        raise InputError(f"{path}: unknown boundary-condition format {suffix!r}; use .json, .yaml or .yml")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with 'inflow' and/or 'outlets' at the top")
    return data


def read_bc_file(path: str | os.PathLike[str]) -> BoundaryConditions:
    """Read rom2fmu's boundary-condition file (JSON or YAML; see docs/boundary-conditions.md)."""
    path = Path(path)
    data = _load_mapping(path)
    _unknown_keys(data, _TOP_KEYS, f"{path}: top level")
    unit = data.get("pressure_unit", "dyn/cm2")
    if unit not in _PRESSURE_UNITS:
        raise InputError(f"{path}: pressure_unit {unit!r} unknown; use 'dyn/cm2' or 'mmHg'")
    pu = _PRESSURE_UNITS[unit]
    bcs = BoundaryConditions()
    if "inflow" in data:
        bcs.set_inflow(_inflow_from_dict(data["inflow"], path))
    outlets = data.get("outlets", {})
    if not isinstance(outlets, dict):
        raise InputError(f"{path}: outlets: expected a mapping cap name -> condition")
    bcs.add_outlets({str(cap): _outlet_from_dict(str(cap), d, str(path), pu) for cap, d in outlets.items()},
                    str(path))
    return bcs


def _inflow_from_dict(d: object, path: Path) -> Inflow:
    where = f"{path}: inflow"
    if isinstance(d, (int, float)) and not isinstance(d, bool):
        d = {"Q": d}
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected a number (constant mL/s) or a mapping with Q (and t) or file")
    _unknown_keys(d, _INFLOW_KEYS, where)
    sign = str(d.get("sign", "auto"))
    if "file" in d:
        if "t" in d or "Q" in d:
            raise InputError(f"{where}: give either 'file' or 'Q' (with 't'), not both")
        file = Path(str(d["file"]))
        flow_unit = d.get("flow_unit", "mL/s")
        if flow_unit not in FLOW_UNITS_ML_S:
            raise InputError(f"{where}: flow_unit {flow_unit!r} unknown; use one of {', '.join(FLOW_UNITS_ML_S)}")
        return read_inflow(file if file.is_absolute() else path.parent / file, sign,
                           flow_unit=str(flow_unit))
    if "flow_unit" in d:
        raise InputError(f"{where}: flow_unit applies to an inflow 'file'; give Q in mL/s")
    if "Q" not in d:
        raise InputError(f"{where}: key 'Q' missing; give Q (a constant in mL/s, or a list with t) or file")
    if isinstance(d["Q"], list):
        t, q = _series(d, "t", where), _series(d, "Q", where)
        if len(t) != len(q):
            raise InputError(f"{where}: t and Q have different lengths ({len(t)}, {len(q)}); make them equal")
        return inflow_from_samples(t, q, where, sign)
    q0 = _value(d, "Q", where)
    return inflow_from_samples(np.array([0.0, 1.0]), np.array([q0, q0]), f"{where} (constant)", sign)
