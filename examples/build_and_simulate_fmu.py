"""Build the FMU of a 0D network and simulate it with fmpy; plot the cap pressures as PNG.

    .venv/bin/python examples/build_and_simulate_fmu.py [NETWORK.json] [-o OUTDIR]

Without a network it builds one from rom2fmu's built-in geometry (an idealized bifurcation with
a stenosis) through the whole surface pipeline, with default outlets. The FMU's input is the
inlet flow Q_in: here the network's own inflow table, repeated over three cardiac cycles and
given to fmpy with input derivatives, so the FMU is driven exactly as the solver drives the
network itself. Writes OUTDIR/<name>.fmu and OUTDIR/<name>_cap_pressures.png.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import fmpy  # noqa: E402

import rom2fmu  # noqa: E402
from rom2fmu.fmu.fmpy_host import inflow_signal, simulate  # noqa: E402
from rom2fmu.geometry.idealized import demo_surface  # noqa: E402
from rom2fmu.physics import MMHG  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("network", nargs="?", help="svZeroDSolver JSON network (default: built-in demo)")
    parser.add_argument("-o", "--outdir", default="fmu_example", help="output folder (default fmu_example)")
    parser.add_argument("--cycles", type=int, default=3, help="cardiac cycles to simulate (default 3)")
    args = parser.parse_args()

    if args.network:
        network = rom2fmu.load_network(args.network)
    else:
        network = rom2fmu.build_network(demo_surface(), default_outlets="RCR", cardiac_output_l_min=5.0)  # as rom2fmu demo
    name = Path(args.network).stem if args.network else "demo"
    outdir = Path(args.outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    fmu = rom2fmu.export_fmu(network, outdir / f"{name}.fmu", source=args.network or "rom2fmu's built-in geometry")
    print(f"built {fmu}")

    md = fmpy.read_model_description(str(fmu))
    pressures = [v.name for v in md.modelVariables if v.causality == "output" and v.name.startswith("P_")
                 and v.name != "P_in"]
    step = float(md.defaultExperiment.stepSize)
    inflow = network.boundary_condition("INFLOW")
    period = inflow.values["t"][-1] - inflow.values["t"][0]
    signal = inflow_signal(inflow.values["t"], inflow.values["Q"], args.cycles, step=step)
    result = simulate(fmu, signal, stop_time=args.cycles * period, step=step, output=pressures + ["Q_in"])

    fig, (ax_q, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax_q.plot(result["time"], result["Q_in"], color="k")
    ax_q.set_ylabel("inflow Q_in [mL/s]")
    for pname in pressures:
        ax_p.plot(result["time"], result[pname] / MMHG, label=pname)
    ax_p.set_xlabel("time [s]")
    ax_p.set_ylabel("cap pressure [mmHg]")
    ax_p.legend(fontsize="small", ncol=2)
    fig.suptitle(f"{md.modelName}: FMU simulated with fmpy ({args.cycles} cycles, step {step * 1e3:.2f} ms)")
    fig.tight_layout()
    png = outdir / f"{name}_cap_pressures.png"
    fig.savefig(png, dpi=120)
    last = result["time"] >= (args.cycles - 1) * period
    for pname in pressures:
        p = result[pname][last] / MMHG
        print(f"{pname}: {p.min():.1f} - {p.max():.1f} mmHg (last cycle)")
    print(f"plot written to {png}")


if __name__ == "__main__":
    main()
