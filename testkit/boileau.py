"""The 1D benchmark of Boileau et al. 2015 (cca, uta, ibif) against its 3D FSI reference.

Reference waveforms ``B3D_*.txt``: one cardiac cycle at 1 ms, columns t [s], P [kPa],
Q [mL/s], ... Errors as in the paper: pressure relative RMS
sqrt(mean(((P - P3D)/P3D)^2)), flow RMS(Q - Q3D) / max|Q3D|, over the last simulated
cycle sampled at the reference's phases (row k at k ms after the start of a cycle). The cca
3D series is not phase-locked to its inflow file (by about 58 ms): for cca the whole 1D
cycle is shifted by the one whole-millisecond lag that best matches the pressure, and that
lag is reported; uta and ibif are compared as simulated (lag 0). The same metrics against
the benchmark's own 1D finite-volume solution (``FV_*``, its last whole cycle, no lag) tell
the solver's share of the error from the model's.

Two sets of walls. The openBF files state each wall at zero pressure (radius R0, thickness
h0). The benchmark's own runs used the walls of :data:`BENCHMARK_WALLS`, radius R and
thickness h at the diastolic pressure Pd with p = Pd + 4/3 E h / R (r / R - 1): the FV
solution starts at A = pi R^2, Q = 0, p = Pd, and its dr/p slope is 3/4 R^2 / (E h) to seven
digits (``tests/test_oned_physics.py``). The openBF files' R0 is that law's zero-pressure
radius, but their h0 is rounded up (uta +1 %, cca +3 %) or not converted (ibif +12 %) from
the h0 (R0/R)^2 that would keep the wall's stiffness, so the files' walls are stiffer.

The 3D reference is the coupled-momentum method's FSI: a thin linear membrane and linear
kinematics, so the fluid stays on the mesh drawn at Pd (its dr column is 0 at Pd and linear
in P with slope 3/4 R^2/(E h) to 0.4-2.9 %). The third model, "small_displacement", is the
1D reduction of that: the benchmark's walls with the SMALL_DISPLACEMENT law (area linear in
pressure, the fluid on the section pi R^2), as opposed to the nonlinear kinematics of the
openBF and FV models.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rom2fmu.oned.material import SegmentLaw, wall_at
from rom2fmu.oned.model import OneDModel
from rom2fmu.oned.openbf import read_openbf
from rom2fmu.oned.solver import OneDResult, solve

KPA = 1.0e4  # barye per kPa
FIT_LAG = {"cca"}  # cases whose 3D series is out of phase with the inflow file

#: case -> (openBF YAML relative to the case folder, [(label, 3D file, FV file, segment, where)])
CASES = {
    "cca": ("openBF_params/cca.yaml", [("mid", "B3D_commoncarotid.txt", "FV_carotid.dat", 0, "mid")]),
    "uta": ("openBF_params/uta.yaml", [("mid", "B3D_aortic.txt", "FV_aortic.dat", 0, "mid")]),
    "ibif": ("openBF_params/ibif.yaml", [("AortaMid", "B3D_AortaMid.txt", "FV_aorta-bif.dat", 0, "mid"),
                                         ("Junction", "B3D_Junction.txt", "FV_aorta_bif-bif.dat", 0, "end"),
                                         ("IliacMid", "B3D_IliacMid.txt", "FV_iliac-bif.dat", 1, "mid")]),
}
REFERENCE_DIR = "ref_boileau2015_supp"

#: The benchmark's own walls (Boileau et al. 2015): case -> (diastolic pressure Pd [barye],
#: [(R [cm], h [cm], E [barye]) per vessel in the openBF file's order]), R and h at Pd.
BENCHMARK_WALLS = {
    "cca": (109330.0, [(0.30, 0.030, 7.0e6)]),
    "uta": (94666.67, [(1.20, 0.120, 4.0e6)]),
    "ibif": (94666.67, [(0.86, 0.1032, 5.0e6), (0.60, 0.072, 7.0e6), (0.60, 0.072, 7.0e6)]),
}
#: the models compared: the openBF files' walls, the benchmark's walls (its FV solution's
#: model), the benchmark's walls under small-displacement kinematics (its 3D model's)
WALLS = ("openbf", "benchmark", "small_displacement")
#: svOneDSolver's errors against the 3D solution, measured on these machines
#: (``../shared/docs/oned-notes.md``): case -> (P %, Q %); ibif's Q is the largest of its locations
SVONED_ERRORS_PCT = {"cca": (0.38, 0.73), "uta": (1.19, 1.73), "ibif": (0.9, 1.0)}


def with_benchmark_walls(model: OneDModel, case: str, kind: str = "LINEAR") -> OneDModel:
    """The openBF model with :data:`BENCHMARK_WALLS`: area pi R^2 and k1 = 4/3 E h / R at
    pref = Pd, wall law ``kind`` (LINEAR or SMALL_DISPLACEMENT; the rest unchanged)."""
    pd, walls = BENCHMARK_WALLS[case]
    if len(walls) != len(model.segments):
        raise ValueError(f"{model.source}: {len(model.segments)} vessels, the benchmark's {case} has {len(walls)}")
    segments, materials = [], dict(model.materials)
    for seg, (r, h, e) in zip(model.segments, walls):
        area = np.pi * r * r
        segments.append(dataclasses.replace(seg, area_in_cm2=area, area_out_cm2=area))
        materials[seg.material] = dataclasses.replace(materials[seg.material], kind=kind, pref_barye=pd,
                                                      k1=4.0 / 3.0 * e * h / r)
    return dataclasses.replace(model, segments=segments, materials=materials)


@dataclass
class LocationError:
    """One location: errors [%] of ours against the 3D solution and against the benchmark's
    FV solution, of the FV solution against the 3D one (cca: at its own fitted lag), and
    the compared cycles (time in cycle [s], P [kPa], Q [mL/s]; the FV series unshifted, at
    the 3D rows' phases)."""
    label: str
    pressure_pct: float
    flow_pct: float
    time_s: np.ndarray
    p_1d_kpa: np.ndarray
    q_1d_ml_s: np.ndarray
    p_3d_kpa: np.ndarray
    q_3d_ml_s: np.ndarray
    vs_fv_pressure_pct: float
    vs_fv_flow_pct: float
    fv_3d_pressure_pct: float
    fv_3d_flow_pct: float
    p_fv_kpa: np.ndarray
    q_fv_ml_s: np.ndarray


@dataclass
class CaseResult:
    case: str
    walls: str
    lag_ms: int
    locations: list[LocationError]
    result: OneDResult


def vessel_compliance_cm3_per_barye(model: OneDModel, p_barye: float) -> float:
    """Sum over the vessels of length times dS/dp at pressure p, each wall taken at its middle."""
    segs = model.segments
    law = SegmentLaw.from_materials([model.materials[s.material] for s in segs], [s.area_in_cm2 for s in segs],
                                    [s.area_out_cm2 for s in segs], [s.length_cm for s in segs])
    wall = wall_at(law, np.arange(len(segs)), 0.5 * law.length_cm)
    return float(np.sum(law.length_cm / wall.dp_ds(wall.area(np.full(len(segs), p_barye)))))


def periodic_start_pressure(model: OneDModel, samples: int = 4096) -> float:
    """Pressure at t = 0 of the periodic state of the network lumped into one three-element
    Windkessel [barye]: the vessels' compliance (at the mean pressure) where the inflow enters,
    the outlets' R1, C, R2 in parallel behind it. A 1D run started there (at rest) is close
    to periodic after a few cycles; started at the mean pressure, the slow mode (R2 times the
    compliances, 1.1-1.5 s here) is still 0.3 % of the pressure after 10 cycles (uta P error
    1.29 % after 10 cycles against 1.25 % periodic).

    Periodic solution of the linear system x' = A x + b q(t), x = (P_vessels, P_c), by
    harmonics: the inflow sampled on ``samples`` points of the cycle, each harmonic q_n
    answered by (i w_n - A)^-1 b q_n, summed at t = 0."""
    inflow = model.tables[model.options.inlet_table]
    times, q = np.asarray(inflow.times), np.asarray(inflow.values)
    period = times[-1] - times[0]
    rcr = [model.tables[s.outlet_table].values[:3] for s in model.segments if s.outlet == "RCR"]
    r1 = 1.0 / sum(1.0 / v[0] for v in rcr)
    r2 = 1.0 / sum(1.0 / v[2] for v in rcr)
    c_out = sum(v[1] for v in rcr)
    p_mean = np.trapezoid(q, times) / period / sum(1.0 / (v[0] + v[2]) for v in rcr)
    c_vessels = vessel_compliance_cm3_per_barye(model, p_mean)
    a = np.array([[-1.0 / (r1 * c_vessels), 1.0 / (r1 * c_vessels)],
                  [1.0 / (r1 * c_out), -1.0 / (r1 * c_out) - 1.0 / (r2 * c_out)]])
    b = np.array([1.0 / c_vessels, 0.0])
    q_n = np.fft.rfft(np.interp(times[0] + period * np.arange(samples) / samples, times, q)) / samples
    omega = 2.0 * np.pi * np.arange(q_n.size) / period
    h = np.linalg.solve(1j * omega[:, None, None] * np.eye(2) - a, np.broadcast_to(b, (q_n.size, 2))[..., None])
    weight = np.full(q_n.size, 2.0)  # the conjugate harmonics counted once
    weight[0] = 1.0
    if samples % 2 == 0:
        weight[-1] = 1.0
    return float(np.sum(weight * (h[:, 0, 0] * q_n).real))


def rms_errors_pct(p1: np.ndarray, q1: np.ndarray, p_ref: np.ndarray, q_ref: np.ndarray) -> tuple[float, float]:
    """(pressure relative RMS, flow RMS / max |Q_ref|) in %."""
    return (float(np.sqrt(np.mean(((p1 - p_ref) / p_ref) ** 2)) * 100.0),
            float(np.sqrt(np.mean((q1 - q_ref) ** 2)) / np.max(np.abs(q_ref)) * 100.0))


def _last_cycle(path: Path, period_s: float, phases_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P, Q) of a solution file's last whole cycle at the given phases."""
    fv = np.loadtxt(path)
    start = (np.floor((fv[-1, 0] + 1e-9) / period_s) - 1.0) * period_s
    return np.interp(start + phases_s, fv[:, 0], fv[:, 1]), np.interp(start + phases_s, fv[:, 0], fv[:, 2])


def _best_lag(p: np.ndarray, q: np.ndarray, ref: np.ndarray) -> int:
    """The whole-millisecond shift (within 200 ms) of a cycle that best matches the 3D pressure."""
    return min(range(-200, 201), key=lambda k: rms_errors_pct(np.roll(p, k), q, ref[:, 1], ref[:, 2])[0])


def run_case(case_dir: str | Path, case: str, dt_s: float = 1e-4, elements_per_cm: float = 10.0,
             cycles: int = 4, stabilization: bool = False, time_scheme: str = "bdf2",
             walls: str = "openbf") -> CaseResult:
    """Simulate one case from the periodic lumped start and compare its last cycle with the
    3D reference and the benchmark's FV solution. ``walls``: one of :data:`WALLS`."""
    if walls not in WALLS:
        raise ValueError(f"walls must be one of {WALLS}, not {walls!r}")
    case_dir = Path(case_dir)
    yaml_rel, locations = CASES[case]
    model = read_openbf(case_dir / yaml_rel, dt_s=dt_s, cycles=cycles, elements_per_cm=elements_per_cm,
                        save_dt_s=1e-3, stabilization=stabilization)
    if walls != "openbf":
        model = with_benchmark_walls(model, case, "LINEAR" if walls == "benchmark" else "SMALL_DISPLACEMENT")
    result = solve(model, initial_pressure_barye=periodic_start_pressure(model), time_scheme=time_scheme)
    refs = [np.loadtxt(case_dir / REFERENCE_DIR / loc[1]) for loc in locations]
    # the last simulated cycle at the reference's phases (its rows are t = 0, 1, .. ms of a cycle)
    inflow = model.tables[model.options.inlet_table]
    period = inflow.times[-1]
    phases = refs[0][:, 0]
    want = result.times_s[-1] - period + phases
    last = np.minimum(np.searchsorted(result.times_s, want - 1e-9), result.times_s.size - 1)
    if not np.allclose(result.times_s[last], want, atol=1e-9):
        raise ValueError(f"{case}: the saved times miss the reference's 1 ms samples; use a time step dividing 1 ms")
    series = []
    for (_, _, _, seg, where) in locations:
        f = result.segment(seg)
        node = f["pressure"].shape[0] // 2 if where == "mid" else -1
        series.append((f["pressure"][node][last] / KPA, f["flow"][node][last]))
    fvs = [_last_cycle(case_dir / REFERENCE_DIR / loc[2], period, phases) for loc in locations]
    lag = _best_lag(*series[0], refs[0]) if case in FIT_LAG else 0
    fv_lag = _best_lag(*fvs[0], refs[0]) if case in FIT_LAG else 0
    out = []
    for (label, *_), ref, (p1, q1), (fv_p, fv_q) in zip(locations, refs, series, fvs):
        vs_fv = rms_errors_pct(p1, q1, fv_p, fv_q)  # both phase-locked to the inflow
        fv_3d = rms_errors_pct(np.roll(fv_p, fv_lag), np.roll(fv_q, fv_lag), ref[:, 1], ref[:, 2])
        p1, q1 = np.roll(p1, lag), np.roll(q1, lag)
        out.append(LocationError(label, *rms_errors_pct(p1, q1, ref[:, 1], ref[:, 2]), ref[:, 0], p1, q1, ref[:, 1],
                                 ref[:, 2], *vs_fv, *fv_3d, fv_p, fv_q))
    return CaseResult(case, walls, lag, out, result)
