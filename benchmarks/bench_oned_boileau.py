"""Accuracy of the 1D solver on the Boileau et al. 2015 benchmark against its 3D reference.

    .venv/bin/python benchmarks/bench_oned_boileau.py [--dt 5e-4] [--per-cm 10] [--cycles 10]
        [--plots docs/oned] [--cases cca uta ibif] [--walls openbf benchmark small_displacement]

Runs the openBF cases cca, uta, ibif (converted to CGS) from the periodic lumped start,
with the openBF files' walls, with the benchmark's own, and with the benchmark's own under
the 3D model's small-displacement kinematics (``testkit.boileau``),
compares the last cycle with the 3D FSI waveforms (pressure: relative RMS, flow: RMS /
max|Q_3D|) and with the benchmark's 1D finite-volume solution, prints the table beside
svOneDSolver's errors measured here and the FV solution's own, and writes one PNG per case
and walls (pressure and flow, 1D against 3D).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root

ROOT = Path(__file__).resolve().parents[1]
TITLES = {"openbf": "openBF files' walls", "benchmark": "benchmark's walls",
          "small_displacement": "benchmark's walls, small displacements"}


def plot(case, res, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(2, len(res.locations), figsize=(4.2 * len(res.locations), 6), squeeze=False)
    for k, loc in enumerate(res.locations):
        ax_p, ax_q = axes[0, k], axes[1, k]
        ax_p.plot(loc.time_s, loc.p_3d_kpa, "k-", label="3D FSI (Boileau 2015)")
        ax_p.plot(loc.time_s, np.roll(loc.p_fv_kpa, res.lag_ms), "C0-", lw=3, alpha=0.4,
                  label="1D FV (Boileau 2015)")
        ax_p.plot(loc.time_s, loc.p_1d_kpa, "C3--", label="rom2fmu 1D")
        ax_q.plot(loc.time_s, loc.q_3d_ml_s, "k-")
        ax_q.plot(loc.time_s, np.roll(loc.q_fv_ml_s, res.lag_ms), "C0-", lw=3, alpha=0.4)
        ax_q.plot(loc.time_s, loc.q_1d_ml_s, "C3--")
        ax_p.set_title(f"{case} {loc.label}\nagainst 3D: P {loc.pressure_pct:.2f} %, Q {loc.flow_pct:.2f} %",
                       fontsize=10)
        ax_p.set_ylabel("pressure [kPa]")
        ax_q.set_ylabel("flow [mL/s]")
        ax_q.set_xlabel("time in cycle [s]")
        ax_p.grid(alpha=0.3)
        ax_q.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    from testkit.boileau import SVONED_ERRORS_PCT as SVONED
    from testkit.boileau import WALLS, run_case

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"), help="the shared data folder")
    ap.add_argument("--cases", nargs="*", default=["cca", "uta", "ibif"])
    ap.add_argument("--dt", type=float, default=5e-4, help="time step [s] (default 5e-4)")
    ap.add_argument("--per-cm", type=float, default=10.0, help="elements per cm (default 10)")
    ap.add_argument("--cycles", type=int, default=10, help="cardiac cycles (default 10, as the paper)")
    ap.add_argument("--scheme", choices=("bdf2", "euler"), default="bdf2", help="time integration (default bdf2)")
    ap.add_argument("--walls", nargs="*", default=list(WALLS), choices=WALLS,
                    help="the openBF files' walls, the benchmark's own, the benchmark's own with small "
                         "displacements (default: all three)")
    ap.add_argument("--plots", default=str(ROOT / "docs" / "oned"), help="folder for the PNG plots")
    args = ap.parse_args()
    lines = ["| walls | case | location | rom2fmu P % | rom2fmu Q % | svOneDSolver P % | svOneDSolver Q % "
             "| 1D FV P % | 1D FV Q % | rom2fmu vs FV P % | rom2fmu vs FV Q % | wall [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for walls in args.walls:
        for case in args.cases:
            t0 = time.perf_counter()
            res = run_case(Path(args.data) / "oned_benchmark_boileau2015" / case, case, dt_s=args.dt,
                           elements_per_cm=args.per_cm, cycles=args.cycles, time_scheme=args.scheme, walls=walls)
            wall = time.perf_counter() - t0
            for loc in res.locations:
                print(f"{walls} {case} {loc.label}: P {loc.pressure_pct:.2f} %  Q {loc.flow_pct:.2f} %, against FV "
                      f"P {loc.vs_fv_pressure_pct:.2f} %  Q {loc.vs_fv_flow_pct:.2f} %  "
                      f"(lag {res.lag_ms} ms, {wall:.0f} s)", flush=True)
                lines.append(f"| {walls} | {case} | {loc.label} | {loc.pressure_pct:.2f} | {loc.flow_pct:.2f} | "
                             f"{SVONED[case][0]} | {SVONED[case][1]} | "
                             f"{loc.fv_3d_pressure_pct:.2f} | {loc.fv_3d_flow_pct:.2f} | "
                             f"{loc.vs_fv_pressure_pct:.2f} | {loc.vs_fv_flow_pct:.2f} | {wall:.0f} |")
            plot(f"{case} ({TITLES[walls]})", res, Path(args.plots) / f"boileau_{case}_{walls}.png")
    print(f"\nsettings: {args.scheme}, dt {args.dt} s, {args.per_cm} elements/cm, {args.cycles} cycles, "
          "no stabilisation\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
