"""Parameter paths: how a sample table's column names a network parameter.

A path is ``BLOCK.KEY``: a block of the network (a vessel ``branch3_seg0``, a boundary condition
``RCR_0``, a junction, a chamber or a valve) and one of the values its type takes
(``rom2fmu.network.schema``), e.g. ``RCR_0.Rd`` or ``branch3_seg0.stenosis_coefficient``.
A list value (a ``BloodVesselJunction``'s per-outlet ``R_poiseuille``) takes an index:
``J0.R_poiseuille[1]``. ``INFLOW.scale`` multiplies the waveform a FLOW (or PRESSURE)
condition prescribes (nominal 1).

The block part may be a shell pattern (``RCR_*.Rd``, ``*.C``): it stands for every block it
matches that has the key, and is refused when those blocks are of different types (``*.C``
matching vessels' and RCRs' capacitances: say which you mean).
"""
from __future__ import annotations

import fnmatch
import math
import re
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from ..network import schema
from ..network.model import Network

#: the pseudo-key that scales a prescribed waveform, and the value it scales per condition type
SCALE_KEY = "scale"
SCALED_VALUE = {"FLOW": "Q", "PRESSURE": "P"}
_PATH = re.compile(r"^(?P<block>[^.]+)\.(?P<key>[A-Za-z_][A-Za-z0-9_]*)(?:\[(?P<index>\d+)\])?$")


@dataclass(frozen=True)
class ParameterRef:
    """One scalar parameter of a network: ``block``'s value ``key`` (entry ``index`` of a list)."""

    block: str
    key: str
    index: int | None = None

    @property
    def path(self) -> str:
        return f"{self.block}.{self.key}" + ("" if self.index is None else f"[{self.index}]")


@dataclass(frozen=True)
class _Block:
    type: str
    values: dict[str, Any]


def _blocks(network: Network) -> dict[str, _Block]:
    """Every block whose values a path can name, by name, in the network's order."""
    out: dict[str, _Block] = {}
    for group in (network.vessels, network.boundary_conditions, network.junctions, network.chambers, network.valves):
        for b in group:
            out[b.name] = _Block(b.type, b.values)
    return out


def _keys(block_type: str) -> dict[str, str]:
    """key -> kind (scalar, series, list) of a block type's numeric values."""
    keys = {p.name: p.kind for p in schema.BLOCK_PARAMETERS.get(block_type, ()) if p.kind in ("scalar", "series", "list")}
    if block_type in SCALED_VALUE:
        keys[SCALE_KEY] = "scale"
    return keys


def resolve(network: Network, column: str, source: str = "samples") -> list[ParameterRef]:
    """The parameters a column (a path or a pattern) names; ``InputError`` naming the column
    and the fix when it names none, a parameter that is not a number, or blocks of several types."""
    match = _PATH.match(column.strip())
    if match is None:
        raise InputError(f"{source}: column '{column}' is not a parameter path; write BLOCK.KEY (RCR_0.Rd, "
                         "branch3_seg0.stenosis_coefficient, INFLOW.scale) or a pattern (RCR_*.Rd)")
    block_part, key = match["block"], match["key"]
    index = None if match["index"] is None else int(match["index"])
    blocks = _blocks(network)
    is_pattern = any(ch in block_part for ch in "*?[")
    names = [n for n in blocks if fnmatch.fnmatchcase(n, block_part)] if is_pattern else \
        ([block_part] if block_part in blocks else [])
    if not names:
        close = _close_names(block_part, list(blocks))
        raise InputError(f"{source}: column '{column}': {'the pattern ' if is_pattern else ''}'{block_part}' matches no "
                         f"block of the network{close}; the blocks are its vessels, boundary conditions, junctions, "
                         "chambers and valves")
    with_key = [n for n in names if key in _keys(blocks[n].type)]
    if not with_key:
        kinds = sorted({blocks[n].type for n in names})
        known = sorted({k for n in names for k in _keys(blocks[n].type)})
        raise InputError(f"{source}: column '{column}': {', '.join(kinds)} blocks have no value '{key}'; "
                         f"use one of {', '.join(known) or '(none)'}")
    types = sorted({blocks[n].type for n in with_key})
    if len(types) > 1:
        raise InputError(f"{source}: column '{column}' is ambiguous: '{key}' of {' and '.join(types)} blocks; "
                         f"narrow the pattern to one kind (for example {_example(with_key, blocks, key)})")
    kind = _keys(types[0])[key]
    refs = []
    for name in with_key:
        if kind == "list" and index is None:
            raise InputError(f"{source}: column '{column}': '{key}' of {name} is a list (one value per outlet); "
                             f"name one entry, e.g. {name}.{key}[0]")
        if kind != "list" and index is not None:
            raise InputError(f"{source}: column '{column}': '{key}' of {name} is a single value; drop the [{index}]")
        ref = ParameterRef(name, key, index)
        nominal_value(network, ref, source, column)  # refuses what it cannot vary (a time series, an index too large)
        refs.append(ref)
    return refs


def _close_names(name: str, names: list[str]) -> str:
    import difflib  # noqa: PLC0415 - only on this error path

    close = difflib.get_close_matches(name, names, n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def _example(names: list[str], blocks: dict[str, _Block], key: str) -> str:
    first = {}
    for n in names:
        first.setdefault(blocks[n].type, n)
    return " or ".join(f"{n}.{key}" for n in first.values())


def nominal_value(network: Network, ref: ParameterRef, source: str = "samples", column: str | None = None) -> float:
    """The network's own value of ``ref`` (1 for ``scale``); ``InputError`` for a time series
    (vary its waveform with ``.scale``) or a list entry that does not exist."""
    block = _blocks(network)[ref.block]
    if ref.key == SCALE_KEY:
        return 1.0
    default = next(p.default for p in schema.BLOCK_PARAMETERS[block.type] if p.name == ref.key)
    value = block.values.get(ref.key, default)
    where = f"{source}: column '{column or ref.path}'"
    if ref.index is not None:
        if not isinstance(value, list) or ref.index >= len(value):
            size = len(value) if isinstance(value, list) else 1
            raise InputError(f"{where}: {ref.block}.{ref.key} has {size} entries; index from 0 to {size - 1}")
        return float(value[ref.index])
    if isinstance(value, list):
        if len(value) != 1:
            raise InputError(f"{where}: {ref.path} is a time series ({len(value)} values); an ensemble varies "
                             "numbers only: make it a constant in the network, or scale a FLOW/PRESSURE waveform with .scale")
        return float(value[0])
    if value is schema.REQUIRED or value is None:
        raise InputError(f"{where}: {ref.path} has no value in the network")
    return float(value)


def row_problem(ref: ParameterRef, value: float) -> str | None:
    """Why ``value`` cannot be given to ``ref`` (NaN, infinite, a negative resistance, capacitance,
    inductance or scale), or None."""
    if not math.isfinite(value):
        return f"{ref.path} is {value}"
    if value < 0 and (ref.key in schema.NONNEGATIVE or ref.key == SCALE_KEY):
        what = "scale" if ref.key == SCALE_KEY else "resistance, capacitance or inductance"
        return f"{ref.path} = {value:.6g} is negative (a {what} must not be)"
    return None


def apply(block_type: str, values: dict[str, Any], changes: dict[tuple[str, int | None], float]) -> dict[str, Any]:
    """A copy of one block's ``values`` with ``changes`` ((key, index) -> value) made."""
    out = dict(values)
    for (key, index), value in changes.items():
        if key == SCALE_KEY:
            name = SCALED_VALUE[block_type]
            wave = out[name]
            out[name] = [w * value for w in wave] if isinstance(wave, list) else wave * value
        elif index is not None:
            entries = list(out[key])
            entries[index] = value
            out[key] = entries
        else:
            out[key] = value
    return out
