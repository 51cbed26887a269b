"""Microseconds per FMU communication step, side by side with the solver's own step.

One communication step = set the inflow + doStep(1 ms) + get every output, on the built-in
demo bifurcation (3 vessels) and a 255-vessel binary tree, both with a 1 ms internal step:

- ``solver``: rom2fmu's Simulator called directly (set_input + step + read the outputs);
- ``fmpy``: the FMU through fmpy's FMU2Slave (ctypes calls from Python);
- ``C host``: the FMU through fmu_templates/c_host.c, a master with no Python of its own;
- ``svZeroDSolver``: the C++ peer (svzerod, its Python module) on the same network, per internal step (mean).

Figures are medians over the steps (the solver and fmpy interleaved step by step, so both see
the same load on a shared machine); FMU overhead = FMU - solver (targets: <= 15 us in fmpy,
<= 20 us in the C host).

    .venv/bin/python benchmarks/bench_fmu.py [--steps N] [--json results.json]
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import numpy as np

from rom2fmu.fmu.demo import demo_network, tree_network
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import open_slave
from rom2fmu.fmu.packaging import FMI_HEADERS, TEMPLATES
from rom2fmu.network.svzerod_json import network_to_dict
from rom2fmu.solver.simulator import Simulator

H = 0.001


def _outputs(fmu: Path) -> list[str]:
    md = fmpy.read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output"]


def bench_solver_and_fmpy(network, fmu: Path, steps: int, caps: list[str]) -> tuple[float, float]:
    """Median microseconds per step of the solver called directly and of the FMU through fmpy,
    interleaved step by step so that both see the same machine load."""
    sim = Simulator(network)
    sim.initialize()
    idx = np.array([i for c in caps for i in sim.bc_node(c)])
    s = open_slave(fmu)
    s.initialize()
    out_vrs = [s.vr[n] for n in _outputs(fmu)]
    in_vr = [s.vr["Q_in"]]
    f = s.fmu
    clock = time.perf_counter
    direct, through_fmpy = np.empty(steps), np.empty(steps)
    for k in range(steps):
        q = 70.0 + (k % 100)
        t0 = clock()
        sim.set_input("INFLOW", q, 0.0)
        sim.step()
        sim.y[idx].tolist()
        t1 = clock()
        f.setReal(in_vr, [q])
        f.doStep(k * H, H)
        f.getReal(out_vrs)
        through_fmpy[k] = clock() - t1
        direct[k] = t1 - t0
    s.free()
    return float(np.median(direct) * 1e6), float(np.median(through_fmpy) * 1e6)


def bench_c_host(fmu: Path, steps: int, work: Path) -> float | None:
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        return None
    exe = work / "c_host"
    if not exe.exists():
        subprocess.run([compiler, "-O2", "-o", str(exe), str(TEMPLATES / "c_host.c"), f"-I{FMI_HEADERS}", "-ldl"],
                       check=True)
    unzipped = work / fmu.stem
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzipped)
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inputs = work / "inputs.txt"
    inputs.write_text("".join(f"{70.0 + (k % 100)}\n" for k in range(steps)))
    env = {k: v for k, v in __import__("os").environ.items() if not k.startswith("PYTHON")}
    out = subprocess.run([str(exe), str(unzipped), md.coSimulation.modelIdentifier, md.guid, repr(H), str(steps),
                          str(vr["Q_in"]), str(inputs), ",".join(str(vr[n]) for n in _outputs(fmu)), "--bench"],
                         capture_output=True, text=True, check=True, env=env)
    return float(out.stdout.split()[-1])  # the median


def bench_svzerod(network, steps: int) -> float | None:
    try:
        import svzerod
    except ImportError:
        return None
    data = network_to_dict(network)
    sp = data["simulation_parameters"]
    sp.update(number_of_cardiac_cycles=max(1, steps // (sp["number_of_time_pts_per_cardiac_cycle"] - 1)),
              output_all_cycles=True, steady_initial=True)
    n = sp["number_of_cardiac_cycles"] * (sp["number_of_time_pts_per_cardiac_cycle"] - 1)
    t0 = time.perf_counter()
    svzerod.simulate(data)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="communication steps on the demo (tree: a fifth)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        work = Path(tmp)
        for label, network, steps in (("demo (3 vessels)", demo_network(points_per_cycle=1001), args.steps),
                                      ("tree (255 vessels)", tree_network(8, points_per_cycle=1001),
                                       max(50, args.steps // 5))):
            fmu = work / f"{label.split()[0]}.fmu"
            build_fmu(network, fmu)
            caps = ["INFLOW"] + [bc.name for bc in network.boundary_conditions if bc.name != "INFLOW"]
            solver_us, fmpy_us = bench_solver_and_fmpy(network, fmu, steps, caps)
            row = {"network": label, "steps": steps, "outputs": len(_outputs(fmu)), "solver_us": solver_us,
                   "fmpy_us": fmpy_us, "c_host_us": bench_c_host(fmu, steps, work),
                   "svzerod_us": bench_svzerod(network, steps)}
            rows.append(row)
            print(f"{label}: {row['outputs']} outputs, {steps} steps", file=sys.stderr)
    print(f"{'network':<20} {'outputs':>7} {'solver':>9} {'fmpy':>9} {'C host':>9} {'fmpy-solver':>12} "
          f"{'C-solver':>9} {'svZeroD':>9}   (us per 1 ms communication step)")
    for r in rows:
        c = r["c_host_us"]
        sv = r["svzerod_us"]
        print(f"{r['network']:<20} {r['outputs']:>7} {r['solver_us']:>9.1f} {r['fmpy_us']:>9.1f} "
              f"{c if c is not None else float('nan'):>9.1f} {r['fmpy_us'] - r['solver_us']:>12.1f} "
              f"{(c - r['solver_us']) if c is not None else float('nan'):>9.1f} "
              f"{sv if sv is not None else float('nan'):>9.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
