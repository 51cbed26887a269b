"""Per-step cost of a network FMU with the numpy and the compiled (numba) Newton step inside,
first start (numba compiles the FMU's kernels) and cached start, through ``fmpy.simulate_fmu``.

The FMUs a user makes: the demo surface's network (stenosed) and the closed loop of the
whole-circulation heart with it, made by the commands themselves::

    rom2fmu demo -o n.fmu; rom2fmu heart --model closed-loop -o h.fmu; rom2fmu couple h.fmu n.fmu -o loop.fmu

Each run is a fresh Python (as a master starting the FMU is) with ``ROM2FMU_SOLVER`` forcing
the path and ``ROM2FMU_CACHE_DIR`` a folder of this run's (first: empty; cached: after the
first). Each child times ``start``: a simulate_fmu of one communication step (importing numba
and compiling or loading the kernels), then ``run``: 10 beats at 1 ms in the same process,
whose time per communication step is the step's cost. The numpy and numba runs' outputs are
compared (the largest |a - b| / (1 + |b|) over every output and time).

    .venv/bin/python benchmarks/bench_fmu_newton.py [--beats 10] [--workdir DIR]

``--per-step``: one 1 ms doStep of the heart FMU (``rom2fmu heart``) and of a network FMU with
stenoses (VMR 0104_0001 calibrated) against svZeroDSolver's own Python module on the same
network, in one run. Each FMU runs in a fresh Python through fmpy's FMU2Slave, instantiated
once, with the stop time of the run (so it chooses its Newton step as it does for a master,
its kernels cached by a warm-up start first); each step sets the FMU's input (a smooth
waveform around its start value, as a master passes on a signal), does one doStep of 1 ms and
gets every output; the figure is the median over the steps after the first tenth, the best of
``--repeat`` children. "fmpy" is that step through fmpy's FMU2Slave (whose Python wrappers of
fmi2SetReal, fmi2DoStep and fmi2GetReal cost about 10 us of it); "lean" the same steps again
(the same instance, on from there) as a lean master makes them, calling the binary's three
functions through ctypes with arrays made once. The same child then times the solver itself on
the FMU's network (``Simulator.set_input`` + ``step`` on the path the FMU chose): lean - solver
is the FMU's own overhead. svzerod 3.2's Python module has no per-step call (only ``Solver(config).run()`` and
``simulate(config)``), so its per-step cost is the marginal one: the run time of K cardiac
cycles minus that of one, over the steps between (best of ``--repeat``, same time step of 1 ms,
last cycle written in both, so the output costs cancel).

The path "numba" is the compiled Newton step: the one built ahead of time where the FMU carries
it for this machine (``solver/ahead_of_time.py``), else numba's JIT.

``--calibrate``: the numpy path's measured step against ``solver/compiled.numpy_step_cost``
(the estimate that decides numpy or compiled) on the networks it was fitted to.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VMR_0104 = ROOT.parent / "shared" / "data" / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json"
CHILD = """
import json, sys, time
import numpy as np
import fmpy
fmu, stop, h, out = sys.argv[1], float(sys.argv[2]), 1e-3, sys.argv[3]
names = {v.name for v in fmpy.read_model_description(fmu).modelVariables}
start_values = {"inflow_source": 1} if "inflow_source" in names else {}
t0 = time.perf_counter()
fmpy.simulate_fmu(fmu, stop_time=h, output_interval=h, start_values=start_values)
t1 = time.perf_counter()
result = fmpy.simulate_fmu(fmu, stop_time=stop, output_interval=h, start_values=start_values)
t2 = time.perf_counter()
np.save(out, np.array([[float(v) for v in row] for row in result]))
print(json.dumps({"start": t1 - t0, "run": t2 - t1, "steps": len(result) - 1,
                  "compiled": any(m.endswith(".solver.kernels") or "._aot_" in m for m in sys.modules)}))
"""


def child(fmu: Path, stop: float, solver: str, cache: Path, out: Path) -> dict:
    env = dict(os.environ, ROM2FMU_SOLVER=solver, ROM2FMU_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, "-c", CHILD, str(fmu), repr(stop), str(out)], env=env,
                          capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def make_fmus(workdir: Path) -> dict[str, tuple[Path, float]]:
    cli = [sys.executable, "-m", "rom2fmu.cli"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    for args in (["demo", "-o", "n.fmu"], ["heart", "--model", "closed-loop", "-o", "h.fmu"],
                 ["couple", "h.fmu", "n.fmu", "-o", "loop.fmu"]):
        if not (workdir / args[-1]).exists():
            subprocess.run(cli + args, cwd=workdir, env=env, check=True, capture_output=True)
    return {"demo network": (workdir / "n.fmu", 1.0), "heart + network loop": (workdir / "loop.fmu", 0.8)}


#: one FMU's doStep through fmpy, then its solver alone (argv: fmu, steps, h [s]); prints JSON
STEP_CHILD = """
import ctypes, json, math, sys, time, zipfile
import numpy as np
import fmpy
from fmpy.fmi2 import FMU2Slave
from rom2fmu.network.svzerod_json import network_from_dict
from rom2fmu.solver.simulator import Simulator
fmu, steps, h = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
md = fmpy.read_model_description(fmu)
inputs = [v for v in md.modelVariables if v.causality == "input"]
outputs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
in_vrs, start = [v.valueReference for v in inputs], np.array([float(v.start) for v in inputs])
# the master's signal: a smooth waveform around the inputs' start values (period 0.8 s)
signal = [(start * (1.0 + 0.05 * math.sin(2 * math.pi * k * h / 0.8))).tolist() for k in range(steps)]
slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(fmu), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
slave.instantiate()
slave.setupExperiment(startTime=0.0, stopTime=2 * steps * h)
slave.enterInitializationMode()
slave.exitInitializationMode()
clock, times, lean = time.perf_counter, np.empty(steps), np.empty(steps)
for k in range(steps):
    t0 = clock()
    slave.setReal(in_vrs, signal[k])
    slave.doStep(k * h, h)
    slave.getReal(outputs)
    times[k] = clock() - t0
# then as a lean master calls the binary (ctypes, arrays made once): the FMU's own cost
dll, component = slave.dll, ctypes.c_void_p(slave.component)
set_real, do_step, get_real = dll.fmi2SetReal, dll.fmi2DoStep, dll.fmi2GetReal
set_real.argtypes = get_real.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
do_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
vr_in, vr_out = (ctypes.c_uint * len(in_vrs))(*in_vrs), (ctypes.c_uint * len(outputs))(*outputs)
out_buf, in_bufs = (ctypes.c_double * len(outputs))(), [(ctypes.c_double * len(in_vrs))(*row) for row in signal]
for k in range(steps):
    t0 = clock()
    status = set_real(component, vr_in, len(in_vrs), in_bufs[k])
    status |= do_step(component, (steps + k) * h, h, 1)
    status |= get_real(component, vr_out, len(outputs), out_buf)
    lean[k] = clock() - t0
    assert status == 0, status
compiled = any(m.endswith(".solver.kernels") or "._aot_" in m for m in sys.modules)
slave.terminate()
slave.freeInstance()
archive = zipfile.ZipFile(fmu)
network = network_from_dict(json.loads(archive.read("resources/network.json")))
bindings = {v["name"]: v["binding"] for v in json.loads(archive.read("resources/interface.json"))["variables"]}
sim = Simulator(network, dt=h, backend="numba" if compiled else "numpy")
bcs = [bindings[v.name][1] for v in inputs]
for bc, value in zip(bcs, start):
    sim.set_input(bc, float(value))
sim.initialize()
solver = np.empty(steps)
for k in range(steps):
    t0 = clock()
    for bc, value in zip(bcs, signal[k]):
        sim.set_input(bc, value, 0.0)
    sim.step()
    solver[k] = clock() - t0
skip = steps // 10
print(json.dumps({"fmu": float(np.median(times[skip:])), "lean": float(np.median(lean[skip:])),
                  "solver": float(np.median(solver[skip:])), "compiled": compiled}))
"""


def per_step_fmus(workdir: Path) -> dict[str, tuple[Path, float]]:
    """The heart FMU and the stenosed VMR network's FMU, and their cardiac periods [s]."""
    cli = [sys.executable, "-m", "rom2fmu.cli"]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    for args in (["heart", "-o", "heart.fmu"], [str(VMR_0104), "-o", "vmr0104.fmu"]):
        if not (workdir / args[-1]).exists():
            subprocess.run(cli + args, cwd=workdir, env=env, check=True, capture_output=True)
    return {"heart (rom2fmu heart)": (workdir / "heart.fmu", 0.8),
            "VMR 0104_0001 calibrated": (workdir / "vmr0104.fmu", 0.968)}


def svzerod_marginal(fmu: Path, period: float, h: float, cycles: int, repeat: int) -> float | None:
    """svZeroDSolver's cost of one step of ``h`` [s] on the FMU's network: (run of ``cycles``
    cycles - run of one) / the steps between, each the best of ``repeat`` runs."""
    try:
        import svzerod  # noqa: PLC0415 - optional
    except ImportError:
        return None
    import copy  # noqa: PLC0415
    import time  # noqa: PLC0415
    import zipfile  # noqa: PLC0415

    data = json.loads(zipfile.ZipFile(fmu).read("resources/network.json"))
    points = int(round(period / h)) + 1

    def best(n: int) -> float:
        config = copy.deepcopy(data)
        config["simulation_parameters"].update(number_of_cardiac_cycles=n, number_of_time_pts_per_cardiac_cycle=points,
                                               output_all_cycles=False)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            svzerod.simulate(config)
            times.append(time.perf_counter() - t0)
        return min(times)

    return (best(cycles) - best(1)) / ((cycles - 1) * (points - 1))


def per_step(workdir: Path, steps: int, repeat: int) -> None:
    """``--per-step``: the table of the module docstring."""
    h = 1e-3
    print(f"{'FMU':<26} {'path':<6} {'fmpy':>7} {'lean':>7} {'solver':>7} {'overhead':>8} {'svZeroD':>8} {'ratio':>6}"
          f" {'lean':>5}   (us per 1 ms step with set and get; ratios: fmpy, lean / svZeroDSolver)")
    for label, (fmu, period) in per_step_fmus(workdir).items():
        cache = workdir / f"cache-{fmu.stem}"
        env = dict(os.environ, ROM2FMU_CACHE_DIR=str(cache), PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get(
            "PYTHONPATH", "")]))
        env.pop("ROM2FMU_SOLVER", None)
        warm = dict(env, ROM2FMU_SOLVER="numba")  # compiles (first start) or loads the FMU's kernels
        subprocess.run([sys.executable, "-c", STEP_CHILD, str(fmu), "2", repr(h)], env=warm, check=True,
                       capture_output=True)
        runs = [json.loads(subprocess.run([sys.executable, "-c", STEP_CHILD, str(fmu), str(steps), repr(h)], env=env,
                                          check=True, capture_output=True, text=True).stdout.splitlines()[-1])
                for _ in range(repeat)]
        fmu_us, lean_us, solver_us = (min(r[key] for r in runs) * 1e6 for key in ("fmu", "lean", "solver"))
        marginal = svzerod_marginal(fmu, period, h, cycles=6, repeat=repeat)
        svz = (f"{marginal * 1e6:8.1f} {fmu_us / (marginal * 1e6):6.2f} {lean_us / (marginal * 1e6):5.2f}" if marginal
               else f"{'-':>8} {'-':>6} {'-':>5}")
        print(f"{label:<26} {'numba' if runs[0]['compiled'] else 'numpy':<6} {fmu_us:7.1f} {lean_us:7.1f} "
              f"{solver_us:7.1f} {lean_us - solver_us:8.1f} {svz}")


def calibrate() -> None:
    """``--calibrate``: the numpy step measured against ``compiled.numpy_step_cost``."""
    import time  # noqa: PLC0415

    import rom2fmu  # noqa: PLC0415
    from rom2fmu.closed_loop.circulation import circulation_network  # noqa: PLC0415
    from rom2fmu.closed_loop.heart import heart_network  # noqa: PLC0415
    from rom2fmu.network.svzerod_json import network_from_dict  # noqa: PLC0415
    from rom2fmu.solver import compiled  # noqa: PLC0415
    from rom2fmu.solver.simulator import Simulator  # noqa: PLC0415
    from testkit.demo_network import demo_network  # noqa: PLC0415
    from testkit.trees import binary_tree  # noqa: PLC0415

    data = ROOT.parent / "shared" / "data"
    cases = data / "svzerod_cases"
    networks = {
        "VMR 0104_0001 calibrated": lambda: rom2fmu.load_network(VMR_0104),
        "VMR 0140_2001 calibrated": lambda: rom2fmu.load_network(data / "vmr_calibrated_0d" / "0140_2001_optimal_from_0d.json"),
        **{f"stenosed tree, {2 ** k - 1} vessels": (lambda k=k: network_from_dict(
            binary_tree(k, stenosis=True, seed=1, pts_per_cycle=1001, cycles=2))) for k in (2, 5, 8)},
        "heart (rom2fmu heart)": heart_network,
        "closed loop: heart + demo": lambda: circulation_network(demo_network(points_per_cycle=1001)),
        **{name: (lambda name=name: rom2fmu.load_network(cases / f"{name}.json"))
           for name in ("chamber_elastance_inductor", "closedLoopHeart_singleVessel", "valve_tanh",
                        "piecewise_Chamber_and_Valve", "pulsatileFlow_CStenosis_steadyPressure")},
    }
    print(f"{'network':<40} {'unknowns':>8} {'measured':>9} {'estimate':>9} {'est/meas':>8}   (us per numpy step)")
    for name, make in networks.items():
        sim = Simulator(make(), backend="numpy")
        sim.initialize()
        for _ in range(50):
            sim.step()
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            for _ in range(150):
                sim.step()
            best = min(best, (time.perf_counter() - t0) / 150)
        estimate = compiled.numpy_step_cost(sim.assembly)
        print(f"{name:<40} {sim.assembly.size:>8} {best * 1e6:9.0f} {estimate * 1e6:9.0f} {estimate / best:8.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beats", type=int, default=10)
    parser.add_argument("--workdir", type=Path, default=None)
    parser.add_argument("--per-step", action="store_true", help="doStep of the heart and a stenosed FMU vs svZeroDSolver")
    parser.add_argument("--steps", type=int, default=3000, help="--per-step: doSteps per child")
    parser.add_argument("--repeat", type=int, default=3, help="--per-step: children per FMU, runs per svZeroDSolver run")
    parser.add_argument("--calibrate", action="store_true", help="numpy step measured vs its estimate")
    args = parser.parse_args()
    if args.calibrate:
        sys.path.insert(0, str(ROOT))
        calibrate()
        return
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="bench_fmu_newton_"))
    workdir.mkdir(parents=True, exist_ok=True)
    if args.per_step:
        per_step(workdir, args.steps, args.repeat)
        return
    print(f"{'FMU':<22} {'path':<14} {'start [s]':>9} {'run [s]':>8} {'us/step':>8}  max diff vs numpy")
    for label, (fmu, period) in make_fmus(workdir).items():
        cache = workdir / f"cache-{fmu.stem}"
        stop = args.beats * period
        rows = {}
        for name, solver in (("numpy", "numpy"), ("numba first", "numba"), ("numba cached", "numba")):
            out = workdir / f"{fmu.stem}-{solver}.npy"
            rows[name] = child(fmu, stop, solver, cache, out), np.load(out)
        reference = rows["numpy"][1]
        for name, (r, values) in rows.items():
            diff = float(np.max(np.abs(values - reference) / (1.0 + np.abs(reference))))
            print(f"{label:<22} {name:<14} {r['start']:9.2f} {r['run']:8.2f} {1e6 * r['run'] / r['steps']:8.1f}  "
                  f"{diff:.2e}{'' if r['compiled'] == (name != 'numpy') else '  (path not as forced!)'}")


if __name__ == "__main__":
    main()
