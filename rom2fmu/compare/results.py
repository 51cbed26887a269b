"""Read a ROM's result as cap waveforms over its last cycle.

Accepted results:
- svZeroDSolver's vessel-based CSV (``name,time,flow_in,flow_out,pressure_in,pressure_out``,
  written by ``rom2fmu simulate`` and ``svzerodsolver``) or the same table in memory (a pandas
  DataFrame, or the table ``rom2fmu.simulate`` returns); needs the network to know which
  vessel end is which cap;
- svZeroDSolver's variable-based CSV (``name,time,y``: ``pressure:<vessel>:<cap>`` ...),
  also with the network;
- an FMU run's output CSV (fmpy: ``time`` and one column per variable, ``P_<cap>`` for every
  cap, ``Q_<cap>`` for the outlets, ``P_in`` / ``Q_in`` at the inlet); the network is optional
  (it names the inlet and gives the RCR values for matching caps);
- the 1D solver's tidy CSV (``time_s,segment,end,flow_ml_s,pressure_barye,...``, one row per
  saved time and segment end; or the folder ``rom2fmu simulate DECK.in -o OUTDIR`` wrote),
  with the deck (or a 0D network with the same segment names) as the network.
Flow is read in the downstream convention the 0D solvers use already.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rom2fmu.compare.caps import NetworkCaps
from rom2fmu.compare.waveforms import BranchProfile, CapWaveforms, finite_or_error, last_cycle
from rom2fmu.errors import InputError

VESSEL_COLUMNS = ("name", "time", "flow_in", "flow_out", "pressure_in", "pressure_out")
VARIABLE_COLUMNS = ("name", "time", "y")
ONED_COLUMNS = ("time_s", "segment", "end", "flow_ml_s", "pressure_barye")


def read_results(path: str | Path, network: NetworkCaps | None, period_s: float | None = None) -> CapWaveforms:
    """Cap waveforms of the last cycle of a result CSV (layouts in the module docstring).

    ``period_s`` is used when the network has no periodic inflow (or there is no network).
    """
    path = Path(path)
    if path.is_dir():
        found = sorted(path.glob("*results.csv"))
        if len(found) != 1:
            raise InputError(f"{path}: folder holds {len(found)} '*results.csv' files; give the result CSV itself")
        path = found[0]
    try:
        table = pd.read_csv(path)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file; give the result CSV of 'rom2fmu simulate' or of an FMU run") from None
    except (OSError, ValueError, pd.errors.ParserError) as err:
        raise InputError(f"{path}: cannot read it as CSV ({err}); give the result CSV of 'rom2fmu simulate' "
                         "or of an FMU run") from None
    table.columns = [str(c).strip() for c in table.columns]
    if set(ONED_COLUMNS) <= set(table.columns):
        return waveforms_from_oned_table(table, network, str(path), period_s)
    if "name" in table.columns:
        return waveforms_from_table(table, network, str(path), period_s)
    if "time" in table.columns:
        return waveforms_from_fmu_output(table, network, str(path), period_s)
    raise InputError(
        f"{path}: header: columns {', '.join(table.columns)}; expected svZeroDSolver's "
        f"({','.join(VESSEL_COLUMNS)}), an FMU output (time,P_<cap>,...) or the 1D solver's ({','.join(ONED_COLUMNS)},...)"
    )


def as_dataframe(table: Any) -> pd.DataFrame:
    """A result table (pandas DataFrame, column mapping, or an object with ``write_csv``) as a DataFrame."""
    if isinstance(table, pd.DataFrame):
        return table
    for method in ("to_pandas", "to_dataframe"):
        if hasattr(table, method):
            return getattr(table, method)()
    if hasattr(table, "write_csv"):
        with tempfile.TemporaryDirectory() as tmp:
            csv = Path(tmp) / "results.csv"
            table.write_csv(csv)
            return pd.read_csv(csv)
    return pd.DataFrame(table)


def waveforms_from_table(
    table: Any, network: NetworkCaps | None, source: str, period_s: float | None = None
) -> CapWaveforms:
    """Cap waveforms from svZeroDSolver's vessel- or variable-based result table."""
    df = as_dataframe(table)
    if network is None:
        raise InputError(f"{source}: svZeroDSolver results need the network to find the caps; add network=NETWORK.json")
    period = _period(network, period_s, source)
    columns = set(df.columns)
    if set(VESSEL_COLUMNS) <= columns:
        get = _vessel_getter(df, source)
    elif set(VARIABLE_COLUMNS) <= columns:
        get = _variable_getter(df, source)
    else:
        raise InputError(
            f"{source}: header: columns {', '.join(map(str, df.columns))}; svZeroDSolver's vessel-based output "
            f"needs {','.join(VESSEL_COLUMNS)} (variable-based: {','.join(VARIABLE_COLUMNS)})"
        )
    return _cap_waveforms(get, network, source, period, branches=set(VESSEL_COLUMNS) <= columns)


def waveforms_from_oned_table(
    table: pd.DataFrame, network: NetworkCaps | None, source: str, period_s: float | None = None
) -> CapWaveforms:
    """Cap waveforms from the 1D solver's tidy CSV (one row per saved time and segment end)."""
    if network is None:
        raise InputError(f"{source}: 1D results need their deck (or the 0D network of the same segments) "
                         "to find the caps; add network=DECK.in")
    groups = {(str(seg), str(end)): rows for (seg, end), rows in table.groupby(["segment", "end"], sort=False)}

    def get(vessel: str, end: str, cap: str):
        if (vessel, end) not in groups:
            raise InputError(f"{source}: segment: no rows for the {end} of {vessel!r} (cap {cap!r}); "
                             "the result does not belong to this network")
        rows = groups[(vessel, end)]
        return (finite_or_error(rows["time_s"].to_numpy(), source, f"{vessel} {end}: time_s"),
                finite_or_error(rows["pressure_barye"].to_numpy(), source, f"{vessel} {end}: pressure_barye"),
                finite_or_error(rows["flow_ml_s"].to_numpy(), source, f"{vessel} {end}: flow_ml_s"))

    return _cap_waveforms(get, network, source, _period(network, period_s, source), branches=True)


def _cap_waveforms(get, network: NetworkCaps, source: str, period: float, *, branches: bool) -> CapWaveforms:
    """The last cycle at every cap and probe (and along every branch) of a result read by ``get``.

    ``get(vessel, end, bc_name) -> (time, pressure, flow)`` reads one vessel end.
    """
    time_s = None
    pressure: dict[str, np.ndarray] = {}
    flow: dict[str, np.ndarray] = {}
    # probes are vessel ends inside branches: readable wherever any vessel end is (not from the
    # variable-based table, which names only the nodes of conditions and junctions)
    for cap in network.caps + (network.probes if branches else ()):
        t, p, q = get(cap.vessel, cap.end, cap.bc_name)
        if time_s is None:
            time_s, idx = t, last_cycle(t, period, source)
        elif t.shape != time_s.shape or not np.allclose(t, time_s):
            raise InputError(f"{source}: {cap.vessel}: time column differs from the other vessels'; give one simulation's output")
        pressure[cap.name], flow[cap.name] = p[idx], q[idx]
    profiles = _branch_profiles(get, network, idx) if branches else {}
    notes = (_period_note(source, period, network),)
    return CapWaveforms(time_s[idx], period, pressure, flow, network.inlet.name, source, profiles, notes)


def _period(network: NetworkCaps | None, period_s: float | None, source: str) -> float:
    period = network.period_s if network is not None and network.period_s else period_s
    if not period:
        raise InputError(f"{source}: the model's inflow is constant, so the cycle is unknown; give period=SECONDS")
    return float(period)


def _period_note(source: str, period: float, network: NetworkCaps | None) -> str:
    origin = f"the inflow of {network.source}" if network is not None and network.period_s else "given"
    return f"{source}: last cycle of period {period:.6g} s ({origin})"


def _vessel_getter(df: pd.DataFrame, source: str):
    groups = {str(name): rows for name, rows in df.groupby("name", sort=False)}

    def get(vessel: str, end: str, cap: str):
        if vessel not in groups:
            raise InputError(
                f"{source}: name: no rows for vessel {vessel!r} (cap {cap!r}); the result does not belong to this network"
            )
        rows, side = groups[vessel], "in" if end == "inlet" else "out"
        t = finite_or_error(rows["time"].to_numpy(), source, f"{vessel}: time")
        p = finite_or_error(rows[f"pressure_{side}"].to_numpy(), source, f"{vessel}: pressure_{side}")
        q = finite_or_error(rows[f"flow_{side}"].to_numpy(), source, f"{vessel}: flow_{side}")
        return t, p, q

    return get


def _variable_getter(df: pd.DataFrame, source: str):
    groups = {str(name): rows for name, rows in df.groupby("name", sort=False)}

    def series(name: str, cap: str) -> tuple[np.ndarray, np.ndarray]:
        if name not in groups:
            raise InputError(f"{source}: name: no rows for {name!r} (cap {cap!r}); the result does not belong to this network")
        rows = groups[name]
        return (finite_or_error(rows["time"].to_numpy(), source, f"{name}: time"),
                finite_or_error(rows["y"].to_numpy(), source, f"{name}: y"))

    def get(vessel: str, end: str, cap: str):
        """``cap`` is the condition's bc_name: it names the node in svZeroDSolver's variables."""
        node = f"{cap}:{vessel}" if end == "inlet" else f"{vessel}:{cap}"
        t, p = series(f"pressure:{node}", cap)
        _, q = series(f"flow:{node}", cap)
        return t, p, q

    return get


def _branch_profiles(get, network: NetworkCaps, idx: np.ndarray) -> dict[str, BranchProfile]:
    """Pressure at every segment end along each ``branch<B>`` of the network."""
    out = {}
    for branch, segments in network.branches.items():
        path = [0.0]
        _, p0, _ = get(segments[0][0], "inlet", branch)
        rows = [p0[idx]]
        for vessel, length in segments:
            _, p, _ = get(vessel, "outlet", branch)
            path.append(path[-1] + length)
            rows.append(p[idx])
        out[branch] = BranchProfile(np.array(path), np.stack(rows))
    return out


def waveforms_from_fmu_output(
    table: pd.DataFrame, network: NetworkCaps | None, source: str, period_s: float | None = None
) -> CapWaveforms:
    """Cap waveforms from an FMU run's output (``time``, ``P_<cap>``, ``Q_<cap>``, ``P_in``, ``Q_in``).

    With the network, each of its caps is looked up as ``P_<bc_name>`` or ``P_<cap name>``
    (``P_in`` / ``Q_in`` for the inlet); without it, every ``P_<name>`` column is a cap and the
    inlet is the one equal to ``P_in``.
    """
    period = _period(network, period_s, source)
    t = finite_or_error(table["time"].to_numpy(), source, "time")
    idx = last_cycle(t, period, source)
    columns = set(table.columns)
    if network is not None:
        caps = [(c.name, (c.bc_name, c.name)) for c in network.caps]
        inlet = network.inlet.name
    elif "P_in" in columns:
        names = [c[2:] for c in table.columns if c.startswith("P_") and c != "P_in"]
        same = [c for c in names if np.array_equal(table[f"P_{c}"].to_numpy(), table["P_in"].to_numpy())]
        inlet = same[0] if len(same) == 1 else "in"
        caps = [(inlet, (inlet,))] + [(c, (c,)) for c in names if c != inlet]
    else:
        raise InputError(f"{source}: header: no P_in column to tell the inlet; add network=NETWORK.json")
    if len(caps) < 2:
        raise InputError(f"{source}: header: needs P_<cap> columns for the inlet and at least one outlet")

    def column(prefix: str, cap: str, aliases: tuple[str, ...]) -> str | None:
        for name in aliases + (("in",) if cap == inlet else ()):
            if f"{prefix}_{name}" in columns:
                return f"{prefix}_{name}"
        return None

    pressure, flow = {}, {}
    for cap, aliases in caps:
        p_col, q_col = column("P", cap, aliases), column("Q", cap, aliases)
        if p_col is None:
            raise InputError(f"{source}: header: no P_{aliases[0]} column for cap {cap!r}; record every cap pressure")
        pressure[cap] = finite_or_error(table[p_col].to_numpy(), source, p_col)[idx]
        if q_col is None and cap != inlet:
            raise InputError(f"{source}: header: no Q_{aliases[0]} column for outlet {cap!r}; record every outlet flow")
        if q_col is not None:
            flow[cap] = finite_or_error(table[q_col].to_numpy(), source, q_col)[idx]
    return CapWaveforms(t[idx], period, pressure, flow, inlet, source, notes=(_period_note(source, period, network),))
