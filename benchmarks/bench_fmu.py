"""Microseconds per FMU communication step, side by side with the solver's own step, and what
the master itself costs (a null FMU).

One communication step = set the inflow + doStep(1 ms) + get every output, on the built-in
demo bifurcation (3 vessels) and a 255-vessel binary tree, both with a 1 ms internal step:

- ``solver``: rom2fmu's Simulator called directly (set_input + step + the outputs as a list);
- ``fmpy``: the FMU through fmpy's FMU2Slave methods (setReal, doStep, getReal);
- ``fmpy raw``: the same FMU functions through fmpy's fmi2* wrappers with preallocated ctypes arrays;
- ``C host``: the FMU through testkit/hosts/c_host.c, a master with no Python of its own;
- ``null ...``: the same three masters driving testkit/hosts/null_fmu.c, a C binary that only
  stores, copies and advances the time: what the master costs per step with any FMU. In the
  Python masters a solver step (not timed) runs between the null FMU's communication steps, as
  the FMU's own solver step does: the master's code then runs with the caches and branch
  predictors the solver left, as it does with a real FMU (measured: 5-9 us per step in a tight
  loop of null steps, 11-12 us between solver steps, for fmpy's raw calls on the demo);
- ``svZeroDSolver``: the C++ peer (svzerod, its Python module) on the same network, per internal step (mean).

Every path runs in its own child process (as the C host must), so no path shares caches or
interpreter state with another; paths take turns, ``--repeat`` rounds, and the best median of
each is kept (the machine is shared: the best round is the least disturbed one). Derived:

- FMU overhead = FMU - solver (the issue's targets: <= 15 us in fmpy, <= 20 us in the C host);
- FMU's own share = FMU - null FMU - (solver - its output read): the overhead without what the
  master spends on its calls and on converting values, which the null FMU costs as well.

    .venv/bin/python benchmarks/bench_fmu.py [--steps N] [--repeat R] [--json results.json]
    .venv/bin/python benchmarks/bench_fmu.py --callgrind   # instruction counts, load-independent

``--callgrind`` counts instructions per communication step with valgrind for the same paths:
collection is off at start and toggled on and off around the step loop (a client request from
the C host, and from the Python loops through a two-line helper library), so interpreter
start-up, which varies by millions of instructions from run to run, does not enter. Counts do
not depend on what else the machine runs.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root
HOSTS = Path(__file__).resolve().parents[1] / "testkit" / "hosts"

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave

from testkit.demo_network import demo_network  # noqa: E402
from testkit.trees import binary_tree  # noqa: E402
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import open_slave
from rom2fmu.fmu.packaging import FMI_HEADERS
from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
from rom2fmu.solver.simulator import Simulator

H = 0.001
#: --callgrind counts these many steps of every path
CALLGRIND_STEPS = 1000
#: the helper library the Python loops call to toggle callgrind's collection (see --callgrind)
TOGGLE_ENV = "ROM2FMU_BENCH_CALLGRIND_TOGGLE"
TOGGLE_SOURCE = "#include <valgrind/callgrind.h>\nvoid rom2fmu_bench_toggle(void) { CALLGRIND_TOGGLE_COLLECT; }\n"
NETWORKS = {"demo": lambda: demo_network(points_per_cycle=1001),
            "tree": lambda: network_from_dict(binary_tree(8, pts_per_cycle=1001, cycles=2))}
LABELS = {"demo": "demo (3 vessels)", "tree": "tree (255 vessels)"}
PYTHON_PATHS = ("solver", "fmpy", "fmpy_raw", "null_fmpy", "null_fmpy_raw")
PATHS = PYTHON_PATHS + ("c_host", "null_c_host")
#: --callgrind also counts the solver without reading its outputs (the FMU's own share subtracts it)
CALLGRIND_PATHS = PATHS + ("solver_core",)
NULL_IDENTIFIER = "null"


def _input_value(k: int) -> float:
    return 70.0 + (k % 100)


def _variables(fmu: Path) -> tuple[int, list[int], fmpy.model_description.ModelDescription]:
    md = fmpy.read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    return vr["Q_in"], [v.valueReference for v in md.modelVariables if v.causality == "output"], md


def _collect_toggle():
    """Toggles callgrind's collection when run by --callgrind, else does nothing."""
    library = os.environ.get(TOGGLE_ENV)
    return ctypes.CDLL(library).rom2fmu_bench_toggle if library else (lambda: None)


def _median_us(times: np.ndarray) -> float:
    return float(np.median(times[len(times) // 10:]) * 1e6)  # the first tenth warms caches up


def _solver_loop(name: str, steps: int, read: bool = True) -> dict[str, float]:
    network = NETWORKS[name]()
    sim = Simulator(network)
    sim.initialize()
    caps = ["INFLOW"] + [bc.name for bc in network.boundary_conditions if bc.name != "INFLOW"]
    idx = np.array([i for c in caps for i in sim.bc_node(c)])
    clock, toggle = time.perf_counter, _collect_toggle()
    total, reads = np.empty(steps), np.empty(steps)
    toggle()
    for k in range(steps):
        t0 = clock()
        sim.set_input("INFLOW", _input_value(k), 0.0)
        sim.step()
        t1 = clock()
        if read:
            sim.y[idx].tolist()
        t2 = clock()
        total[k], reads[k] = t2 - t0, t2 - t1
    toggle()
    return {"us": _median_us(total), "read_us": _median_us(reads)}


def _fmu_loop(fmu: Path, steps: int, *, raw: bool, null_dir: Path | None) -> dict[str, float]:
    """The FMU (or, with ``null_dir``, the null FMU with the same value references) through fmpy."""
    in_vr, out_vrs, md = _variables(fmu)
    sim = None
    if null_dir is None:
        slave = open_slave(fmu)
        slave.initialize()
        f = slave.fmu
    else:
        sim = Simulator(NETWORKS[fmu.stem]())  # stepped between the null FMU's steps, not timed
        sim.initialize()
        f = FMU2Slave(guid=md.guid, unzipDirectory=str(null_dir), modelIdentifier=NULL_IDENTIFIER,
                      instanceName="null")
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
    n_out = len(out_vrs)
    c_in, c_out = (ctypes.c_uint * 1)(in_vr), (ctypes.c_uint * n_out)(*out_vrs)
    c_val, c_res = (ctypes.c_double * 1)(), (ctypes.c_double * n_out)()
    set_real, do_step, get_real, comp = f.fmi2SetReal, f.fmi2DoStep, f.fmi2GetReal, f.component
    clock, toggle = time.perf_counter, _collect_toggle()
    times = np.empty(steps)
    toggle()
    for k in range(steps):
        t0 = clock()
        if raw:
            c_val[0] = _input_value(k)
            set_real(comp, c_in, 1, c_val)
            do_step(comp, k * H, H, 1)
            get_real(comp, c_out, n_out, c_res)
            c_res[:]  # the outputs as Python floats, as getReal returns them
        else:
            f.setReal([in_vr], [_input_value(k)])
            f.doStep(k * H, H)
            f.getReal(out_vrs)
        times[k] = clock() - t0
        if sim is not None:
            toggle()
            sim.set_input("INFLOW", _input_value(k), 0.0)
            sim.step()
            toggle()
    toggle()
    if null_dir is None:
        slave.free()
    else:
        f.terminate()
        f.freeInstance()
    return {"us": _median_us(times)}


def _loop(mode: str, fmu: Path, steps: int, null_dir: Path | None) -> dict[str, float]:
    """One path of PYTHON_PATHS in this process (the child process of ``run_path``)."""
    if mode in ("solver", "solver_core"):
        return _solver_loop(fmu.stem, steps, read=mode == "solver")
    return _fmu_loop(fmu, steps, raw=mode.endswith("_raw"), null_dir=null_dir if mode.startswith("null") else None)


def _compile(work: Path) -> tuple[Path, Path] | None:
    """The C host and the null FMU (an unzipped FMU folder), compiled once per run."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        return None
    exe, null_dir = work / "c_host", work / "null_fmu"
    if not exe.exists():
        subprocess.run([compiler, "-O2", "-o", str(exe), str(HOSTS / "c_host.c"), f"-I{FMI_HEADERS}", "-ldl"],
                       check=True)
        binary = null_dir / "binaries" / "linux64" / f"{NULL_IDENTIFIER}.so"
        binary.parent.mkdir(parents=True)
        (null_dir / "resources").mkdir()
        subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-o", str(binary), str(HOSTS / "null_fmu.c"),
                        f"-I{FMI_HEADERS}"], check=True)
    return exe, null_dir


def _clean_env() -> dict[str, str]:
    """The environment without PYTHON* variables (a C host has no Python of its own), with fixed
    hashing and no bytecode writes (else a first run compiles what a second reuses)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(PYTHONDONTWRITEBYTECODE="1", PYTHONHASHSEED="0")
    return env


def _command(mode: str, fmu: Path, steps: int, work: Path) -> list[str]:
    exe, null_dir = work / "c_host", work / "null_fmu"
    if mode in PYTHON_PATHS + ("solver_core",):
        return [sys.executable, __file__, "--loop", mode, str(fmu), str(steps), str(null_dir)]
    in_vr, out_vrs, md = _variables(fmu)
    inputs = work / f"inputs_{steps}.txt"
    if not inputs.exists():
        inputs.write_text("".join(f"{_input_value(k)!r}\n" for k in range(steps)))
    unzipped = work / fmu.stem
    if not unzipped.exists():
        with zipfile.ZipFile(fmu) as zf:
            zf.extractall(unzipped)
    target, identifier = (null_dir, NULL_IDENTIFIER) if mode == "null_c_host" else (unzipped,
                                                                                  md.coSimulation.modelIdentifier)
    return [str(exe), str(target), identifier, md.guid, repr(H), str(steps), str(in_vr), str(inputs),
            ",".join(map(str, out_vrs)), "--bench"]


def run_path(mode: str, fmu: Path, steps: int, work: Path) -> dict[str, float]:
    """Median microseconds per step of one path, in a child process."""
    out = subprocess.run(_command(mode, fmu, steps, work), capture_output=True, text=True, check=True,
                         env=_clean_env())
    if mode.endswith("c_host"):
        return {"us": float(out.stdout.split()[-1])}  # c_host prints "us_per_step <mean> median <median>"
    return json.loads(out.stdout.splitlines()[-1])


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


def derived(r: dict[str, float]) -> dict[str, float]:
    """Overheads and the FMU's own share per master, from one network's per-path figures."""
    out = {}
    core = r["solver"] - r["solver_read"]  # the solver's set_input + step, without reading outputs
    for master, fmu, null in (("fmpy", "fmpy", "null_fmpy"), ("fmpy_raw", "fmpy_raw", "null_fmpy_raw"),
                              ("c_host", "c_host", "null_c_host")):
        if r.get(fmu) is not None and r.get(null) is not None:
            out[f"overhead_{master}"] = r[fmu] - r["solver"]
            out[f"own_{master}"] = r[fmu] - r[null] - core
    return out


def _instructions(cmd: list[str], work: Path) -> int:
    """Instructions ``cmd`` executes while its collection is toggled on."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    toggle = work / "toggle.so"
    if not toggle.exists():
        (work / "toggle.c").write_text(TOGGLE_SOURCE)
        subprocess.run([compiler, "-shared", "-fPIC", "-O2", "-o", str(toggle), str(work / "toggle.c")], check=True)
    out = work / "callgrind.out"
    proc = subprocess.run(["valgrind", "--tool=callgrind", "--collect-atstart=no", f"--callgrind-out-file={out}",
                           *cmd], capture_output=True, text=True, env={**_clean_env(), TOGGLE_ENV: str(toggle)})
    for line in proc.stderr.splitlines():
        if "Collected :" in line:
            return int(line.split(":")[-1])
    raise RuntimeError(f"valgrind failed: {proc.stderr[-500:]}")


def callgrind_report(work: Path, name: str) -> dict[str, float]:
    """Instructions per communication step of every path (``name``: a network of ``NETWORKS``)."""
    fmu = work / f"{name}.fmu"
    build_fmu(NETWORKS[name](), fmu)
    return {mode: _instructions(_command(mode, fmu, CALLGRIND_STEPS, work), work) / CALLGRIND_STEPS
            for mode in CALLGRIND_PATHS}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="communication steps on the demo (tree: a fifth)")
    parser.add_argument("--repeat", type=int, default=3, help="rounds of all paths; the best median of each is kept")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    parser.add_argument("--callgrind", action="store_true", help="count instructions per step with valgrind")
    parser.add_argument("--networks", default="demo,tree", help="demo, tree or both (default)")
    parser.add_argument("--loop", nargs=4, metavar=("MODE", "FMU", "STEPS", "NULL_DIR"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.loop:
        print(json.dumps(_loop(args.loop[0], Path(args.loop[1]), int(args.loop[2]), Path(args.loop[3]))))
        return 0
    names = args.networks.split(",")
    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        work = Path(tmp)
        if _compile(work) is None:
            print("no C compiler: the C host and the null FMU need one", file=sys.stderr)
            return 1
        if args.callgrind:
            report = {name: callgrind_report(work, name) for name in names}
            for name, counts in report.items():
                base, core = counts["solver"], counts["solver_core"]
                print(f"{'path':<14} {'instructions/step':>18} {'- solver':>10} {'own share':>10}   "
                      f"({LABELS[name]}, 1 ms step, valgrind; own share = FMU - null FMU - solver core)")
                for mode, n in counts.items():
                    null = counts.get(f"null_{mode}")
                    own = f"{n - null - core:>10,.0f}" if null is not None else ""
                    print(f"{mode:<14} {n:>18,.0f} {n - base:>10,.0f} {own}")
            if args.json:
                Path(args.json).write_text(json.dumps(report, indent=1))
            return 0
        rows = []
        for name in names:
            fmu = work / f"{name}.fmu"
            network = NETWORKS[name]()
            build_fmu(network, fmu)
            steps = args.steps if name == "demo" else max(50, args.steps // 5)
            best: dict[str, float] = {}
            for _ in range(args.repeat):
                for mode in PATHS:
                    got = run_path(mode, fmu, steps, work)
                    if got["us"] < best.get(mode, np.inf):
                        best[mode] = got["us"]
                        if mode == "solver":
                            best["solver_read"] = got["read_us"]
            row = {"network": LABELS[name], "steps": steps, "outputs": len(_variables(fmu)[1]), **best,
                   "svzerod": bench_svzerod(network, steps)}
            row.update(derived(row))
            rows.append(row)
    nan = float("nan")
    print(f"{'network':<20} {'outputs':>7} {'solver':>7} {'svZeroD':>8} | {'FMU via:':>8} {'fmpy':>6} "
          f"{'raw':>6} {'C host':>6} | {'null FMU:':>9} {'fmpy':>6} {'raw':>6} {'C host':>6}   (us per 1 ms step)")
    for r in rows:
        print(f"{r['network']:<20} {r['outputs']:>7} {r['solver']:>7.1f} {r['svzerod'] or nan:>8.1f} | {'':>8} "
              f"{r['fmpy']:>6.1f} {r['fmpy_raw']:>6.1f} {r['c_host']:>6.1f} | {'':>9} {r['null_fmpy']:>6.1f} "
              f"{r['null_fmpy_raw']:>6.1f} {r['null_c_host']:>6.1f}")
    print(f"\n{'network':<20} {'':>7} {'overhead = FMU - solver:':>26} {'fmpy':>6} {'raw':>6} {'C host':>6} | "
          f"{'FMU own share:':>14} {'fmpy':>6} {'raw':>6} {'C host':>6}")
    for r in rows:
        print(f"{r['network']:<20} {'':>7} {'':>26} {r['overhead_fmpy']:>6.1f} {r['overhead_fmpy_raw']:>6.1f} "
              f"{r['overhead_c_host']:>6.1f} | {'':>14} {r['own_fmpy']:>6.1f} {r['own_fmpy_raw']:>6.1f} "
              f"{r['own_c_host']:>6.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
