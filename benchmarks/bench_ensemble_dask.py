"""An ensemble's chunks on Dask (issue 18): scaling from 1 to 2 local workers, and the overhead per chunk.

  scaling:  the same rows (a 31-vessel tree, RCR outlets, LHS of the Rd and the inflow) in chunks run (i) in
            this process, (ii) on a LocalCluster of 1 worker process, (iii) of 2; the clusters are
            started and warmed (each worker imports rom2fmu and runs one chunk) before the clock,
            so the figure is the steady rate; speed-up = wall (ii) / wall (iii).
  overhead: chunks of one row of a 1-vessel network with 2 time points, on a 1-worker cluster
            against in this process: (Dask wall - here wall) / chunks, what Dask adds per task
            (submission, pickling the network and rows, the result back, as_completed).

The results of (i), (ii), (iii) are checked equal to 1e-12 before any time is printed. The
machine may be shared: the load is printed, and how much two CPU-bound processes do together
against one (2 workers cannot beat 1 by more than that).

    .venv/bin/python benchmarks/bench_ensemble_dask.py [--rows 2048] [--chunk 64] [--depth 5] [--overhead-chunks 200]

The default is 2,048 rows (about 4 s of one core): at 512 rows the whole run took 1 s, less
than a study a cluster is for, and a cluster's start and last chunk weighed in the ratio.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import rom2fmu.ensemble as ens  # noqa: E402
from rom2fmu.ensemble.cluster import local_cluster  # noqa: E402
from rom2fmu.pipeline import as_network  # noqa: E402
from testkit.trees import binary_tree  # noqa: E402


def timed(fn):
    start = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - start


def _burn(_: int = 0) -> float:
    """Seconds of a fixed pure-Python loop (the machine's parallelism check)."""
    start = time.perf_counter()
    total = 0
    for i in range(10_000_000):
        total += i
    return time.perf_counter() - start


def free_cores() -> float:
    """How much more two CPU-bound processes do together than one alone (2.0 on two free
    cores): what 2 workers can gain over 1 at best, at this moment of a shared machine."""
    import multiprocessing  # noqa: PLC0415

    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pool.map(_burn, range(2))  # started
        alone = pool.apply(_burn)
        start = time.perf_counter()
        pool.map(_burn, range(2))
        together = time.perf_counter() - start
    return 2.0 * alone / together


def tiny() -> dict:
    return {"simulation_parameters": {"number_of_cardiac_cycles": 1, "number_of_time_pts_per_cardiac_cycle": 2},
            "boundary_conditions": [{"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"Q": [1.0, 1.0], "t": [0, 1]}},
                                    {"bc_name": "OUT", "bc_type": "RESISTANCE", "bc_values": {"R": 100.0, "Pd": 0.0}}],
            "vessels": [{"vessel_id": 0, "vessel_name": "V0", "vessel_length": 1.0, "zero_d_element_type": "BloodVessel",
                         "zero_d_element_values": {"R_poiseuille": 10.0, "C": 1e-4, "L": 1.0},
                         "boundary_conditions": {"inlet": "INFLOW", "outlet": "OUT"}}],
            "junctions": []}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rows", type=int, default=2048)
    parser.add_argument("--chunk", type=int, default=64)
    parser.add_argument("--depth", type=int, default=5, help="binary tree depth (2^depth - 1 vessels)")
    parser.add_argument("--pts", type=int, default=200)
    parser.add_argument("--overhead-chunks", type=int, default=200)
    args = parser.parse_args()

    print(f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    net = as_network(binary_tree(args.depth, outlets="RCR", pts_per_cycle=args.pts, cycles=2))
    design = ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=args.rows, kind="lhs",
                             seed=1)
    here, t_here = timed(lambda: ens.ensemble(net, design, chunk_size=args.chunk))
    walls, results = {}, {}
    for workers in (1, 2):
        with local_cluster(workers) as client:  # as `rom2fmu ensemble --scheduler local` makes it
            warm = ens.make_design(net, ["INFLOW.scale=uniform(0.8,1.2)"], n=workers * args.chunk, seed=2)
            ens.ensemble(net, warm, chunk_size=args.chunk, executor=client)
            results[workers], walls[workers] = timed(lambda c=client: ens.ensemble(net, design, chunk_size=args.chunk,
                                                                                   executor=c))
            if workers == 1:
                table = pd.DataFrame({"V0.R_poiseuille": np.linspace(5.0, 15.0, args.overhead_chunks)})
                ens.ensemble(tiny(), table.iloc[:4], chunk_size=1, executor=client)  # warm
                _, t_dask = timed(lambda c=client, t=table: ens.ensemble(tiny(), t, chunk_size=1, executor=c))
                _, t_local = timed(lambda t=table: ens.ensemble(tiny(), t, chunk_size=1))
    for workers, res in results.items():
        err = np.max(np.abs(res.summaries - here.summaries) / (1.0 + np.abs(here.summaries)))
        assert err <= 1e-12, (workers, err)
    print(f"load after:  {os.getloadavg()[0]:.2f}")
    chunks = -(-args.rows // args.chunk)
    print(f"{len(net.vessels)}-vessel tree, {args.pts} points/cycle, 2 cycles, {args.rows} rows in {chunks} chunks of "
          f"{args.chunk}; results of all three equal to 1e-12")
    print(f"{'where':22} {'wall s':>8} {'rows/s':>8}")
    for label, wall in (("this process", t_here), ("Dask, 1 worker", walls[1]), ("Dask, 2 workers", walls[2])):
        print(f"{label:22} {wall:8.2f} {args.rows / wall:8.1f}")
    print(f"speed-up 2 workers / 1 worker: {walls[1] / walls[2]:.2f}x; two CPU-bound processes against one, "
          f"just after: {free_cores():.2f}x (the most 2 workers can give here)")
    print(f"overhead per chunk (1-row chunks of a 1-vessel network, {args.overhead_chunks} chunks): "
          f"{1e3 * (t_dask - t_local) / args.overhead_chunks:.1f} ms (Dask {1e3 * t_dask / args.overhead_chunks:.1f} ms, "
          f"here {1e3 * t_local / args.overhead_chunks:.1f} ms a chunk)")


if __name__ == "__main__":
    main()
