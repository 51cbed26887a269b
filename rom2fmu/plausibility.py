"""Plausibility of a simulated result: is this a human circulation, and if not, why not?

Checks on plain arrays (a result table's columns, CGS), so that every front end (``build
--fidelity``, ``simulate``, an FMU's steady start) can run them: the mean inlet velocity, the
mean and peak inlet pressure, negative cap pressures, and the flow split among the outlets. The
bounds are wide (a result outside them is wrong, not unusual: pulmonary and venous models have
mean pressures of 10-20 mmHg, small arteries mean velocities of 60 cm/s), and every finding
names its number, the bounds and the likely cause, so that the user can fix units, inflow or
boundary conditions. Means are taken over the last period when one is given.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from rom2fmu.physics import MMHG

#: Time-mean inlet velocity [cm/s]: venous return to cerebral arteries, generously.
MEAN_INLET_VELOCITY_CM_S = (1.0, 100.0)
#: Mean inlet pressure [mmHg]: pulmonary/venous models (5-20) to hypertensive arteries.
MEAN_INLET_PRESSURE_MMHG = (5.0, 160.0)
#: Peak inlet pressure [mmHg]: no human artery sees more than about 300 mmHg.
PEAK_INLET_PRESSURE_MMHG = 300.0
#: An outlet's share of the flow against its share by Murray's law (flow ~ radius^3): a
#: factor of 5 either way.
FLOW_SHARE_TO_MURRAY = (0.2, 5.0)

_TOO_MUCH_FLOW = ("the inflow is too large for this inlet: a flow file in mm^3/s (SimVascular's convention "
                  "for a model in mm) read as mL/s, a cardiac output meant for an aorta (cardiac_output_l_min=), or "
                  "the surface's unit (units=)")
_TOO_LITTLE_FLOW = ("the inflow is too small for this inlet: a flow file in mL/s read as mm^3/s (flow_unit=), "
                    "or the surface's unit (units=)")
_HIGH_PRESSURE = ("outlet resistances too large for the flow (conditions from another model, or rcrt.dat/"
                  "resistance.dat in another unit system), or too much inflow")
_LOW_PRESSURE = "outlet resistances or distal pressures too small for the flow, or too little inflow"


@dataclass(frozen=True)
class Finding:
    """One implausible quantity.

    Attributes:
        check: what was checked ("mean inlet velocity", ...).
        value: the number, in ``unit``.
        unit: "cm/s", "mmHg" or "" (a ratio).
        message: one line: the number, the bounds, the likely cause and the fix.
    """

    check: str
    value: float
    unit: str
    message: str


def _last_period(time_s: np.ndarray, period_s: float | None) -> np.ndarray:
    if period_s is None or period_s <= 0 or time_s[-1] - time_s[0] < period_s * (1 - 1e-9):
        return np.ones(len(time_s), dtype=bool)
    return time_s >= time_s[-1] - period_s * (1 + 1e-9)


def _mean(time_s: np.ndarray, values: np.ndarray) -> float:
    """Time mean (trapezoidal, uneven steps allowed) of ``values`` over ``time_s``."""
    if len(time_s) < 2:
        return float(values.mean())
    return float(np.trapezoid(values, time_s) / (time_s[-1] - time_s[0]))


def check_result(
    time_s: np.ndarray,
    inlet_flow_ml_s: np.ndarray,
    inlet_pressure_dyn_cm2: np.ndarray,
    inlet_area_cm2: float,
    cap_pressures_dyn_cm2: Mapping[str, np.ndarray] | None = None,
    outlet_flows_ml_s: Mapping[str, np.ndarray] | None = None,
    outlet_areas_cm2: Mapping[str, float] | None = None,
    period_s: float | None = None,
) -> list[Finding]:
    """The implausible quantities of a result (empty when it looks like a human circulation).

    Args:
        time_s: (n,) sample times [s].
        inlet_flow_ml_s, inlet_pressure_dyn_cm2: (n,) flow into the model [mL/s] and pressure
            [dyn/cm^2] at the inlet.
        inlet_area_cm2: lumen area of the inlet [cm^2].
        cap_pressures_dyn_cm2: cap name -> (n,) pressure [dyn/cm^2] (outlets; the inlet may be
            among them).
        outlet_flows_ml_s: outlet cap name -> (n,) flow out of the model [mL/s].
        outlet_areas_cm2: outlet cap name -> lumen area [cm^2]; with ``outlet_flows_ml_s``
            enables the flow-split check.
        period_s: cardiac period [s]; means and extremes are then over the last period.
    """
    t = np.asarray(time_s, dtype=float)
    last = _last_period(t, period_s)
    t = t[last]
    q_in = np.asarray(inlet_flow_ml_s, dtype=float)[last]
    p_in = np.asarray(inlet_pressure_dyn_cm2, dtype=float)[last] / MMHG
    findings: list[Finding] = []
    q_mean = _mean(t, q_in)
    velocity = q_mean / inlet_area_cm2
    lo, hi = MEAN_INLET_VELOCITY_CM_S
    if not lo <= abs(velocity) <= hi:
        cause = _TOO_MUCH_FLOW if abs(velocity) > hi else _TOO_LITTLE_FLOW
        findings.append(Finding(
            "mean inlet velocity", velocity, "cm/s",
            f"mean inlet velocity {velocity:.3g} cm/s ({q_mean:.3g} mL/s through {inlet_area_cm2:.3g} cm^2) is outside "
            f"{lo:g}-{hi:g} cm/s; likely cause: {cause}"))
    p_mean = _mean(t, p_in)
    lo, hi = MEAN_INLET_PRESSURE_MMHG
    if not lo <= p_mean <= hi:
        findings.append(Finding(
            "mean inlet pressure", p_mean, "mmHg",
            f"mean inlet pressure {p_mean:.4g} mmHg is outside {lo:g}-{hi:g} mmHg; likely cause: "
            f"{_HIGH_PRESSURE if p_mean > hi else _LOW_PRESSURE}"))
    p_peak = float(p_in.max())
    if p_peak > PEAK_INLET_PRESSURE_MMHG:
        findings.append(Finding(
            "peak inlet pressure", p_peak, "mmHg",
            f"peak inlet pressure {p_peak:.4g} mmHg is above {PEAK_INLET_PRESSURE_MMHG:g} mmHg; likely cause: "
            f"{_HIGH_PRESSURE}; or an inflow waveform with too large a pulse"))
    findings.extend(_negative_pressures(cap_pressures_dyn_cm2 or {}, last))
    if outlet_flows_ml_s and outlet_areas_cm2:
        findings.extend(_flow_split(t, last, outlet_flows_ml_s, outlet_areas_cm2))
    return findings


def _negative_pressures(caps: Mapping[str, np.ndarray], last: np.ndarray) -> list[Finding]:
    lowest = {name: float(np.min(np.asarray(p, dtype=float)[last])) / MMHG for name, p in caps.items()}
    negative = sorted((p, name) for name, p in lowest.items() if p < 0)
    if not negative:
        return []
    p, name = negative[0]
    return [Finding(
        "negative cap pressure", p, "mmHg",
        f"pressure at cap {name} falls to {p:.3g} mmHg ({len(negative)} of {len(caps)} caps go negative); likely "
        "cause: an outlet resistance or distal pressure too small for the flow, or an inflow with a large "
        "backflow; check that cap's boundary condition")]


def _flow_split(t: np.ndarray, last: np.ndarray, flows: Mapping[str, np.ndarray],
                areas: Mapping[str, float]) -> list[Finding]:
    names = [n for n in flows if n in areas]
    means = np.array([_mean(t, np.asarray(flows[n], dtype=float)[last]) for n in names])
    murray = np.array([areas[n] ** 1.5 for n in names])  # r^3 ~ A^(3/2)
    total = means.sum()
    if len(names) < 2 or total <= 0:
        return []
    ratio = (means / total) / (murray / murray.sum())
    lo, hi = FLOW_SHARE_TO_MURRAY
    out = []
    for k in np.flatnonzero((ratio < lo) | (ratio > hi)):
        out.append(Finding(
            "flow split", float(ratio[k]), "",
            f"outlet {names[k]} carries {100 * means[k] / total:.3g} % of the outflow, {ratio[k]:.2g} times its "
            f"share by Murray's law ({100 * murray[k] / murray.sum():.3g} %; bounds x{lo:g}-x{hi:g}); likely cause: "
            "outlet conditions not sized to the outlets (conditions of another model, swapped face names) or "
            "a severe stenosis upstream"))
    return out


def check_network_result(network: Any, table: Any) -> list[Finding]:
    """``check_result`` on a simulated network built by rom2fmu (one whose ``_rom2fmu_caps``
    names every cap's vessel end and area) and its vessel-based result table; empty for other
    networks (their inlet area is not known) and for variable-based tables."""
    caps = network.extra.get("_rom2fmu_caps") if hasattr(network, "extra") else None
    if not caps or "pressure_in" not in table.names:
        return []
    inlet = next((c for c, v in caps.items() if v.get("end") == "inlet"), None)
    if inlet is None:
        return []

    def column(cap: str, kind: str) -> tuple[np.ndarray, np.ndarray]:
        """(time, flow or pressure) at the vessel end of ``cap``."""
        rows = table.where(caps[cap]["vessel"])
        return rows["time"], rows[f"{kind}_{'in' if caps[cap]['end'] == 'inlet' else 'out'}"]

    t, q_in = column(inlet, "flow")
    _, p_in = column(inlet, "pressure")
    outlets = [c for c in caps if c != inlet]
    inflow = network.boundary_condition(caps[inlet]["bc_name"]).values.get("t") or [0.0]
    period = float(inflow[-1] - inflow[0]) or None
    return check_result(t, q_in, p_in, float(caps[inlet]["area_cm2"]),
                        cap_pressures_dyn_cm2={c: column(c, "pressure")[1] for c in caps},
                        outlet_flows_ml_s={c: column(c, "flow")[1] for c in outlets},
                        outlet_areas_cm2={c: float(caps[c]["area_cm2"]) for c in outlets}, period_s=period)
