"""``rom2fmu simulate``: a 0D network (svZeroDSolver JSON) or a 1D deck (svOneDSolver)."""
from __future__ import annotations

import argparse

from rom2fmu.cli.options import progress_display


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate an svZeroDSolver JSON network (0D) or an svOneDSolver deck (1D)")
    p.add_argument("input", help="svZeroDSolver JSON network (.json) or svOneDSolver deck (.in)")
    p.add_argument("-o", "--output", required=True,
                   help="for a network: the result file by suffix, .csv (svZeroDSolver's columns and rows), .npz or "
                   ".parquet; for a deck: a folder "
                   "for svOneDSolver's .dat files and <MODEL>results.csv")
    p.add_argument("--rcr-scheme", choices=("convolution", "implicit"),
                   help="1D RCR outlets: convolution (svOneDSolver's, the default with its backward Euler) or "
                   "implicit (the capacitor pressure integrated with the time scheme)")
    p.add_argument("--force", action="store_true",
                   help="run a simulation estimated at over an hour (or, 1D, 4 GB of saved states) anyway")
    p.add_argument("--solver", choices=("auto", "numba", "numpy"), default="auto",
                   help="0D Newton step: compiled with numba (the default for networks with stenoses, valves or "
                   "chambers when numba is installed) or pure numpy; `rom2fmu info NETWORK.json` says which runs")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    if str(args.input).lower().endswith(".in"):
        from rom2fmu.oned import read_deck, solve, write_results

        result = solve(read_deck(args.input), progress=progress_display(args), rcr_scheme=args.rcr_scheme,
                       force=args.force)
        write_results(result, args.output)
        return 0
    import rom2fmu

    backend = None if args.solver == "auto" else args.solver
    rom2fmu.simulate(args.input, progress=progress_display(args), force=args.force, backend=backend).write(args.output)
    return 0
