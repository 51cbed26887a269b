"""0D against 1D on a synthetic stenosis, and both against Young and Tsai's pressure drop.

    .venv/bin/python examples/stenosis_0d_vs_1d.py OUTPUT_FOLDER [--elements-per-cm N] [--cycles N]

The geometry is the idealized stenosed tube (``rom2fmu.geometry.idealized.stenosed_tube``:
10 cm long, radius 0.5 cm, a 2 cm cosine narrowing with 75 % area reduction in its middle).
Its surface goes through the whole pipeline once (VMTK centerline, slicing, labelling:
``rom2fmu build tube.vtp -o centerline.vtp``); both fidelities are then built from that
labelled centerline and simulated by the project's solvers (``rom2fmu ... --fidelity 0d|1d``),
with the same boundary conditions:

* pulsatile: a femoral-like inflow (period 1 s, peak 23 mL/s, brief backflow, mean 5.9 mL/s)
  and one RCR outlet (Rp 2000, C 3e-5, Rd 18000: about 90 mmHg mean). The 1D result is
  compared with the 0D one by the paper's cap metrics (``rom2fmu compare``), which also writes
  the pressure along the vessel at peak systole (``report/branch_pressure_systole.png``).
* steady: an inflow with plateaus of 5, 10 and 20 mL/s into a resistance outlet; the pressure
  drop inlet to outlet at the end of each plateau against the analytic expectation
  dP = R_pois Q + K Q|Q|, R_pois = 8 pi mu int ds/A^2 over the known lumen (lubrication
  limit), K = Kt rho/2 (A0/As - 1)^2 / A0^2 (Young and Tsai, Kt = 1.52).

Writes into OUTPUT_FOLDER: the surface and centerline, the boundary-condition files, the
models and results of both fidelities (``pulsatile/``, ``steady/``), the comparison report
(``report/``), ``figures.json`` (every number below) and ``figures.md`` (the tables).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from rom2fmu.atomic import write_text_atomic
from rom2fmu.cli import main as rom2fmu
from rom2fmu.compare import compare_files
from rom2fmu.compare.caps import read_network_caps
from rom2fmu.compare.report import format_table, metrics_dict, write_report
from rom2fmu.compare.results import read_results
from rom2fmu.geometry import idealized
from rom2fmu.network.build.builders import Blood
from rom2fmu.physics import KT_STENOSIS, MMHG
from rom2fmu.oned import read_deck

PERIOD_S = 1.0
RCR = {"type": "RCR", "Rp": 2000.0, "C": 3.0e-5, "Rd": 18000.0}
STEADY_FLOWS_ML_S = (5.0, 10.0, 20.0)
STEADY_RESISTANCE = 6000.0  # outlet pressure 22 / 45 / 90 mmHg on the three plateaus
PLATEAU_RAMP_S = 0.05
PLATEAU_END_MARGIN_S = 0.02


def pulsatile_inflow(n: int = 101) -> tuple[np.ndarray, np.ndarray]:
    """Femoral-like inflow [s], [mL/s]: 3 mL/s base, a 0.3 s systolic half sine of +20,
    then a 0.2 s backflow half sine of -7 (net mean 5.93 mL/s)."""
    t = np.linspace(0.0, PERIOD_S, n)
    q = np.full(n, 3.0)
    sys_ = t < 0.3
    q[sys_] += 20.0 * np.sin(np.pi * t[sys_] / 0.3)
    back = (t >= 0.3) & (t < 0.5)
    q[back] -= 7.0 * np.sin(np.pi * (t[back] - 0.3) / 0.2)
    return t, q


def plateau_inflow(flows: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An inflow of constant plateaus over one period joined by short ramps: (t, Q, sample
    times near the end of each plateau, where the flow has been steady longest)."""
    width = PERIOD_S / len(flows)
    t, q = [0.0], [flows[0]]
    for k in range(1, len(flows)):
        t += [k * width, k * width + PLATEAU_RAMP_S]
        q += [flows[k - 1], flows[k]]
    t.append(PERIOD_S)
    q.append(flows[-1])
    # the end of the last plateau is the period, where a periodic table wraps to its first value
    ends = np.array([(k + 1) * width - PLATEAU_END_MARGIN_S for k in range(len(flows))])
    return np.array(t), np.array(q), ends


def write_bc(path: Path, t: np.ndarray, q: np.ndarray, outlet: dict) -> Path:
    bc = {"inflow": {"t": t.tolist(), "Q": q.tolist(), "sign": "positive"}, "outlets": {"outlet": outlet}}
    write_text_atomic(path, yaml.safe_dump(bc, sort_keys=False))
    return path


def build_centerline(out: Path, spacing_cm: float) -> tuple[idealized.Vessel, Path]:
    """The stenosed tube's surface (VTP + .mdl) and its labelled centerline from the pipeline."""
    model = idealized.stenosed_tube()
    surface = out / "stenosed_tube.vtp"
    idealized.write_model_surface(idealized.build_surface(model, spacing_cm=spacing_cm), surface)
    centerline = out / "centerline.vtp"
    _run(["build", str(surface), "--inlet", model.inlet, "-o", str(centerline), "--quiet"])
    return model.vessels[0], centerline


def build_and_simulate(centerline: Path, bc: Path, out: Path, *, cycles_1d: int, elements_per_cm: float,
                       cycles_0d: int = 10) -> tuple[Path, Path]:
    """Both fidelities of the centerline with the conditions ``bc``: (0D folder, 1D folder)."""
    common = [str(centerline), "--bc", str(bc), "--quiet"]
    zero, one = out / "zerod", out / "oned"
    _run(["build", *common, "--fidelity", "0d", "--cycles", str(cycles_0d), "-o", str(zero)])
    _run(["build", *common, "--fidelity", "1d", "--cycles", str(cycles_1d),
          "--elements-per-cm", str(elements_per_cm), "-o", str(one)])
    return zero, one


def _run(argv: list[str]) -> None:
    if rom2fmu(argv) != 0:
        raise SystemExit(f"rom2fmu {' '.join(argv)} failed")


def inlet_to_outlet_drop(results: Path, network: Path, times_s: np.ndarray) -> np.ndarray:
    """P(inlet cap) - P(outlet cap) [dyn/cm^2] at ``times_s`` of a result's last cycle."""
    w = read_results(results, read_network_caps(network)).at_times(times_s)
    outlet = next(c for c in w.caps if c != w.inlet)
    return w.pressure[w.inlet] - w.pressure[outlet]


def oned_areas(oned: Path, times_s: np.ndarray) -> dict[str, list[float]]:
    """Lumen area [cm^2] at every segment end of the 1D result at ``times_s`` (the distended
    areas the 1D solves with; the 0D uses the unloaded ones)."""
    table = pd.read_csv(next(oned.glob("*results.csv")))
    out = {}
    for (seg, end), rows in table.groupby(["segment", "end"], sort=False):
        out[f"{seg}.{end}"] = np.interp(times_s, rows["time_s"], rows["area_cm2"]).tolist()
    return out


def steady_drops(vessel: idealized.Vessel, centerline: Path, out: Path, elements_per_cm: float) -> dict:
    """The steady pressure drop at each plateau flow: analytic, 0D, 1D, the 0D network's terms
    and the segments (0D element values, unloaded end areas, the 1D loss type)."""
    t, q, ends = plateau_inflow(STEADY_FLOWS_ML_S)
    bc = write_bc(out / "steady_bc.yaml", t, q, {"type": "RESISTANCE", "R": STEADY_RESISTANCE})
    zero, one = build_and_simulate(centerline, bc, out / "steady", cycles_1d=1, cycles_0d=1,
                                   elements_per_cm=elements_per_cm)
    blood = Blood()
    flows = np.array(STEADY_FLOWS_ML_S)
    r_pois = vessel.poiseuille_resistance(blood.viscosity)
    k_yt = vessel.young_tsai_coefficient(blood.density, KT_STENOSIS)
    vessels = json.loads((zero / "network.json").read_text())["vessels"]
    r_0d = sum(v["zero_d_element_values"]["R_poiseuille"] for v in vessels)
    k_0d = sum(v["zero_d_element_values"]["stenosis_coefficient"] for v in vessels)
    deck = {s.name: s for s in read_deck(one / "model.in").segments}
    segments = [{"name": v["vessel_name"], "length_cm": v["vessel_length"], **v["zero_d_element_values"],
                 "area_in_cm2": deck[v["vessel_name"]].area_in_cm2, "area_out_cm2": deck[v["vessel_name"]].area_out_cm2,
                 "oned_loss": deck[v["vessel_name"]].loss} for v in vessels]
    settle = ends - 0.1  # earlier in each plateau: shows the drop has settled
    return {
        "flow_ml_s": flows.tolist(),
        "analytic": {"R_poiseuille": r_pois, "K_young_tsai": k_yt, "dp": (r_pois * flows + k_yt * flows**2).tolist(),
                     "dp_viscous": (r_pois * flows).tolist(), "dp_expansion": (k_yt * flows**2).tolist()},
        "zerod": {"R_poiseuille": r_0d, "K_stenosis": k_0d,
                  "dp": inlet_to_outlet_drop(zero / "results.csv", zero / "network.json", ends).tolist(),
                  "dp_earlier": inlet_to_outlet_drop(zero / "results.csv", zero / "network.json", settle).tolist()},
        "segments": segments,
        "oned": {"dp": inlet_to_outlet_drop(one, one / "model.in", ends).tolist(),
                 "dp_earlier": inlet_to_outlet_drop(one, one / "model.in", settle).tolist(),
                 "areas_cm2": oned_areas(one, ends)},
        "times_s": ends.tolist(),
    }


def pulsatile_comparison(centerline: Path, out: Path, cycles_1d: int, elements_per_cm: float) -> dict:
    t, q = pulsatile_inflow()
    bc = write_bc(out / "pulsatile_bc.yaml", t, q, RCR)
    zero, one = build_and_simulate(centerline, bc, out / "pulsatile", cycles_1d=cycles_1d,
                                   elements_per_cm=elements_per_cm)
    cmp = compare_files(one, zero / "results.csv", network=one / "model.in", reference_network=zero / "network.json")
    write_report(cmp, out / "report")
    metrics = metrics_dict(cmp)
    i_sys = cmp.errors.i_sys
    t_sys = np.array([cmp.reference.time_s[i_sys]])
    model = cmp.model.at_times(t_sys)
    profile = {name: {"path_cm": b.path_cm.tolist(),
                      "zerod_mmhg": (b.pressure[:, i_sys] / MMHG).tolist(),
                      "oned_mmhg": (model.branches[name].pressure[:, 0] / MMHG).tolist()}
               for name, b in cmp.reference.branches.items()}
    means = {side: {cap: float(np.mean(w.pressure[cap]) / MMHG) for cap in w.caps}
             for side, w in (("zerod", cmp.reference), ("oned", cmp.model))}
    return {"metrics_percent": {k: v for k, v in metrics.items() if k.startswith(("pressure_", "flow_"))},
            "caps": metrics["caps"], "table": format_table(cmp), "t_sys_s": float(t_sys[0]),
            "systole_profile": profile, "mean_pressure_mmhg": means}


def markdown(fig: dict) -> str:
    s, p = fig["steady"], fig["pulsatile"]
    rows = ["| Q [mL/s] | analytic [mmHg] (viscous + expansion) | 0D [mmHg] | 1D [mmHg] | 0D / analytic | 1D / 0D |",
            "|---|---|---|---|---|---|"]
    for k, q in enumerate(s["flow_ml_s"]):
        a, z, o = s["analytic"]["dp"][k], s["zerod"]["dp"][k], s["oned"]["dp"][k]
        rows.append(f"| {q:g} | {a / MMHG:.3f} ({s['analytic']['dp_viscous'][k] / MMHG:.3f} + "
                    f"{s['analytic']['dp_expansion'][k] / MMHG:.3f}) | {z / MMHG:.3f} | "
                    f"{o / MMHG:.3f} | {z / a:.3f} | {o / z:.4f} |")
    a, z = s["analytic"], s["zerod"]
    prof = p["systole_profile"]["branch0"]
    return (
        "# 0D against 1D: stenosed tube\n\n"
        f"## Pulsatile (RCR outlet): 1D against 0D, paper's cap metrics [%]\n\n{p['table']}\n\n"
        f"Mean pressures [mmHg]: 0D {_mmhg(p['mean_pressure_mmhg']['zerod'])}; 1D {_mmhg(p['mean_pressure_mmhg']['oned'])}. "
        f"At peak systole (t = {p['t_sys_s']:.3g} s) the drop across the stenosis segment is "
        f"{-np.diff(prof['zerod_mmhg'])[1]:.2f} mmHg in 0D, {-np.diff(prof['oned_mmhg'])[1]:.2f} mmHg in 1D "
        "(report/branch_pressure_systole.png).\n\n"
        "## Steady pressure drop inlet to outlet\n\n" + "\n".join(rows) + "\n\n"
        f"Viscous resistance [dyn s/cm^5]: analytic {a['R_poiseuille']:.2f}, 0D network {z['R_poiseuille']:.2f}; "
        f"expansion coefficient [g/cm^7]: Young-Tsai {a['K_young_tsai']:.3f}, 0D network {z['K_stenosis']:.3f}.\n"
    )


def _mmhg(by_cap: dict[str, float]) -> str:
    return ", ".join(f"{cap} {value:.2f}" for cap, value in by_cap.items())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("output", type=Path, help="folder for the models, results, report and figures")
    parser.add_argument("--elements-per-cm", type=float, default=10.0, help="1D elements per cm (default 10)")
    parser.add_argument("--cycles", type=int, default=8, help="1D cardiac cycles from rest (default 8)")
    parser.add_argument("--spacing", type=float, default=0.1, help="surface grid spacing [cm] (default 0.1)")
    args = parser.parse_args(argv)
    out = args.output
    out.mkdir(parents=True, exist_ok=True)
    vessel, centerline = build_centerline(out, args.spacing)
    fig = {"settings": {"elements_per_cm": args.elements_per_cm, "cycles_1d": args.cycles, "spacing_cm": args.spacing},
           "pulsatile": pulsatile_comparison(centerline, out, args.cycles, args.elements_per_cm),
           "steady": steady_drops(vessel, centerline, out, args.elements_per_cm)}
    write_text_atomic(out / "figures.json", json.dumps(fig, indent=2) + "\n")
    write_text_atomic(out / "figures.md", markdown(fig))
    print(markdown(fig))
    print(f"report and plots in {out / 'report'}; pressure along the vessel at peak systole: "
          f"{out / 'report' / 'branch_pressure_systole.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
