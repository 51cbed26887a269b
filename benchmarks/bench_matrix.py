"""Issue 15's whole table: rom2fmu against svZeroDSolver on every network the issue names, side by
side in one run, both as a user runs it and in-process.

Cases: the svZeroDSolver test cases that take svZeroDSolver more than 1 s and its closed-loop
heart cases (../shared/data/svzerod_cases/), the three calibrated VMR networks, VMR 0075_1001,
a 255-vessel RCR tree with and without stenoses (``testkit.trees.binary_tree``), the demo
surface's network (built through the whole pipeline before any clock starts) and the
whole-circulation heart closing VMR 0080_0001 (``circulation_network``, as ``rom2fmu couple``
merges them; two beats).

For each case, interleaved, best of --repeat:

- **command line**: ``rom2fmu simulate NET.json -o r.csv`` against ``svzerodsolver NET.json r.csv``,
  each a fresh process until its CSV is on disk; the two CSVs must agree by svZeroDSolver's
  rule, |y - y_ref| <= tol (1 + |y_ref|) with tol 1e-7 (0.2 for the case their suite loosens),
  on every value, with the same header and row names, before a time is printed;
- **in-process**: ``rom2fmu.solver.simulate.run`` against ``svzerod.simulate``, the second run in
  one child process each (``bench_solver.run_child``: no imports, no kernel loading, no output).

    .venv/bin/python benchmarks/bench_matrix.py [--repeat 3] [--case NAME]... [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_cli import _timed  # noqa: E402
from bench_solver import RULE, run_child  # noqa: E402

SVZEROD_CASES = ("chamber_elastance_inductor", "piecewise_Chamber_and_Valve", "closedLoopHeart_singleVessel",
                 "closedLoopHeart_withCoronaries", "coupledBlock_closedLoopHeart_singleVessel",
                 "coupledBlock_closedLoopHeart_withCoronaries")
VMR = {"vmr0080": "vmr_calibrated_0d/0080_0001_optimal_from_0d.json",
       "vmr0104": "vmr_calibrated_0d/0104_0001_optimal_from_0d.json",
       "vmr0140": "vmr_calibrated_0d/0140_2001_optimal_from_0d.json",
       "vmr0075": "vmr_0075_1001/0075_1001_standard_0d.json"}
#: the whole-circulation heart closing a patient network (as ``rom2fmu couple`` merges them)
LOOPS = {"loop_vmr0080": "vmr0080"}
CASES = (*VMR, "tree255", "tree255_stenosed", "demo", *SVZEROD_CASES, *LOOPS)
#: the rule's tolerance where svZeroDSolver's suite loosens it (bench_solver's case e)
LOOSE = {"coupledBlock_closedLoopHeart_withCoronaries": RULE["e"]}


def case_config(name: str) -> dict:
    """The svZeroDSolver JSON of case ``name``."""
    if name in VMR:
        return json.loads((SHARED / VMR[name]).read_text())
    if name.startswith("tree255"):
        from testkit.trees import binary_tree

        return binary_tree(8, outlets="RCR", stenosis=name.endswith("stenosed"), seed=1)
    if name in LOOPS:  # two beats: 1,600 steps of exact Newton on 1,162 unknowns
        from rom2fmu.closed_loop.circulation import circulation_network
        from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict

        config = network_to_dict(circulation_network(network_from_dict(case_config(LOOPS[name]))))
        config["simulation_parameters"]["number_of_cardiac_cycles"] = 2
        return config
    if name == "demo":
        import rom2fmu
        from rom2fmu.geometry.idealized import demo_surface
        from rom2fmu.network.svzerod_json import network_to_dict

        return network_to_dict(rom2fmu.build_network(demo_surface(), default_outlets="RCR", cardiac_output_l_min=5.0))
    return json.loads((SHARED / "svzerod_cases" / f"{name}.json").read_text())


def csv_agreement(ours: Path, theirs: Path) -> float:
    """The largest |y - y_ref| / (1 + |y_ref|) over the value columns; raises when the tables'
    header or row names differ."""
    a, b = pd.read_csv(ours), pd.read_csv(theirs)
    if list(a.columns) != list(b.columns) or len(a) != len(b) or not (a["name"] == b["name"]).all():
        raise SystemExit(f"{ours} and {theirs}: different columns or rows")
    cols = [c for c in a.columns if c not in ("name", "time")]
    x, y = a[cols].to_numpy(dtype=float), b[cols].to_numpy(dtype=float)
    return float(np.max(np.abs(x - y) / (1.0 + np.abs(y)), initial=0.0))


def measure(name: str, repeat: int, tmp: Path) -> dict:
    """Best command-line and in-process times of both solvers on case ``name``."""
    net = tmp / f"{name}.json"
    net.write_text(json.dumps(case_config(name)))
    peer = shutil.which("svzerodsolver") or str(Path(sys.executable).with_name("svzerodsolver"))
    commands = {"svzerod": [peer, str(net), str(tmp / "peer.csv")],
                "rom2fmu": [sys.executable, "-m", "rom2fmu.cli", "simulate", str(net), "--quiet", "-o",
                            str(tmp / "ours.csv")]}
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cli = {k: float("inf") for k in commands}
    warm = {k: float("inf") for k in commands}
    backend = "-"
    for _ in range(repeat):
        for which, cmd in commands.items():  # interleaved: both see the same load
            cli[which] = min(cli[which], _timed(cmd, tmp, env))
            child = run_child(which, str(net), path="")  # "": the default choice, as the user gets it
            warm[which] = min(warm[which], child["warm"])
            backend = child["backend"] if which == "rom2fmu" else backend
    tol = LOOSE.get(name, 1e-7)
    diff = csv_agreement(tmp / "ours.csv", tmp / "peer.csv")
    if diff > tol:
        raise SystemExit(f"{name}: the CSVs differ by {diff:.3g} > {tol:g} (svZeroDSolver's rule): no timing")
    return {"case": name, "backend": backend, "cli": cli, "in_process": warm, "agreement": diff, "rule": tol,
            "cli_ratio": cli["rom2fmu"] / cli["svzerod"], "in_process_ratio": warm["rom2fmu"] / warm["svzerod"]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--case", action="append", choices=CASES, help="a case to run (repeatable; default: all)")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        results = [measure(name, args.repeat, Path(tmp)) for name in args.case or CASES]
    load_after = os.getloadavg()[0]
    print(f"load {load_before:.1f} -> {load_after:.1f} on {os.cpu_count()} cores; best of {args.repeat}, wall time")
    print("| case | path | CLI rom2fmu / svzerodsolver [s] | CLI ratio | in-process [s] | in-process ratio | agreement |")
    print("|---|---|---|---|---|---|---|")
    for r in results:
        print(f"| {r['case']} | {r['backend']} | {r['cli']['rom2fmu']:.2f} / {r['cli']['svzerod']:.2f} | "
              f"**{r['cli_ratio']:.2f}** | {r['in_process']['rom2fmu']:.2f} / {r['in_process']['svzerod']:.2f} | "
              f"**{r['in_process_ratio']:.2f}** | {r['agreement']:.1e} |")
    if args.json:
        args.json.write_text(json.dumps({"load": [load_before, load_after], "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
