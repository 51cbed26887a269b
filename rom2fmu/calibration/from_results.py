"""Calibration observations from a simulation result: ``y``/``dy`` for a network's degrees of freedom.

Every degree of freedom of the calibration model is a vessel end: ``flow:J0:branch1_seg0``
is the inlet flow of ``branch1_seg0``, ``pressure:branch0_seg0:J0`` the outlet pressure of
``branch0_seg0``. A result gives these as time series in one of three layouts:

- svZeroDSolver's vessel-based table (``name,time,flow_in,flow_out,pressure_in,pressure_out``,
  optionally ``d_flow_in``... with ``output_derivative``): what ``rom2fmu simulate`` and
  ``svzerodsolver`` write, or the table ``rom2fmu.simulate`` returns;
- the variable-based table (``name,time,y``, optionally ``ydot``), names as above;
- the 1D solver's tidy CSV (``time_s,segment,end,flow_ml_s,pressure_barye,...``).

**Mapping.** Without a results network the result must use the network's own vessel
names (variable names for the variable-based table, which is then read as is). With one
(the 0D network, or the 1D deck, the result was computed on), vessels are matched along
branches: a vessel named ``<branch>_seg<k>`` lies on ``<branch>`` between the fractions of
the branch's length (``vessel_length``; a deck's ``length_cm``) its segments 0..k-1 and
0..k cover, and the value at one of our vessel ends is interpolated linearly in that
fraction between the result's segment ends on the same branch. So a network can be tuned to
a result on a finer or coarser segmentation of the same branches, including its 1D model.

Observations are the samples of the result's last cardiac cycle (the network's inflow
period; all samples when the result covers no more than one cycle, as svZeroDSolver's
default output does); ``dy`` is the result's derivative column when it has one, otherwise
the time derivative by second-order finite differences (``numpy.gradient``) over the
whole result.
"""
from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..compare.results import as_dataframe
from ..compare.waveforms import finite_or_error, last_cycle
from ..errors import InputError
from ..network.model import Network
from .inputs import GLOBAL, model_blocks, read_network

_SEGMENT = re.compile(r"^(?P<branch>.+)_seg(?P<index>\d+)$")
_VESSEL_COLUMNS = {"inlet": ("flow_in", "pressure_in"), "outlet": ("flow_out", "pressure_out")}
_ONED_COLUMNS = ("time_s", "segment", "end", "flow_ml_s", "pressure_barye")


@dataclass
class EndSeries:
    """Flow [mL/s] and pressure [dyn/cm^2] at one vessel end over ``time`` [s], with their
    time derivatives when the result has them."""

    time: np.ndarray
    flow: np.ndarray
    pressure: np.ndarray
    dflow: np.ndarray | None = None
    dpressure: np.ndarray | None = None

    def rate(self, quantity: str) -> np.ndarray:
        given = self.dflow if quantity == "flow" else self.dpressure
        if given is not None:
            return given
        return np.gradient(getattr(self, quantity), self.time, edge_order=2)

    def blend(self, other: "EndSeries", w: float) -> "EndSeries":
        """(1 - w) self + w other, sample by sample (both on the same times)."""
        def mix(a, b):
            return None if a is None or b is None else (1.0 - w) * a + w * b
        return EndSeries(self.time, mix(self.flow, other.flow), mix(self.pressure, other.pressure),
                         mix(self.dflow, other.dflow), mix(self.dpressure, other.dpressure))


def read_table(results: Any) -> pd.DataFrame:
    """A result CSV (path) or in-memory table as a DataFrame."""
    if not isinstance(results, (str, os.PathLike)):
        return as_dataframe(results).rename(columns=lambda c: str(c).strip())
    try:
        df = pd.read_csv(results)
    except (OSError, ValueError, pd.errors.ParserError) as err:
        reason = "no such file" if isinstance(err, FileNotFoundError) else f"cannot read it as CSV ({err})"
        raise InputError(f"{results}: {reason}; give the result CSV of a simulation") from None
    df.columns = [str(c).strip() for c in df.columns]
    return df


def result_ends(df: pd.DataFrame, source: str) -> tuple[dict[tuple[str, str], EndSeries], dict[str, tuple]]:
    """The vessel ends ``(vessel, "inlet"|"outlet")`` and, for a variable-based table, the
    variables ``name -> (time, y, ydot or None)`` of a result table."""
    columns = set(df.columns)
    ends: dict[tuple[str, str], EndSeries] = {}
    variables: dict[str, tuple] = {}
    if set(_ONED_COLUMNS) <= columns:
        for (seg, end), rows in df.groupby(["segment", "end"], sort=False):
            item = f"segment {seg} {end}"
            ends[(str(seg), str(end))] = EndSeries(finite_or_error(rows["time_s"], source, item),
                                                   finite_or_error(rows["flow_ml_s"], source, item),
                                                   finite_or_error(rows["pressure_barye"], source, item))
    elif {"name", "time", "flow_in", "pressure_in", "flow_out", "pressure_out"} <= columns:
        for name, rows in df.groupby("name", sort=False):
            t = finite_or_error(rows["time"], source, f"{name}: time")
            for end, (q, p) in _VESSEL_COLUMNS.items():
                rates = [rows[f"d_{c}"].to_numpy(float) if f"d_{c}" in columns else None for c in (q, p)]
                ends[(str(name), end)] = EndSeries(t, finite_or_error(rows[q], source, f"{name}: {q}"),
                                                   finite_or_error(rows[p], source, f"{name}: {p}"), *rates)
    elif {"name", "time", "y"} <= columns:
        for name, rows in df.groupby("name", sort=False):
            rate = rows["ydot"].to_numpy(float) if "ydot" in columns else None
            variables[str(name)] = (finite_or_error(rows["time"], source, f"{name}: time"),
                                    finite_or_error(rows["y"], source, str(name)), rate)
    else:
        raise InputError(f"{source}: header: columns {', '.join(df.columns)}; expected svZeroDSolver's vessel-based "
                         "(name,time,flow_in,flow_out,pressure_in,pressure_out), variable-based (name,time,y) or the 1D "
                         f"solver's ({','.join(_ONED_COLUMNS)},...) result")
    return ends, variables


def branch_fractions(lengths: dict[str, float], source: str) -> dict[str, tuple[str, float, float]]:
    """Each ``<branch>_seg<k>`` vessel: (branch, start, end) as fractions of its branch's length."""
    by_branch: dict[str, list[tuple[int, str]]] = {}
    for name in lengths:
        m = _SEGMENT.match(name)
        if m is None:
            raise InputError(f"{source}: vessel '{name}': mapping along branches needs names '<branch>_seg<k>'")
        by_branch.setdefault(m["branch"], []).append((int(m["index"]), name))
    out = {}
    for branch, segs in by_branch.items():
        segs.sort()
        total = sum(lengths[n] for _, n in segs)
        x = 0.0
        for _, name in segs:
            out[name] = (branch, x / total, (x + lengths[name]) / total)
            x += lengths[name]
    return out


def _along_branches(ends: dict[tuple[str, str], EndSeries], theirs: dict[str, tuple[str, float, float]],
                    ours: dict[str, tuple[str, float, float]], source: str) -> dict[tuple[str, str], EndSeries]:
    """Our vessel ends interpolated between the result's segment ends on the same branch."""
    stations: dict[str, list[tuple[float, EndSeries]]] = {}
    for name, (branch, start, stop) in sorted(theirs.items(), key=lambda kv: kv[1][1]):
        for key in ((name, "inlet"), (name, "outlet")):
            if key not in ends:
                raise InputError(f"{source}: no rows for the {key[1]} of '{name}' of the results network")
        if start == 0.0:
            stations.setdefault(branch, []).append((0.0, ends[(name, "inlet")]))
        stations.setdefault(branch, []).append((stop, ends[(name, "outlet")]))
    out = {}
    for name, (branch, start, stop) in ours.items():
        if branch not in stations:
            raise InputError(f"{source}: branch '{branch}' (vessel '{name}') is not in the results network")
        xs = np.array([x for x, _ in stations[branch]])
        for end, f in (("inlet", start), ("outlet", stop)):
            k = int(np.clip(np.searchsorted(xs, f), 1, xs.size - 1))
            w = (f - xs[k - 1]) / (xs[k] - xs[k - 1])
            out[(name, end)] = stations[branch][k - 1][1].blend(stations[branch][k][1], w)
    return out


def lengths_of_network(config: dict[str, Any], source: str) -> dict[str, float]:
    """``vessel_name -> vessel_length`` [cm] of an svZeroDSolver network."""
    out = {}
    for v in config.get("vessels", []):
        if not isinstance(v.get("vessel_length"), (int, float)) or v["vessel_length"] <= 0:
            raise InputError(f"{source}: vessel '{v.get('vessel_name')}': mapping along branches needs a positive "
                             "'vessel_length'")
        out[v["vessel_name"]] = float(v["vessel_length"])
    return out


def lengths_of_deck(path: str | os.PathLike[str]) -> dict[str, float]:
    """``segment name -> length_cm`` of a 1D deck."""
    from ..oned.deck import read_deck  # noqa: PLC0415 - only this option needs the 1D model

    return {s.name: s.length_cm for s in read_deck(Path(path)).segments}


def cardiac_period(network: Network) -> float | None:
    """The network's cycle [s]: ``cardiac_period``, else the longest boundary-condition series."""
    if network.simulation_parameters.cardiac_period:
        return float(network.simulation_parameters.cardiac_period)
    times = [bc.values["t"] for bc in network.boundary_conditions if len(bc.values.get("t", [])) > 1]
    spans = [float(t[-1] - t[0]) for t in times]
    return max(spans) if spans else None


def _window(t: np.ndarray, period: float | None, source: str) -> np.ndarray | slice:
    """The samples of the last cycle, or all when the result covers at most one."""
    if period is None or float(t.max() - t.min()) <= period * (1.0 + 1e-6):
        return slice(None)
    return last_cycle(t, period, source)


def observations(config: dict[str, Any], results: Any, *, results_lengths: dict[str, float] | None = None,
                 source: str = "<results>") -> tuple[dict[str, list[float]], dict[str, list[float]]]:
    """``y`` and ``dy`` for every degree of freedom of ``config``'s vessels and junctions from
    ``results`` (a CSV path or table; layouts, mapping and window in the module docstring)."""
    network = read_network(config, "<network>")
    period = cardiac_period(network)
    ends, variables = result_ends(read_table(results), source)
    if results_lengths is not None:
        mine = branch_fractions(lengths_of_network(config, "<network>"), "<network>")
        ends = _along_branches(ends, branch_fractions(results_lengths, source), mine, source)
    y: dict[str, list[float]] = {}
    dy: dict[str, list[float]] = {}
    times = None
    for block in model_blocks(network, config, GLOBAL, True, "<network>"):
        if block.section != "vessels":
            continue
        for k, var in enumerate(block.ports):
            end = "inlet" if k < 2 else "outlet"
            quantity = var.split(":", 1)[0]
            if variables and results_lengths is None:
                if var not in variables:
                    raise InputError(f"{source}: name: no rows for '{var}'; the result is not of this network "
                                     "(give the network it belongs to)")
                t, value, rate = variables[var]
                rate = np.gradient(value, t, edge_order=2) if rate is None else rate
            else:
                if (block.name, end) not in ends:
                    raise InputError(f"{source}: no rows for the {end} of '{block.name}'; the result is not of this network "
                                     "(give the network or deck it belongs to)")
                series = ends[(block.name, end)]
                t, value, rate = series.time, getattr(series, quantity), series.rate(quantity)
            keep = _window(t, period, source)
            t, value, rate = t[keep], value[keep], np.asarray(rate, dtype=float)[keep]
            if times is None:
                times = t
            elif t.shape != times.shape or not np.allclose(t, times, rtol=0, atol=1e-9):
                raise InputError(f"{source}: '{var}' has other times than the first degree of freedom; "
                                 "every vessel end must be sampled at the same times")
            y[var], dy[var] = value.tolist(), rate.tolist()
    return y, dy


def with_observations(config: dict[str, Any], results: Any, *, results_network: dict[str, Any] | None = None,
                      deck: str | os.PathLike[str] | None = None, source: str = "<results>") -> dict[str, Any]:
    """``config`` with ``y``/``dy`` from ``results`` (and default ``calibration_parameters``
    when it has none), ready for ``calibrate``. ``results_network`` / ``deck``: what the
    result was computed on, when that is not ``config`` itself."""
    if results_network is not None and deck is not None:
        raise InputError(f"{source}: give the results network or the deck it belongs to, not both")
    lengths = None
    if results_network is not None:
        lengths = lengths_of_network(results_network, "<results network>")
    elif deck is not None:
        lengths = lengths_of_deck(deck)
    y, dy = observations(config, results, results_lengths=lengths, source=source)
    out = dict(config, y=y, dy=dy)
    out.setdefault("calibration_parameters", {})
    return out
