"""Microseconds per FMU communication step, side by side with the solver's own step.

One communication step = set the inflow + doStep(1 ms) + get every output, on the built-in
demo bifurcation (3 vessels) and a 255-vessel binary tree, both with a 1 ms internal step:

- ``solver``: rom2fmu's Simulator called directly (set_input + step + read the outputs);
- ``fmpy``: the FMU through fmpy's FMU2Slave methods (setReal, doStep, getReal);
- ``fmpy raw``: the same FMU functions through fmpy's ctypes bindings with preallocated arrays;
- ``C host``: the FMU through fmu_templates/c_host.c, a master with no Python of its own;
- ``svZeroDSolver``: the C++ peer (svzerod, its Python module) on the same network, per internal step (mean).

Figures are medians over the steps (solver and fmpy paths in turns of 50 steps, so they see the
same load on a shared machine with warm caches), the best of ``--repeat`` runs; FMU overhead = FMU - solver
(targets: <= 15 us in fmpy, <= 20 us in the C host). The C host runs in its own process, so its
overhead compares medians taken at different moments: expect a few microseconds of noise.

    .venv/bin/python benchmarks/bench_fmu.py [--steps N] [--json results.json]
    .venv/bin/python benchmarks/bench_fmu.py --callgrind   # instruction counts, load-independent

``--callgrind`` counts instructions per communication step with valgrind (difference of a
100- and an 1100-step run, so start-up cancels; runs still differ by some 10 million
instructions, i.e. about 10,000 per step) for the demo network and the tree: solver loop,
fmpy loop, C host. Counts do not depend on what else the machine runs; the FMU's overhead is the
difference to the solver's count, converted to time with the solver's measured rate.
"""
from __future__ import annotations

import argparse
import ctypes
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
#: --callgrind runs these many steps; the per-step count is the difference over the difference
CALLGRIND_STEPS = (100, 1100)


def _outputs(fmu: Path) -> list[str]:
    md = fmpy.read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output"]


def bench_solver_and_fmpy(network, fmu: Path, steps: int, caps: list[str]) -> tuple[float, float, float]:
    """Median microseconds per step of the solver called directly, of the FMU through fmpy's
    FMU2Slave methods, and through fmpy's raw fmi2 functions with preallocated ctypes arrays,
    in turns of 50 steps each, so that all three see the same machine load."""
    sim = Simulator(network)
    sim.initialize()
    idx = np.array([i for c in caps for i in sim.bc_node(c)])
    slaves = [open_slave(fmu, instance_name=name) for name in ("wrapped", "raw")]
    for s in slaves:
        s.initialize()
    out_vrs = [slaves[0].vr[n] for n in _outputs(fmu)]
    in_vr = [slaves[0].vr["Q_in"]]
    f, raw = slaves[0].fmu, slaves[1].fmu
    c_in, c_out = (ctypes.c_uint * 1)(*in_vr), (ctypes.c_uint * len(out_vrs))(*out_vrs)
    c_val, c_res = (ctypes.c_double * 1)(), (ctypes.c_double * len(out_vrs))()
    set_real, do_step, get_real, comp = raw.fmi2SetReal, raw.fmi2DoStep, raw.fmi2GetReal, raw.component
    n_out = len(out_vrs)
    clock = time.perf_counter
    times = np.empty((3, steps))
    block = 50  # steps per path in turn: caches stay warm within a block, load is shared
    for start in range(0, steps, block):
        ks = range(start, min(steps, start + block))
        for k in ks:
            t0 = clock()
            sim.set_input("INFLOW", 70.0 + (k % 100), 0.0)
            sim.step()
            sim.y[idx].tolist()
            times[0, k] = clock() - t0
        for k in ks:
            t0 = clock()
            f.setReal(in_vr, [70.0 + (k % 100)])
            f.doStep(k * H, H)
            f.getReal(out_vrs)
            times[1, k] = clock() - t0
        for k in ks:
            t0 = clock()
            c_val[0] = 70.0 + (k % 100)
            set_real(comp, c_in, 1, c_val)
            do_step(comp, k * H, H, 1)
            get_real(comp, c_out, n_out, c_res)
            list(c_res)
            times[2, k] = clock() - t0
    for s in slaves:
        s.free()
    solver, wrapped, direct = np.median(times, axis=1) * 1e6
    return float(solver), float(wrapped), float(direct)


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


NETWORKS = {"demo": lambda: demo_network(points_per_cycle=1001), "tree": lambda: tree_network(8, points_per_cycle=1001)}


def _loop(mode: str, fmu: Path, steps: int) -> None:
    """One plain loop for ``--callgrind``: the solver directly, or the FMU through fmpy."""
    if mode == "solver":
        network = NETWORKS[fmu.stem]()
        sim = Simulator(network)
        sim.initialize()
        caps = ["INFLOW"] + [bc.name for bc in network.boundary_conditions if bc.name != "INFLOW"]
        idx = np.array([i for c in caps for i in sim.bc_node(c)])
        for k in range(steps):
            sim.set_input("INFLOW", 70.0 + (k % 100), 0.0)
            sim.step()
            sim.y[idx].tolist()
        return
    s = open_slave(fmu)
    s.initialize()
    out_vrs = [s.vr[n] for n in _outputs(fmu)]
    for k in range(steps):
        s.fmu.setReal([s.vr["Q_in"]], [70.0 + (k % 100)])
        s.fmu.doStep(k * H, H)
        s.fmu.getReal(out_vrs)
    s.free()


def _instructions(cmd: list[str], work: Path, env: dict[str, str] | None = None) -> int:
    out = work / "callgrind.out"
    proc = subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", *cmd],
                          capture_output=True, text=True, env=env)
    for line in proc.stderr.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1])
    raise RuntimeError(f"valgrind failed: {proc.stderr[-500:]}")


def callgrind_report(work: Path, name: str) -> dict[str, float]:
    """Instructions per communication step for the solver, fmpy and the C host (``name``: a network
    of ``NETWORKS``)."""
    import os

    fmu = work / f"{name}.fmu"
    build_fmu(NETWORKS[name](), fmu)
    bench_c_host(fmu, CALLGRIND_STEPS[1], work)  # compiles the host and extracts the FMU
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    # no bytecode written: else the first run compiles what the second reuses, and the
    # difference of the two runs is no longer the cost of 200 steps
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["PYTHONHASHSEED"] = "0"  # same dict and set orders in every run
    per_step = {}
    for mode in ("solver", "fmpy", "c_host"):
        counts = []
        for steps in (CALLGRIND_STEPS[0], CALLGRIND_STEPS[1]):
            if mode == "c_host":
                cmd = [str(work / "c_host"), str(work / fmu.stem), md.coSimulation.modelIdentifier, md.guid,
                       repr(H), str(steps), str(vr["Q_in"]), str(work / "inputs.txt"),
                       ",".join(str(vr[n]) for n in _outputs(fmu)), "--bench"]
            else:
                cmd = [sys.executable, __file__, "--loop", mode, str(fmu), str(steps)]
            counts.append(_instructions(cmd, work, env))
        per_step[mode] = (counts[1] - counts[0]) / (CALLGRIND_STEPS[1] - CALLGRIND_STEPS[0])
    return per_step


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="communication steps on the demo (tree: a fifth)")
    parser.add_argument("--repeat", type=int, default=3, help="repetitions; the best median of each is kept")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    parser.add_argument("--callgrind", action="store_true", help="count instructions per step with valgrind")
    parser.add_argument("--networks", default="demo,tree", help="for --callgrind: demo, tree or both (default)")
    parser.add_argument("--loop", nargs=3, metavar=("MODE", "FMU", "STEPS"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.loop:
        _loop(args.loop[0], Path(args.loop[1]), int(args.loop[2]))
        return 0
    if args.callgrind:
        report = {}
        for name in args.networks.split(","):
            with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
                counts = report[name] = callgrind_report(Path(tmp), name)
            base = counts["solver"]
            print(f"{'path':<8} {'instructions/step':>18} {'overhead':>10}   ({name} network, 1 ms step, valgrind)")
            for mode, n in counts.items():
                print(f"{mode:<8} {n:>18,.0f} {n - base:>10,.0f}")
        if args.json:
            Path(args.json).write_text(json.dumps(report, indent=1))
        return 0
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        work = Path(tmp)
        for label, network, steps in (("demo (3 vessels)", demo_network(points_per_cycle=1001), args.steps),
                                      ("tree (255 vessels)", tree_network(8, points_per_cycle=1001),
                                       max(50, args.steps // 5))):
            fmu = work / f"{label.split()[0]}.fmu"
            build_fmu(network, fmu)
            caps = ["INFLOW"] + [bc.name for bc in network.boundary_conditions if bc.name != "INFLOW"]
            runs = [bench_solver_and_fmpy(network, fmu, steps, caps) + (bench_c_host(fmu, steps, work),)
                    for _ in range(args.repeat)]
            best = [min(r[i] for r in runs) if runs[0][i] is not None else None for i in range(4)]
            row = {"network": label, "steps": steps, "outputs": len(_outputs(fmu)), "solver_us": best[0],
                   "fmpy_us": best[1], "fmpy_raw_us": best[2], "c_host_us": best[3],
                   "svzerod_us": bench_svzerod(network, steps)}
            rows.append(row)
            print(f"{label}: {row['outputs']} outputs, {steps} steps", file=sys.stderr)
    nan = float("nan")
    print(f"{'network':<20} {'outputs':>7} {'solver':>8} {'fmpy':>8} {'fmpy raw':>9} {'C host':>8} "
          f"{'svZeroD':>8} | {'overhead: fmpy':>14} {'fmpy raw':>9} {'C host':>7}   (us per 1 ms step)")
    for r in rows:
        c = r["c_host_us"] if r["c_host_us"] is not None else nan
        sv = r["svzerod_us"] if r["svzerod_us"] is not None else nan
        base = r["solver_us"]
        print(f"{r['network']:<20} {r['outputs']:>7} {base:>8.1f} {r['fmpy_us']:>8.1f} {r['fmpy_raw_us']:>9.1f} "
              f"{c:>8.1f} {sv:>8.1f} | {r['fmpy_us'] - base:>14.1f} {r['fmpy_raw_us'] - base:>9.1f} "
              f"{c - base:>7.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
