"""``rom2fmu ensemble``: one network run for many parameter sets, solved together in chunks;
per-row cap summaries as Parquet (``rom2fmu.ensemble``)."""
from __future__ import annotations

import argparse

from rom2fmu.cli.options import progress_display


def add(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "ensemble", help="many parameter sets of one network in one batched run: cap summaries per row (Parquet)",
        description="Rows from --samples (columns: parameter paths such as RCR_0.Rd, branch3_seg0.stenosis_coefficient, "
        "INFLOW.scale, RCR_*.Rd) or drawn from --vary specs (a factor of the network's value: "
        "'RCR_*.Rd=lognormal(0,0.2)', 'INFLOW.scale=uniform(0.8,1.2)').")
    p.add_argument("network", help="svZeroDSolver network (.json)")
    p.add_argument("-o", "--output", required=True,
                   help="OUT.parquet: one result table, a JSON of the design beside it; a folder (no .parquet): a "
                   "Parquet dataset, one part file per chunk written as it finishes, its record in _ensemble.json")
    p.add_argument("--samples", metavar="CSV", help="parameter sets, one a row (values in the network's units)")
    p.add_argument("--vary", action="append", metavar="SPEC", help="PATH=dist(args); repeat for several")
    p.add_argument("-n", type=int, help="rows to draw for --vary")
    p.add_argument("--design", choices=("random", "lhs", "sobol"), default="random", help="how --vary rows are drawn")
    p.add_argument("--seed", type=int, help="the same seed gives the same rows")
    p.add_argument("--waveforms", action="store_true", help="also write the last cycle's cap waveforms (.npz)")
    p.add_argument("--resume", action="store_true",
                   help="continue the run whose dataset folder -o names: its finished chunks are kept")
    add_run_options(p)


def add_run_options(p: argparse.ArgumentParser) -> None:
    """How the rows run (``ensemble`` and ``sensitivity``): cycles, chunks, where, progress."""
    p.add_argument("--cycles", type=int, help="cardiac cycles every row runs (default the network's)")
    p.add_argument("--chunk-size", type=int, default=128, help="rows solved together (default 128)")
    p.add_argument("--scheduler", default="local", metavar="ADDRESS",
                   help="where chunks run: local (default: a local Dask cluster, one worker per core, when Dask is "
                   "installed and there is more than one chunk), none (this process) or a Dask scheduler tcp://HOST:8786")
    p.add_argument("--scheduler-file", metavar="FILE", help="the scheduler file of a running Dask cluster")
    p.add_argument("--workers", type=int, help="worker processes of the local cluster (default the cores)")
    p.add_argument("--quiet", action="store_true", help="no progress display")


def run_options(args: argparse.Namespace) -> dict:
    """The ``ensemble`` keywords of ``add_run_options``' flags."""
    return {"cycles": args.cycles, "chunk_size": args.chunk_size, "workers": args.workers,
            "scheduler": None if args.scheduler_file else args.scheduler, "scheduler_file": args.scheduler_file,
            "progress": progress_display(args)}


def run(args: argparse.Namespace) -> int:
    from rom2fmu.ensemble import ensemble
    from rom2fmu.errors import InputError

    streamed = not args.output.endswith(".parquet")
    if args.resume and not streamed:
        raise InputError(f"--resume continues a dataset folder; -o {args.output} names one file (drop .parquet)")
    result = ensemble(args.network, args.samples, vary=args.vary, n=args.n, design=args.design, seed=args.seed,
                      waveforms=args.waveforms, dataset=args.output if streamed else None, resume=args.resume,
                      **run_options(args))
    paths = [args.output] if streamed else result.write(args.output)
    print(f"rom2fmu: {len(result.errors)} rows, {len(result.failed)} failed (reasons in the error column); "
          f"written to {', '.join(str(p) for p in paths)}")
    return 0
