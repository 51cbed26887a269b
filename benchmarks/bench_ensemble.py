"""Ensembles side by side (issue 18): rows per second per core of

  (a) rom2fmu's batched solver (``rom2fmu.ensemble``: where the network allows, a chunk's rows
      stepped side by side by the compiled kernel, each row its own compiled Newton step,
      ``ensemble/compiled_rows.py``; else a chunk of rows as one network of copies),
  (a') the copies path forced (ROM2FMU_SOLVER=numpy), for comparison,
  (b) svzerod's Python ``Solver``, one per row (built from the row's network) and run,
  (b') the same ``Solver`` created once and reused, one run per row (parameters set with
      ``update_block_params``): svzerod 3.2's second ``run`` does not restart from the initial
      state, so its rows after the first differ from a fresh run; timed, its error printed, not checked,
  (c) rom2fmu one ``simulate`` per row,

in one process and one thread each (BLAS limited to 1 thread), on VMR 0104_0001
(../shared/data/vmr_calibrated_0d/), the demo surface's network (built through the whole
pipeline) and a 255-vessel binary tree. The rows are a Latin hypercube of every RCR's Rd and C
(log-normal factors, sigma 0.2). Before any time is reported, the rows (b) and (c) ran are
checked against the same rows of (a) by svZeroDSolver's rule, |y - y_ref| <= 1e-7 (1 + |y_ref|),
on every cap summary. Rates are per wall second and per CPU second of this process (the machine
may be shared: the load is printed).

    .venv/bin/python benchmarks/bench_ensemble.py [--case vmr demo tree] [--rows 128] [--peer-rows 16]
        [--single-rows 2] [--cycles 2] [--chunk 128]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT))

import rom2fmu  # noqa: E402
import rom2fmu.ensemble as ens  # noqa: E402
from rom2fmu.ensemble.batch import row_network  # noqa: E402
from rom2fmu.ensemble.summaries import summaries_of_table  # noqa: E402
from rom2fmu.network.svzerod_json import network_to_dict  # noqa: E402
from rom2fmu.pipeline import as_network  # noqa: E402

RULE = 1e-7
CASES = ("vmr", "demo", "tree")


def case_network(name: str, cycles: int):
    """The case's network with ``cycles`` cardiac cycles and no cycle-to-cycle stopping."""
    if name == "vmr":
        config = json.loads((SHARED / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json").read_text())
    elif name == "demo":
        from rom2fmu.geometry.idealized import demo_surface

        config = network_to_dict(rom2fmu.build_network(demo_surface(), default_outlets="RCR", cardiac_output_l_min=5.0))
    elif name == "tree":
        from testkit.trees import binary_tree

        config = binary_tree(8, outlets="RCR", pts_per_cycle=1000, cycles=cycles)
    else:
        raise ValueError(name)
    config["simulation_parameters"].update(number_of_cardiac_cycles=cycles, use_cycle_to_cycle_error=False)
    return as_network(config)


class Clock:
    """Wall and CPU seconds of this process over a ``with`` block."""

    def __enter__(self):
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall, self.cpu = time.perf_counter() - self.wall, time.process_time() - self.cpu


def worst(reference: dict[str, float], columns: list[str], row: np.ndarray) -> float:
    got = dict(zip(columns, row))
    return max(abs(got[k] - v) / (1.0 + abs(v)) for k, v in reference.items())


def svzerod_rows(net, samples, rows: range, reuse: bool):
    """(summaries per row, clock) of svzerod: one ``Solver`` per row (its network with the row's
    values), or with ``reuse`` one ``Solver`` whose RCR parameters are set per row."""
    import svzerod

    rcrs = {b.name: b for b in net.boundary_conditions if b.type == "RCR"}
    out = []
    with Clock() as clock:
        solver = svzerod.Solver(network_to_dict(net)) if reuse else None
        for i in rows:
            row = samples.row(i)
            if reuse:
                for name, bc in rcrs.items():
                    v = {**bc.values, **{ref.key: x for ref, x in row.items() if ref.block == name}}
                    solver.update_block_params(name, [v["Rp"], v["C"], v["Rd"], v.get("Pd", 0.0)])  # svZeroDSolver's order
            else:
                solver = svzerod.Solver(network_to_dict(row_network(net, row)))
            solver.run()
            out.append(summaries_of_table(net, solver.get_full_result()))
    return out, clock


def run_case(name: str, args) -> dict:
    net = case_network(name, args.cycles)
    specs = [f"{b.name}.{key}=lognormal(0,0.2)" for b in net.boundary_conditions if b.type == "RCR" for key in ("Rd", "C")]
    design = ens.make_design(net, specs, n=args.rows, kind="lhs", seed=1)
    with Clock() as a:
        batched = ens.ensemble(net, design, chunk_size=args.chunk)
    assert not batched.failed, batched.errors
    os.environ["ROM2FMU_SOLVER"] = "numpy"
    try:
        with Clock() as ac:
            copies = ens.ensemble(net, design, chunk_size=args.chunk)
    finally:
        del os.environ["ROM2FMU_SOLVER"]
    err_copies = float(np.max(np.abs(copies.summaries - batched.summaries) / (1.0 + np.abs(copies.summaries))))
    samples = batched.samples
    peer, b = svzerod_rows(net, samples, range(args.peer_rows), reuse=False)
    err_b = max(worst(ref, batched.columns, batched.summaries[i]) for i, ref in enumerate(peer))
    reused, r = svzerod_rows(net, samples, range(args.peer_rows), reuse=True)
    err_r = max(worst(ref, batched.columns, batched.summaries[i]) for i, ref in enumerate(reused))
    singles = []
    with Clock() as c:
        for i in range(args.single_rows):
            singles.append(summaries_of_table(net, rom2fmu.simulate(row_network(net, samples.row(i)))))
    err_c = max(worst(ref, batched.columns, batched.summaries[i]) for i, ref in enumerate(singles))
    assert err_b <= RULE and err_c <= RULE, (err_b, err_c)
    rate = {"a": (args.rows / a.wall, args.rows / a.cpu), "ac": (args.rows / ac.wall, args.rows / ac.cpu),
            "b": (args.peer_rows / b.wall, args.peer_rows / b.cpu),
            "c": (args.single_rows / c.wall, args.single_rows / c.cpu),
            "r": (args.peer_rows / r.wall, args.peer_rows / r.cpu)}
    return {"case": name, "vessels": len(net.vessels), "caps": len(batched.cap_names),
            "pts": net.simulation_parameters.number_of_time_pts_per_cardiac_cycle, "cycles": args.cycles,
            "rows": (args.rows, args.peer_rows, args.single_rows), "rate": rate, "err_b": err_b, "err_c": err_c, "err_r": err_r,
            "err_copies": err_copies,
            "chunk": batched.settings["rows_per_chunk"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--case", nargs="+", choices=CASES, default=list(CASES))
    parser.add_argument("--rows", type=int, default=128, help="rows of the batched run (a)")
    parser.add_argument("--peer-rows", type=int, default=16, help="rows svzerod runs one by one (b)")
    parser.add_argument("--single-rows", type=int, default=2, help="rows rom2fmu simulates one by one (c)")
    parser.add_argument("--cycles", type=int, default=2)
    parser.add_argument("--chunk", type=int, default=128, help="rows per chunk of (a)")
    args = parser.parse_args()
    from threadpoolctl import threadpool_limits

    print(f"load before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"({os.cpu_count()} cores)")
    with threadpool_limits(1):
        results = [run_case(name, args) for name in args.case]
    print(f"load after:  {os.getloadavg()[0]:.2f}")
    print("rows per second (wall | CPU of this process); (b') is svzerod's reused Solver, not checked (see its error)")
    print(f"{'case':6} {'vessels':>7} {'caps':>4} {'pts':>5} {'chunk':>5} | {'(a)':>13} {'(a\')':>13} {'(b)':>13} "
          f"{'(b\')':>13} {'(c)':>13} | (a)/(b) wall cpu | (a')/(b) cpu | (a)/(b') cpu | (a)/(c) cpu | "
          "max err b, c, b', a'")
    for res in results:
        rate = res["rate"]
        cells = " ".join(f"{rate[k][0]:6.2f}|{rate[k][1]:6.2f}" for k in ("a", "ac", "b", "r", "c"))
        print(f"{res['case']:6} {res['vessels']:7d} {res['caps']:4d} {res['pts']:5d} {res['chunk']:5d} | {cells} | "
              f"{rate['a'][0] / rate['b'][0]:8.1f} {rate['a'][1] / rate['b'][1]:5.1f} | "
              f"{rate['ac'][1] / rate['b'][1]:12.1f} | {rate['a'][1] / rate['r'][1]:12.1f} | "
              f"{rate['a'][1] / rate['c'][1]:11.1f} | {res['err_b']:.1e}, {res['err_c']:.1e}, {res['err_r']:.1e}, "
              f"{res['err_copies']:.1e}")
    print(f"rows (a, b, c): {results[0]['rows']}; {args.cycles} cycles after the steady start; agreement: 1e-7 rule")


if __name__ == "__main__":
    main()
