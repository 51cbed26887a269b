"""``rom2fmu sensitivity``: Sobol first- and total-order indices of every cap summary to the
factors of ``--vary`` specs, from Saltelli's design run as one ensemble (``rom2fmu.ensemble.sensitivity``)."""
from __future__ import annotations

import argparse

from rom2fmu.cli.ensemble import add_run_options, run_options


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sensitivity", help="Sobol sensitivity indices of the cap summaries (SALib): a table and a bar chart",
        description="Draws Saltelli's design for the --vary specs (each a factor of the network's value, e.g. "
        "'RCR_*.Rd=lognormal(0,0.2)'), runs its n (specs + 2) rows as one ensemble and writes, in the folder -o, "
        "indices.csv / indices.json (S1, ST and their confidence half-widths per cap summary and spec), "
        "sobol.png and the rows run (ensemble.parquet).")
    p.add_argument("network", help="svZeroDSolver network (.json)")
    p.add_argument("-o", "--output", required=True, help="folder to write (written as a whole)")
    p.add_argument("--vary", action="append", required=True, metavar="SPEC", help="PATH=dist(args); at least two")
    p.add_argument("-n", type=int, default=256, help="Saltelli's base samples, a power of two (default 256)")
    p.add_argument("--seed", type=int, help="the same seed gives the same design and intervals")
    p.add_argument("--conf-level", type=float, default=0.95, help="of the bootstrap intervals (default 0.95)")
    p.add_argument("--plot", action="append", metavar="PATTERN",
                   help="outputs the chart draws, e.g. 'P_*_mean' (the default) or 'P_RCR_0_*'; repeat for several")
    add_run_options(p)


def run(args: argparse.Namespace) -> int:
    from rom2fmu.ensemble import sensitivity

    result = sensitivity(args.network, args.vary, args.n, seed=args.seed, conf_level=args.conf_level,
                         **run_options(args))
    folder = result.write(args.output, plot_outputs=args.plot)
    varying = len(result.table["output"].unique()) - len(result.constant)
    print(f"rom2fmu: Sobol indices of {varying} outputs to {len(result.specs)} factors from "
          f"{len(result.ensemble.errors)} rows; written to {folder}")
    return 0
