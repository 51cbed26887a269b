"""Surface -> 0D and surface -> 1D through the whole pipeline, against the 3D FSI solution of
the Boileau et al. 2015 benchmark (cca, uta, ibif).

    .venv/bin/python benchmarks/bench_fidelity_3d.py [--json OUT.json] [--cases cca uta ibif]
        [--plots docs/validation] [--dt 5e-4] [--per-cm 10] [--cycles 10]

For each case (``testkit.fidelity``): the surface generated from the openBF file's lengths and
the benchmark's radii, written as VTP + .mdl; its boundary conditions converted from the openBF
file (``rom2fmu convert-bc``); the walls as ``material="small_displacement"`` with the
benchmark's Eh/r per vessel; probes at the 3D series' locations; then ``build_network`` +
``simulate`` (0D) and ``build_oned`` + ``solve`` (1D), and, beside them, the 1D model built
from the parameters (``testkit.boileau.run_case``, small-displacement walls). Every model
is compared with the 3D series at every location with the paper's average errors (P: mean
|dP| / mean P3D, Q: mean |dQ| / (max - min) Q3D) and the benchmark's RMS errors
(docs/oned.md). Writes ``OUT.json`` (``{case: {"0d": {"P", "Q", "P_rms", "Q_rms"}, "1d": ...,
"1d_from_parameters": ...}}``, ibif one such entry per location) and one PNG per case.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root

ROOT = Path(__file__).resolve().parents[1]
MODELS = {"0d": ("0D from surface", "C0-"), "1d": ("1D from surface", "C3--"),
          "1d_from_parameters": ("1D from parameters", "C2:"),
          "0d_point": ("0D, point junctions", "C9-."),
          "1d_point": ("1D, point junctions", "C1-.")}


def plot(case: str, result, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    locs = result.locations
    fig, axes = plt.subplots(2, len(locs), figsize=(4.4 * len(locs), 6), squeeze=False)
    for k, loc in enumerate(locs):
        ax_p, ax_q = axes[0, k], axes[1, k]
        ax_p.plot(loc.time_s, loc.p_3d_kpa, "k-", lw=2, label="3D FSI (Boileau 2015)")
        ax_q.plot(loc.time_s, loc.q_3d_ml_s, "k-", lw=2)
        for key, (label, style) in MODELS.items():
            if key not in loc.series:
                continue
            s = loc.series[key]
            ax_p.plot(loc.time_s, s.p_kpa, style, label=label)
            ax_q.plot(loc.time_s, s.q_ml_s, style)
        e = {key: s.errors for key, s in loc.series.items()}
        ax_p.set_title(f"{case} {loc.label}: P / Q avg error %\n0D {e['0d']['P']:.2f} / {e['0d']['Q']:.2f}, "
                       f"1D {e['1d']['P']:.2f} / {e['1d']['Q']:.2f}, params {e['1d_from_parameters']['P']:.2f} / "
                       f"{e['1d_from_parameters']['Q']:.2f}"
                       + (f"\npoint junctions: 0D {e['0d_point']['P']:.2f} / {e['0d_point']['Q']:.2f}, "
                          f"1D {e['1d_point']['P']:.2f} / {e['1d_point']['Q']:.2f}" if "1d_point" in e else ""),
                       fontsize=9)
        ax_p.set_ylabel("pressure [kPa]")
        ax_q.set_ylabel("flow [mL/s]")
        ax_q.set_xlabel("time in cycle [s]")
        ax_p.grid(alpha=0.3)
        ax_q.grid(alpha=0.3)
    axes[0, -1].legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    from testkit.boileau import SVONED_ERRORS_PCT
    from testkit.fidelity import run_fidelity

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"), help="the shared data folder")
    ap.add_argument("--cases", nargs="*", default=["cca", "uta", "ibif"])
    ap.add_argument("--json", metavar="OUT.json", help="write the figures as JSON")
    ap.add_argument("--plots", default=str(ROOT / "docs" / "validation"), help="folder for the PNG plots")
    ap.add_argument("--work", default=None, help="folder for the surfaces, BC files and models (default: a temporary one)")
    ap.add_argument("--dt", type=float, default=5e-4, help="1D time step [s] (default 5e-4)")
    ap.add_argument("--per-cm", type=float, default=10.0, help="1D elements per cm (default 10)")
    ap.add_argument("--cycles", type=int, default=10, help="1D cardiac cycles (default 10; 0D runs 30)")
    args = ap.parse_args()
    import tempfile

    out: dict = {}
    head = ("| case | location | 0D P % | 0D Q % | 1D P % | 1D Q % | 1D params P % | 1D params Q % "
            "| 0D point junctions P % | 0D point junctions Q % | 1D point junctions P % | 1D point junctions Q % |")
    lines = [head + " svOneDSolver P % (RMS) | svOneDSolver Q % (RMS) |", "|---" * 14 + "|"]
    rms = [head, "|---" * 12 + "|"]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.work or tmp)
        for case in args.cases:
            t0 = time.perf_counter()
            res = run_fidelity(Path(args.data) / "oned_benchmark_boileau2015" / case, case, work / case,
                               dt_s=args.dt, elements_per_cm=args.per_cm, cycles=args.cycles)
            print(f"{case}: {time.perf_counter() - t0:.0f} s; probes {res.probes}; lag {res.lag_ms} ms", flush=True)
            entry = {}
            for loc in res.locations:
                e = {key: s.errors for key, s in loc.series.items()}
                entry[loc.label] = e
                print(f"  {loc.label}: " + "; ".join(f"{k} P {v['P']:.2f} Q {v['Q']:.2f} (RMS {v['P_rms']:.2f} / "
                                                      f"{v['Q_rms']:.2f})" for k, v in e.items()), flush=True)
                sv = SVONED_ERRORS_PCT[case]
                lines.append(f"| {case} | {loc.label} | " + " | ".join(
                    f"{e[k]['P']:.2f} | {e[k]['Q']:.2f}" if k in e else "- | -" for k in MODELS)
                    + f" | {sv[0]} | {sv[1]} |")
                rms.append(f"| {case} | {loc.label} | " + " | ".join(
                    f"{e[k]['P_rms']:.2f} | {e[k]['Q_rms']:.2f}" if k in e else "- | -" for k in MODELS) + " |")
            out[case] = entry if len(entry) > 1 else next(iter(entry.values()))
            plot(case, res, Path(args.plots) / f"fidelity_{case}.png")
    print("\npaper's average errors (svOneDSolver: the benchmark's RMS metric)\n" + "\n".join(lines))
    print("\nthe benchmark's RMS errors\n" + "\n".join(rms))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
