"""Which parameters drive the demo surface's cap pressures? Sobol indices of its 0D network.

    .venv/bin/python examples/sensitivity_demo.py OUTPUT_FOLDER [-n 256] [--scheduler local|none|tcp://HOST:8786]

Builds the 0D network of the built-in aorto-iliac surface (``rom2fmu demo``'s geometry, RCR
outlets tuned to 5 L/min) through the whole pipeline, then runs ``rom2fmu.ensemble.sensitivity``
on four factors: each outlet's distal resistance on its own, both outlets' capacitances by one
log-normal factor, and the inflow's amplitude. Writes OUTPUT_FOLDER/network.json and OUTPUT_FOLDER/sobol/ (indices.csv,
indices.json, sobol.png, the rows run) and prints the total-order indices of each cap's mean
and systolic (max) pressure. The same study from the command line:

    rom2fmu sensitivity OUTPUT_FOLDER/network.json --vary 'outlet_1.Rd=lognormal(0,0.2)' ... -n 256 -o DIR
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import rom2fmu
from rom2fmu.atomic import write_text_atomic
from rom2fmu.ensemble import sensitivity
from rom2fmu.geometry.idealized import demo_surface
from rom2fmu.network.svzerod_json import network_to_dict
from rom2fmu.progress import Progress

#: outlet_1's and outlet_2's distal resistances each on its own, both capacitances by one factor, the inflow's amplitude
VARY = ["outlet_1.Rd=lognormal(0,0.2)", "outlet_2.Rd=lognormal(0,0.2)", "outlet_*.C=lognormal(0,0.3)",
        "INFLOW.scale=uniform(0.9,1.1)"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path)
    parser.add_argument("-n", type=int, default=256, help="Saltelli's base samples (a power of two)")
    parser.add_argument("--cycles", type=int, default=4, help="cardiac cycles each row runs")
    parser.add_argument("--scheduler", default="local")
    args = parser.parse_args()
    network = rom2fmu.build_network(demo_surface(), default_outlets="RCR", cardiac_output_l_min=5.0)
    config = network_to_dict(network)
    args.output.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.output / "network.json", json.dumps(config, indent=1) + "\n")
    result = sensitivity(config, VARY, args.n, seed=1, cycles=args.cycles, scheduler=args.scheduler,
                         progress=Progress())
    folder = result.write(args.output / "sobol")
    print(f"{len(result.ensemble.errors)} rows, {result.ensemble.settings['rows_per_second']:.1f} rows/s; {folder}")
    names = [s.path for s in result.specs]
    print(f"{'total-order index ST':28s}" + "".join(f"{n:>24s}" for n in names))
    for output in [c for c in result.ensemble.columns if c.startswith("P_") and c.endswith(("_mean", "_max"))]:
        st = result.indices(output)["ST"]
        print(f"{output:28s}" + "".join(f"{st[n]:24.3f}" for n in names))


if __name__ == "__main__":
    main()
