"""One Boileau et al. 2015 case through the whole pipeline, against its 3D FSI solution.

The case's surface (``testkit.boileau_surfaces``) is written as VTP + .mdl, its boundary
conditions are converted from the openBF file (``rom2fmu.network.build.openbf_bc``, what
``rom2fmu convert-bc`` does), and the public API builds the centerline, the tree with probes
at the 3D series' locations (``BuildOptions.probes``), the 0D network and the 1D model. The
walls are the benchmark's at the diastolic pressure (``BENCHMARK_WALLS``: Eh/r = E h / R per
vessel, ``branch_ehr`` for the vessels that differ from the inlet's) with the
small-displacement law, the 1D reduction of the 3D model's linear membrane (docs/oned.md);
in 0D that is a constant compliance per vessel. Blood and the velocity profile (gamma) are the
openBF file's. The 1D model built from the parameters with the same walls and solver settings
(``testkit.boileau.run_case``) is run beside them.

Both 1D models run with the same solver settings: BDF2, the implicit RCR, the same time step,
no GLS stabilisation (a built deck switches it on, as svOneDSolver's decks do; at 1 mm
elements and 0.5 ms steps it wrecks the solution, docs/oned.md), saving every 1 ms, from the
same kind of periodic lumped start; the 0D runs ``ZEROD_CYCLES`` cycles from rest (its
slow mode, 1.1-1.5 s, is then below 1e-8 of the pressure). The cca 3D series is out of phase
with the inflow file: every model of cca is shifted by the one lag fitted to the 1D model
from the parameters.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rom2fmu import pipeline
from rom2fmu.compare.metrics import flow_deviation, pressure_deviation
from rom2fmu.geometry.idealized import write_model_surface
from rom2fmu.network.build.openbf_bc import convert_openbf
from rom2fmu.oned import solve
from testkit.boileau import BENCHMARK_WALLS, CASES, KPA, REFERENCE_DIR, periodic_start_pressure, rms_errors_pct
from testkit.boileau import run_case as run_parameters
from testkit.boileau_surfaces import benchmark_surface, locations

#: 0D cycles from rest (the slow mode's time constant is 1.1-1.5 s, the period about 1 s)
ZEROD_CYCLES = 30


@dataclass
class Series:
    """One model's last cycle at a location (kPa, mL/s) and its errors against 3D [%]:
    ``P``, ``Q`` the paper's averages, ``P_rms``, ``Q_rms`` the benchmark's."""

    p_kpa: np.ndarray
    q_ml_s: np.ndarray
    errors: dict[str, float] = field(default_factory=dict)


@dataclass
class FidelityLocation:
    """One 3D series' location: its cycle (phases [s], P [kPa], Q [mL/s]) and each model's
    ("0d", "1d", "1d_from_parameters", for cases with junctions "0d_point", "1d_point": built with
    the paper's point junctions)."""

    label: str
    time_s: np.ndarray
    p_3d_kpa: np.ndarray
    q_3d_ml_s: np.ndarray
    series: dict[str, Series]


@dataclass
class FidelityResult:
    """A case's comparison: the lag applied (cca), the probes (BranchId, cm) and every location."""

    case: str
    lag_ms: int
    probes: list[tuple[int, float]]
    locations: list[FidelityLocation]


def errors_pct(p: np.ndarray, q: np.ndarray, p_ref: np.ndarray, q_ref: np.ndarray) -> dict[str, float]:
    """The paper's average errors and the benchmark's RMS errors [%] of one series."""
    p_rms, q_rms = rms_errors_pct(p, q, p_ref, q_ref)
    return {"P": float(pressure_deviation(p, p_ref).mean() * 100.0),
            "Q": float(flow_deviation(q, q_ref).mean() * 100.0), "P_rms": p_rms, "Q_rms": q_rms}


def last_cycle(times_s: np.ndarray, values: np.ndarray, period_s: float, phases_s: np.ndarray) -> np.ndarray:
    """``values`` over the last whole cycle of ``times_s`` at the phases (linear interpolation)."""
    start = (np.round(times_s[-1] / period_s) - 1.0) * period_s
    return np.interp(start + phases_s, times_s, values)


def benchmark_options(case_dir: Path, case: str, bc: Path, tree=None, **overrides) -> pipeline.BuildOptions:
    """The build options of a case: its BC file, the benchmark's walls (small displacement,
    Eh/r per vessel: the inlet's as ``ehr``, the daughters' by branch once ``tree`` is known),
    the openBF file's blood and velocity profile."""
    import yaml

    spec = yaml.safe_load((case_dir / CASES[case][0]).read_text())
    ehr = [e * h / r for r, h, e in BENCHMARK_WALLS[case][1]]
    branch_ehr = ()
    if tree is not None and len(ehr) > 1:
        # the daughters (vessels 1, 2 of the file) are the branches at the +x and -x outlets
        branch_ehr = tuple((tree.caps[v["label"]].branch, ehr[k]) for k, v in enumerate(spec["network"]) if k > 0)
    return pipeline.build_options(
        units="cm", inlet="inlet", bc=bc, material="small_displacement", ehr=ehr[0], branch_ehr=branch_ehr,
        density=float(spec["blood"]["rho"]) / 1000.0, viscosity=float(spec["blood"]["mu"]) * 10.0,
        velocity_profile=float(spec["network"][0].get("gamma_profile", 2)), **overrides)


def _surface_models(cl, opts: pipeline.BuildOptions, probes: list[tuple[int, float]], phases: np.ndarray,
                    dt_s: float, cycles: int, zerod_cycles: int) -> dict[str, list]:
    """0D and 1D of the centerline with ``opts``: {"0d", "1d"} -> [(P kPa, Q mL/s) per probe]
    over the last cycle at ``phases``."""
    tree = pipeline.build_tree(cl, options=opts)
    network = pipeline.build_network(tree, options=opts, cycles=zerod_cycles, steps_per_cycle=1000)
    table = pipeline.simulate(network)
    oned = pipeline.build_oned(tree, options=opts, cycles=cycles)
    inflow = oned.tables[oned.options.inlet_table]
    period = inflow.times[-1] - inflow.times[0]
    steps = round(period / dt_s)
    save = max(1, round(1e-3 / (period / steps)))
    oned = dataclasses.replace(oned, options=dataclasses.replace(
        oned.options, dt_s=period / steps, save_every=save, n_steps=cycles * steps, stabilization=False))
    result = solve(oned, initial_pressure_barye=periodic_start_pressure(oned), time_scheme="bdf2",
                   rcr_scheme="implicit")
    index = {s.name: k for k, s in enumerate(oned.segments)}
    out: dict[str, list] = {"0d": [], "1d": []}
    for probe in probes:
        seg, end = tree.probe_end(*probe)
        rows = table.where(seg.name)
        side = "in" if end == "inlet" else "out"
        out["0d"].append((last_cycle(rows["time"], rows[f"pressure_{side}"], period, phases) / KPA,
                          last_cycle(rows["time"], rows[f"flow_{side}"], period, phases)))
        f = result.segment(index[seg.name])
        node = 0 if end == "inlet" else -1
        out["1d"].append((last_cycle(result.times_s, f["pressure"][node], period, phases) / KPA,
                          last_cycle(result.times_s, f["flow"][node], period, phases)))
    return out


def run_fidelity(case_dir: str | Path, case: str, work: str | Path, dt_s: float = 5e-4,
                 elements_per_cm: float = 10.0, cycles: int = 10, zerod_cycles: int = ZEROD_CYCLES) -> FidelityResult:
    """The case's surface -> 0D and -> 1D, and the 1D from the parameters, against 3D: the 1D
    models ``cycles`` cycles at ``dt_s`` with ``elements_per_cm``, the 0D ``zerod_cycles``
    from rest at 1000 time points per cycle. A case with a junction is also built with
    point junctions, ``extend_into_junctions=False`` (series "0d_point", "1d_point")."""
    case_dir, work = Path(case_dir), Path(work)
    work.mkdir(parents=True, exist_ok=True)
    vtp = work / f"{case}.vtp"
    write_model_surface(benchmark_surface(case_dir, case), vtp)
    bc = work / f"{case}_bc.yaml"
    convert_openbf(case_dir / CASES[case][0], bc)
    opts = benchmark_options(case_dir, case, bc)
    cl = pipeline.build_centerline(vtp, options=opts)
    plain = pipeline.build_tree(cl, options=opts)
    probes = [plain.position_of(np.array(loc.point_cm)) for loc in locations(case_dir, case)]
    opts = benchmark_options(case_dir, case, bc, plain, probes=tuple(probes), elements_per_cm=elements_per_cm)
    refs = [np.loadtxt(case_dir / REFERENCE_DIR / loc[1]) for loc in CASES[case][1]]
    phases = refs[0][:, 0]
    models = _surface_models(cl, opts, probes, phases, dt_s, cycles, zerod_cycles)
    if plain.junctions:
        pointed = _surface_models(cl, dataclasses.replace(opts, extend_into_junctions=False), probes, phases,
                                      dt_s, cycles, zerod_cycles)
        models.update({f"{k}_point": v for k, v in pointed.items()})

    params = run_parameters(case_dir, case, dt_s=dt_s, elements_per_cm=elements_per_cm, cycles=cycles,
                            walls="small_displacement")
    lag = params.lag_ms
    out = []
    for k, ((label, *_), ref, par) in enumerate(zip(CASES[case][1], refs, params.locations)):
        p3, q3 = ref[:, 1], ref[:, 2]
        series = {key: Series(np.roll(v[k][0], lag), np.roll(v[k][1], lag)) for key, v in models.items()}
        series["1d_from_parameters"] = Series(par.p_1d_kpa, par.q_1d_ml_s)
        for s in series.values():
            s.errors = errors_pct(s.p_kpa, s.q_ml_s, p3, q3)
        out.append(FidelityLocation(label, phases, p3, q3, series))
    return FidelityResult(case, lag, probes, out)
