"""The calibrated network: the input with the fitted values written back, as the reference does.

Every vessel's ``zero_d_element_values`` and every multi-outlet junction's
``junction_values`` are replaced by the calibration model's parameters (such a junction
becomes a ``BloodVesselJunction``); ``y``, ``dy`` and ``calibration_parameters`` are
removed. In the global schema C and L are clamped at 0 (C written as 0 with
``set_capacitance_to_zero``, the stenosis coefficient as 0 when it was not fitted); in the
per-block schema the values are written as fitted.
"""
from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from ..atomic import write_text_atomic
from .inputs import GLOBAL, SPLIT, Problem
from .residual import BlockGroup

CALIBRATION_KEYS = ("y", "dy", "calibration_parameters")


#: R, C and L the fit leaves below zero by less than this are rounding of an exact zero (a
#: junction outlet without resistance), written as 0 so the network stays valid
ROUNDING_BELOW_ZERO = 1e-12


def _block_values(group: BlockGroup, row: np.ndarray) -> dict[str, Any]:
    """One block's parameters from its row of slot values (lists for list parameters)."""
    out: dict[str, Any] = {}
    for slot, value in zip(group.slots, row):
        if slot.name in ("R_poiseuille", "C", "L") and -ROUNDING_BELOW_ZERO < value < 0.0:
            value = 0.0
        if slot.column is None:
            out[slot.name] = float(value)
        else:
            out.setdefault(slot.name, []).append(float(value))
    return out


def _clamp(values: dict[str, Any], problem: Problem) -> dict[str, Any]:
    """The global schema's output rules: C, L >= 0; C = 0 on request."""
    for name in ("C", "L"):
        if name not in values:
            continue
        v = values[name]
        if name == "C" and problem.zero_capacitance:
            values[name] = 0.0
        else:
            values[name] = [max(x, 0.0) for x in v] if isinstance(v, list) else max(v, 0.0)
    return values


def calibrated_config(config: dict[str, Any], problem: Problem, groups: list[BlockGroup],
                      values: list[np.ndarray]) -> dict[str, Any]:
    """A copy of ``config`` with the fitted values (``values``: per group, (blocks, slots))."""
    fitted: dict[str, dict[str, Any]] = {}
    for group, rows in zip(groups, values):
        for name, row in zip(group.names, rows):
            if group.slots:
                block = _block_values(group, row)
                fitted[name] = _clamp(block, problem) if problem.schema == GLOBAL else block
    out = {k: v for k, v in config.items() if k not in CALIBRATION_KEYS}
    vessels = []
    for raw in config.get("vessels", []):
        raw = dict(raw)
        raw["zero_d_element_values"] = fitted[raw["vessel_name"]]
        vessels.append(raw)
    junctions = []
    for raw in config.get("junctions", []):
        raw = dict(raw)
        if raw["junction_name"] in fitted:
            raw["junction_type"] = SPLIT
            raw["junction_values"] = fitted[raw["junction_name"]]
        junctions.append(raw)
    if "vessels" in config:
        out["vessels"] = vessels
    if "junctions" in config:
        out["junctions"] = junctions
    return out


def write_config(config: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """Write a calibrated network as JSON, atomically."""
    write_text_atomic(path, json.dumps(config, indent=4) + "\n")
