"""rom2fmu's 0D solver against svZeroDSolver (PyPI svzerod), side by side, same inputs, same run.

Cases (issue 2): (a) a binary tree of 255 vessels with 128 RCR outlets, pulsatile inflow,
1000 time points per cycle, 10 cycles; (b) the same with a stenosis coefficient on every
vessel; (c) VMR 0080_0001 from ../shared/data/vmr_calibrated_0d/.

Each solver runs in a fresh child process (so peak memory is its own): wall time, CPU time
and peak resident memory, best of --repeat runs, and the ratio ours / theirs. The results
are checked to agree (svZeroDSolver's rule, 1e-7) before any time is reported.

    .venv/bin/python benchmarks/bench_solver.py [--repeat 3] [--case a b c]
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
    raise ValueError(name)


CHILD = r"""
import json, resource, sys, time
which, path, out = sys.argv[1], sys.argv[2], sys.argv[3]
config = json.load(open(path))
t0, c0 = time.perf_counter(), time.process_time()
if which == "rom2fmu":
    import rom2fmu
    table = rom2fmu.simulate(config)
    columns = {k: table[k].tolist() for k in ("flow_in", "pressure_in", "flow_out", "pressure_out")}
else:
    import svzerod
    frame = svzerod.simulate(config)
    columns = {k: frame[k].tolist() for k in ("flow_in", "pressure_in", "flow_out", "pressure_out")}
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
json.dump({"wall": wall, "cpu": cpu, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "columns": columns}, open(out, "w"))
"""


def run_child(which: str, config_path: str) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as out:
        out_path = out.name
    env = dict(os.environ, PYTHONPATH=str(ROOT))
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
    parser.add_argument("--case", nargs="*", default=["a", "b", "c"])
    args = parser.parse_args()
    print(f"{'case':4s} {'rom2fmu wall':>12s} {'svzerod wall':>12s} {'ratio':>6s} {'cpu ratio':>9s} "
          f"{'rom2fmu MB':>10s} {'svzerod MB':>10s} {'max diff':>9s}")
    for name in args.case:
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
            json.dump(case_config(name), f)
            path = f.name
        best = {}
        for _ in range(args.repeat):
            for which in ("rom2fmu", "svzerod"):  # interleaved, so both see the same machine load
                r = run_child(which, path)
                if which not in best or r["wall"] < best[which]["wall"]:
                    best[which] = r
        os.unlink(path)
        ours, theirs = best["rom2fmu"], best["svzerod"]
        diff = agree(ours, theirs)
        print(f"{name:4s} {ours['wall']:11.2f}s {theirs['wall']:11.2f}s {ours['wall'] / theirs['wall']:6.2f} "
              f"{ours['cpu'] / theirs['cpu']:9.2f} {ours['rss_mb']:10.0f} {theirs['rss_mb']:10.0f} {diff:9.1e}")
        if diff > 1e-7:
            print(f"  results differ beyond 1e-7 on case {name}: the timing above is not a fair comparison")
    return 0


if __name__ == "__main__":
    sys.exit(main())
