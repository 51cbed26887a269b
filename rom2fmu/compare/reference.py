"""Read reference cap waveforms (3D CFD integrated over the caps) from a CAPS.json file.

Layout (that of ``../shared/data/vmr_0075_1001/3d_cap_results.json``)::

    {"time_s": [...n...],                       # sample times over one cycle [s]
     "pressure": {"<cap>": [...n...], ...},     # dyn/cm^2
     "flow": {"<cap>": [...n...], ...},         # mL/s
     "caps": ["<cap>", ...],                    # optional: the caps, in order
     "cardiac_period_s": T,                     # optional
     "inlet": "<cap>",                          # optional: which cap is the inlet
     "flow_sign": "outward" | "downstream",     # optional, see below
     "rcr_by_cap": {"<cap>": {"Rp":, "C":, "Rd":}},   # optional: pairs caps with RCR outlets
     "description": "..."}

Flow sign: ``outward`` is the 3D convention (positive out of the model through every cap,
so the inflow is negative); ``downstream`` is the 0D one (positive into the model at the
inlet, out at the outlets). Without ``flow_sign`` the convention is read from the description
("negative = into the model" / "positive = into the model") and, failing that, from the
data: in the outward convention the cap flows balance over the cycle. The reader converts
to the downstream convention and records what it did in ``CapWaveforms.notes``.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rom2fmu.compare.waveforms import CapWaveforms, finite_or_error
from rom2fmu.errors import InputError
from rom2fmu.network.jsonfile import read_json

_NEGATIVE_INTO = re.compile(r"negative\s*(?:=|is|means)?\s*(?:flow\s*)?into", re.IGNORECASE)
_POSITIVE_INTO = re.compile(r"positive\s*(?:=|is|means)?\s*(?:flow\s*)?into", re.IGNORECASE)
# Outward convention: the mean cap flows cancel over a cycle (rigid walls exactly, compliant
# walls to within the volume change over a periodic cycle, i.e. nearly). Downstream: they add up.
_BALANCE_TOL = 0.05


@dataclass(frozen=True)
class Reference:
    """Reference cap waveforms and what the file says about its caps.

    Attributes:
        waveforms: the caps' pressure and flow, flow converted to the downstream convention.
        rcr_by_cap: cap name -> RCR values of the outlet condition used at that cap (may be empty).
        period_s: ``cardiac_period_s`` of the file, or None.
        labels: cap name -> human-readable label (``cap_labels``), may be empty.
    """

    waveforms: CapWaveforms
    rcr_by_cap: dict[str, dict[str, float]]
    period_s: float | None
    labels: dict[str, str]


def read_reference(path: str | Path) -> Reference:
    """Read a CAPS.json reference file (layout in the module docstring)."""
    path = Path(path)
    return reference_from_dict(read_json(path, "the reference", "a CAPS.json file"), str(path))


def reference_from_dict(data: Mapping[str, Any], source: str) -> Reference:
    """Validate and convert a CAPS.json object (see ``read_reference``)."""
    if not isinstance(data, Mapping):
        raise InputError(f"{source}: top level: must be an object with time_s, pressure and flow")
    for key in ("time_s", "pressure", "flow"):
        if key not in data:
            raise InputError(f"{source}: {key}: missing; a reference needs time_s, pressure and flow per cap")
    time = finite_or_error(_as_list(data["time_s"], source, "time_s"), source, "time_s")
    if time.size < 3 or np.any(np.diff(time) <= 0):
        raise InputError(f"{source}: time_s: needs at least 3 strictly increasing sample times")
    for key in ("pressure", "flow"):
        if not isinstance(data[key], Mapping) or not data[key]:
            raise InputError(f"{source}: {key}: must be an object cap name -> list of {time.size} values")
    caps = list(data.get("caps") or data["pressure"].keys())
    pressure: dict[str, np.ndarray] = {}
    flow: dict[str, np.ndarray] = {}
    for cap in caps:
        for key, out in (("pressure", pressure), ("flow", flow)):
            if cap not in data[key]:
                raise InputError(f"{source}: {key}: cap {cap!r} is listed in 'caps' but has no {key}; add it or remove the cap")
            values = finite_or_error(_as_list(data[key][cap], source, f"{key}.{cap}"), source, f"{key}.{cap}")
            if values.shape != time.shape:
                raise InputError(f"{source}: {key}.{cap}: {values.size} values for {time.size} times; give one per time_s")
            out[cap] = values
    extra = sorted(set(data["pressure"]) - set(caps))
    if extra:
        raise InputError(f"{source}: pressure: caps {', '.join(extra)} are not listed in 'caps'; list them or remove them")
    if len(caps) < 2:
        raise InputError(f"{source}: caps: need an inlet and at least one outlet")

    convention, how = _flow_sign(data, flow, source)
    inlet = _inlet(data, flow, convention, source)
    if convention == "outward":
        flow[inlet] = -flow[inlet]
        note = f"reference flow sign: outward (positive out of the model at every cap; {how}); inlet {inlet!r} negated"
    else:
        note = f"reference flow sign: downstream (positive into the model at the inlet; {how})"
    period = data.get("cardiac_period_s")
    if period is not None and not (isinstance(period, (int, float)) and np.isfinite(period) and period > 0):
        raise InputError(f"{source}: cardiac_period_s: {period!r}; must be a positive number of seconds")
    rcr = data.get("rcr_by_cap") or {}
    if not isinstance(rcr, Mapping):
        raise InputError(f"{source}: rcr_by_cap: must be an object cap -> {{Rp, C, Rd}}")
    for cap in rcr:
        if cap not in pressure:
            raise InputError(f"{source}: rcr_by_cap: {cap!r} is not a cap of this file (caps: {', '.join(caps)}); fix the name")
    waveforms = CapWaveforms(
        time_s=time,
        period_s=float(period) if period is not None else float(time[-1] - time[0]) * time.size / (time.size - 1),
        pressure={inlet: pressure[inlet], **{c: v for c, v in pressure.items() if c != inlet}},
        flow={inlet: flow[inlet], **{c: v for c, v in flow.items() if c != inlet}},
        inlet=inlet,
        source=source,
        notes=(note,),
    )
    return Reference(waveforms, {k: dict(v) for k, v in rcr.items()}, None if period is None else float(period),
                     dict(data.get("cap_labels") or {}))


def _as_list(value: Any, source: str, item: str) -> list:
    if not isinstance(value, list):
        raise InputError(f"{source}: {item}: must be a list of numbers")
    try:
        return [float(v) for v in value]
    except (TypeError, ValueError):
        raise InputError(f"{source}: {item}: must be a list of numbers") from None


def _flow_sign(data: Mapping[str, Any], flow: dict[str, np.ndarray], source: str) -> tuple[str, str]:
    """The file's flow sign convention and where it was found; checked against the data."""
    means = np.array([v.mean() for v in flow.values()])
    imbalance = abs(means.sum()) / max(np.abs(means).sum(), 1e-300)
    balanced = bool(imbalance < _BALANCE_TOL)
    stated = data.get("flow_sign")
    if stated is not None:
        if stated not in ("outward", "downstream"):
            raise InputError(f"{source}: flow_sign: {stated!r}; use 'outward' (3D normals) or 'downstream' (0D)")
        how = "stated in 'flow_sign'"
    else:
        text = str(data.get("description", ""))
        if _NEGATIVE_INTO.search(text):
            stated, how = "outward", "stated in the description"
        elif _POSITIVE_INTO.search(text):
            stated, how = "downstream", "stated in the description"
        elif balanced and (means < 0).any():
            return "outward", f"detected: cap flows balance over the cycle to {100 * imbalance:.2g} %"
        elif (means >= 0).all():
            return "downstream", "detected: every cap's mean flow is positive"
        else:
            raise InputError(f"{source}: flow: sign convention unclear from the data; "
                             "add \"flow_sign\": \"outward\" or \"downstream\"")
    if stated == "outward" and not balanced:
        raise InputError(
            f"{source}: flow: {how} the sign is outward, but the cap flows do not balance over the cycle "
            f"({100 * imbalance:.2g} % of the total); fix the flow data or 'flow_sign'"
        )
    return stated, how + (f", confirmed by the mass balance ({100 * imbalance:.2g} %)" if stated == "outward" else "")


def _inlet(data: Mapping[str, Any], flow: dict[str, np.ndarray], convention: str, source: str) -> str:
    """The inlet cap: stated in 'inlet', else the cap flow goes into (by the convention)."""
    if "inlet" in data:
        if data["inlet"] not in flow:
            raise InputError(f"{source}: inlet: {data['inlet']!r} is not a cap of this file; fix the name")
        return str(data["inlet"])
    names = list(flow)
    means = np.array([flow[c].mean() for c in names])
    if convention == "outward":
        return names[int(np.argmin(means))]
    # downstream: the inlet carries the sum of the outlets, so it has the largest mean
    return names[int(np.argmax(means))]
