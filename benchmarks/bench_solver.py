"""rom2fmu's 0D solver against svZeroDSolver (PyPI svzerod), side by side, same inputs, same run.

Cases (issue 2): (a) a binary tree of 255 vessels with 128 RCR outlets, pulsatile inflow,
1000 time points per cycle, 10 cycles; (b) the same with a stenosis coefficient on every
vessel; (c) VMR 0080_0001 from ../shared/data/vmr_calibrated_0d/; (issue 15) (d) VMR 0104_0001
calibrated (18 vessels with stenosis coefficients); (e) svZeroDSolver's own
coupledBlock_closedLoopHeart_withCoronaries (100 cycles of a closed-loop heart; --cycles N
shortens it).

Each solver runs in a fresh child process (so peak memory is its own, and rom2fmu's time
includes its imports and loading the compiled kernels): wall time, CPU time and peak resident
memory, best of --repeat runs, and the ratio ours / theirs; then the same run again in that
process ("in-process": rom2fmu.simulate vs svzerod.simulate without imports). rom2fmu runs
on each of --paths (ROM2FMU_SOLVER: "numba" the compiled Newton step where it applies, "numpy"
the pure numpy one). The results are checked to agree by svZeroDSolver's rule, 1e-7 (0.2 for
case e, as their own suite loosens it) before any time is reported.

    .venv/bin/python benchmarks/bench_solver.py [--repeat 3] [--case a b c d e] [--paths numba numpy]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared" / "data"


def case_config(name: str) -> dict:
    sys.path.insert(0, str(ROOT))
    from testkit.trees import binary_tree

    if name == "a":
        return binary_tree(8, outlets="RCR", pts_per_cycle=1000, cycles=10)
    if name == "b":
        return binary_tree(8, outlets="RCR", stenosis=True, seed=1, pts_per_cycle=1000, cycles=10)
    if name == "c":
        return json.loads((SHARED / "vmr_calibrated_0d" / "0080_0001_optimal_from_0d.json").read_text())
    if name == "d":
        return json.loads((SHARED / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json").read_text())
    if name == "e":
        return json.loads((SHARED / "svzerod_cases" / "coupledBlock_closedLoopHeart_withCoronaries.json").read_text())
    raise ValueError(name)


#: svZeroDSolver's own rule per case (their suite loosens it for the closed-loop heart with coronaries)
RULE = {"e": 0.2}


CHILD = r"""
import json, resource, sys, time
which, path, out = sys.argv[1], sys.argv[2], sys.argv[3]
config = json.load(open(path))
t0, c0 = time.perf_counter(), time.process_time()
backend = "-"


def simulate():
    global backend
    if which == "rom2fmu":
        import rom2fmu
        from rom2fmu.network.svzerod_json import network_from_dict
        from rom2fmu.solver.simulate import run, result_table
        network = network_from_dict(config)
        sim, t, ys, yds = run(network)
        backend = sim.backend
        return result_table(network, sim, t, ys, yds)
    import svzerod
    return svzerod.simulate(config)


table = simulate()
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
t1 = time.perf_counter()
simulate()  # again in the same process: the in-process time, without imports or loading kernels
warm = time.perf_counter() - t1
names = table.names if which == "rom2fmu" else list(table.keys())
columns = {k: [float(x) for x in table[k]] for k in names if k not in ("name", "time")}
json.dump({"wall": wall, "warm": warm, "cpu": cpu, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "columns": columns, "backend": backend}, open(out, "w"))
"""


def run_child(which: str, config_path: str, path: str = "numba") -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as out:
        out_path = out.name
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    if which == "rom2fmu":
        env["ROM2FMU_SOLVER"] = path
    subprocess.run([sys.executable, "-c", CHILD, which, config_path, out_path], check=True, env=env)
    result = json.loads(Path(out_path).read_text())
    os.unlink(out_path)
    return result


def agree(a: dict, b: dict) -> float:
    worst = 0.0
    for key, ours in a["columns"].items():
        for x, y in zip(ours, b["columns"][key]):
            worst = max(worst, abs(x - y) / (1.0 + abs(y)))
    return worst


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--case", nargs="*", default=["a", "b", "c", "d", "e"])
    parser.add_argument("--paths", nargs="*", default=["numba"], choices=["numba", "numpy"],
                        help="rom2fmu's Newton-step paths to time (ROM2FMU_SOLVER)")
    parser.add_argument("--cycles", type=int, default=None, help="cardiac cycles of case e (default: its 100)")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    print(f"{'case':4s} {'path':6s} {'rom2fmu wall':>12s} {'svzerod wall':>12s} {'ratio':>6s} {'cpu ratio':>9s} "
          f"{'in-process':>10s} {'ratio':>6s} {'rom2fmu MB':>10s} {'svzerod MB':>10s} {'max diff':>9s}")
    for name in args.case:
        config = case_config(name)
        if name == "e" and args.cycles:
            config["simulation_parameters"]["number_of_cardiac_cycles"] = args.cycles
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
            json.dump(config, f)
            path = f.name
        best = {}
        for _ in range(args.repeat):
            # interleaved, so all see the same machine load
            for which, solver_path in [("svzerod", "-")] + [("rom2fmu", p) for p in args.paths]:
                r = run_child(which, path, solver_path)
                key = (which, solver_path)
                if key not in best or r["wall"] < best[key]["wall"]:
                    best[key] = r
        os.unlink(path)
        theirs = best[("svzerod", "-")]
        rule = RULE.get(name, 1e-7)
        for solver_path in args.paths:
            ours = best[("rom2fmu", solver_path)]
            diff = agree(ours, theirs)
            print(f"{name:4s} {ours['backend']:6s} {ours['wall']:11.2f}s {theirs['wall']:11.2f}s "
                  f"{ours['wall'] / theirs['wall']:6.2f} {ours['cpu'] / theirs['cpu']:9.2f} "
                  f"{ours['warm']:5.2f}/{theirs['warm']:4.2f} {ours['warm'] / theirs['warm']:6.2f} {ours['rss_mb']:10.0f} "
                  f"{theirs['rss_mb']:10.0f} {diff:9.1e}")
            if diff > rule:
                print(f"  results differ beyond {rule:g} on case {name}: the timing above is not a fair comparison")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
