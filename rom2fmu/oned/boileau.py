"""The 1D benchmark of Boileau et al. 2015 (cca, uta, ibif) against its 3D FSI reference.

Reference waveforms ``B3D_*.txt``: one cardiac cycle at 1 ms, columns t [s], P [kPa],
Q [mL/s], ... Errors as in the paper: pressure relative RMS
sqrt(mean(((P - P3D)/P3D)^2)), flow RMS(Q - Q3D) / max|Q3D|, over the last simulated
cycle sampled at the reference's phases (row k at k ms after the start of a cycle). The cca 3D series is not phase-locked to its inflow file (by about 58 ms): for cca
the whole 1D cycle is shifted by the one whole-millisecond lag that best matches the
pressure, and that lag is reported; uta and ibif are compared as simulated (lag 0).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rom2fmu.oned.openbf import read_openbf
from rom2fmu.oned.solver import OneDResult, solve

KPA = 1.0e4  # barye per kPa
FIT_LAG = {"cca"}  # cases whose 3D series is out of phase with the inflow file

#: case -> (openBF YAML relative to the case folder, [(label, 3D file, segment, where)])
CASES = {
    "cca": ("openBF_params/cca.yaml", [("mid", "ref_boileau2015_supp/B3D_commoncarotid.txt", 0, "mid")]),
    "uta": ("openBF_params/uta.yaml", [("mid", "ref_boileau2015_supp/B3D_aortic.txt", 0, "mid")]),
    "ibif": ("openBF_params/ibif.yaml", [("AortaMid", "ref_boileau2015_supp/B3D_AortaMid.txt", 0, "mid"),
                                         ("Junction", "ref_boileau2015_supp/B3D_Junction.txt", 0, "end"),
                                         ("IliacMid", "ref_boileau2015_supp/B3D_IliacMid.txt", 1, "mid")]),
}


@dataclass
class LocationError:
    label: str
    pressure_pct: float
    flow_pct: float
    time_s: np.ndarray
    p_1d_kpa: np.ndarray
    q_1d_ml_s: np.ndarray
    p_3d_kpa: np.ndarray
    q_3d_ml_s: np.ndarray


@dataclass
class CaseResult:
    case: str
    lag_ms: int
    locations: list[LocationError]
    result: OneDResult


def mean_pressure_estimate(model) -> float:
    """Mean inflow times the parallel Windkessel resistance: a start near the periodic state."""
    inflow = model.tables[model.options.inlet_table]
    q_mean = np.trapezoid(inflow.values, inflow.times) / (inflow.times[-1] - inflow.times[0])
    g = sum(1.0 / (model.tables[s.outlet_table].values[0] + model.tables[s.outlet_table].values[2])
            for s in model.segments if s.outlet == "RCR")
    return float(q_mean / g)


def run_case(case_dir: str | Path, case: str, dt_s: float = 1e-4, elements_per_cm: float = 10.0,
             cycles: int = 4, stabilization: bool = False, time_scheme: str = "bdf2") -> CaseResult:
    """Simulate one case and compare its last cycle with the 3D reference."""
    case_dir = Path(case_dir)
    yaml_rel, locations = CASES[case]
    model = read_openbf(case_dir / yaml_rel, dt_s=dt_s, cycles=cycles, elements_per_cm=elements_per_cm,
                        save_dt_s=1e-3, stabilization=stabilization)
    result = solve(model, initial_pressure_barye=mean_pressure_estimate(model), time_scheme=time_scheme)
    refs = [np.loadtxt(case_dir / f) for _, f, _, _ in locations]
    # the last simulated cycle at the reference's phases (its rows are t = 0, 1, .. ms of a cycle)
    inflow = model.tables[model.options.inlet_table]
    period = inflow.times[-1]
    want = result.times_s[-1] - period + refs[0][:, 0]
    last = np.minimum(np.searchsorted(result.times_s, want - 1e-9), result.times_s.size - 1)
    if not np.allclose(result.times_s[last], want, atol=1e-9):
        raise ValueError(f"{case}: the saved times miss the reference's 1 ms samples; use a time step dividing 1 ms")
    series = []
    for (label, _, seg, where), ref in zip(locations, refs):
        f = result.segment(seg)
        node = f["pressure"].shape[0] // 2 if where == "mid" else -1
        series.append((f["pressure"][node][last] / KPA, f["flow"][node][last]))
    p3 = refs[0][:, 1]

    def p_err(p1, p3d):
        return float(np.sqrt(np.mean(((p1 - p3d) / p3d) ** 2)) * 100.0)

    lag = min(range(-200, 201), key=lambda k: p_err(np.roll(series[0][0], k), p3)) if case in FIT_LAG else 0
    out = []
    for (label, *_), ref, (p1, q1) in zip(locations, refs, series):
        p1, q1 = np.roll(p1, lag), np.roll(q1, lag)
        q3 = ref[:, 2]
        out.append(LocationError(label, p_err(p1, ref[:, 1]),
                                 float(np.sqrt(np.mean((q1 - q3) ** 2)) / np.max(np.abs(q3)) * 100.0),
                                 ref[:, 0], p1, q1, ref[:, 1], q3))
    return CaseResult(case, lag, out, result)
