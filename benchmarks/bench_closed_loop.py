"""Closed loop: accuracy against the communication step, and the wall time of 10 heart beats.

    .venv/bin/python benchmarks/bench_closed_loop.py [--steps 4e-3,2e-3,1e-3,5e-4] [--json out.json]

1. Accuracy (built-in aorto-iliac bifurcation, testkit.demo_network): the heart FMU and the network
   FMU through fmpy (rom2fmu.closed_loop.masters.gauss_seidel, explicit and implicit) at each
   communication step h, against the same heart and network as ONE network solved by rom2fmu's solver
   (monolithic), both started from the same state, 10 beats; the error is the largest cap
   pressure difference over the last beat [mmHg]. Two references: the monolithic model with
   the FMUs' internal step (min(h, 1 ms): the error is the coupling's alone) and a converged
   monolithic model (0.125 ms: the error a user sees).
2. Speed (the built-in bifurcation, `rom2fmu demo` (the surface pipeline's FMU) and the calibrated
   VMR 0104_0001): 10 beats at 1 ms through fmpy with the master (explicit, implicit), as the
   container FMU (`couple(..., mode="explicit")`, fmpy's simulate_fmu), as the implicit coupling
   FMU (`couple(..., mode="implicit")`: the parts iterated inside its doStep) and as the
   monolithic FMU (`couple(..., mode="monolithic")`, the default), side by side with the same closed loop as one
   network in rom2fmu's solver and in svZeroDSolver (svzerod) over the same 10 beats at 1 ms,
   in the same run; seconds and beats per second.
3. The closed-loop heart (`rom2fmu heart --model closed-loop`, `--circulation-only` for these
   rows alone): its loop FMU with each network (`couple`'s default, one network) through fmpy,
   side by side with the same loop as one network in rom2fmu's solver and in svZeroDSolver, 10
   beats at 1 ms; beats per second, cardiac output, aortic and cap pressures, and the FMU's
   largest cap pressure difference from the one network.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root

import fmpy
import numpy as np

from testkit.demo_network import demo_network  # noqa: E402
from rom2fmu.closed_loop.circulation import CirculationParameters, circulation_network
from rom2fmu.closed_loop.compose import closed_loop_network, cosimulation_start
from rom2fmu.closed_loop.heart import HeartParameters
from rom2fmu.closed_loop.masters import gauss_seidel
from rom2fmu.closed_loop.reference import run_monolithic
from rom2fmu.fmu.couple import couple
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.heart import build_heart_fmu
from rom2fmu.physics import MMHG
from rom2fmu.network.svzerod_json import load_network, network_from_dict, network_to_dict

BEATS = 10
VMR_0104 = Path(__file__).resolve().parents[2] / "shared/data/vmr_calibrated_0d/0104_0001_optimal_from_0d.json"
#: the closed-loop heart's networks (``circulation_rows``)
VMR = {"0075_1001": VMR_0104.parents[1] / "vmr_0075_1001/0075_1001_standard_0d.json",
       "0104_0001": VMR_0104, "0140_2001": VMR_0104.parent / "0140_2001_optimal_from_0d.json",
       "0080_0001": VMR_0104.parent / "0080_0001_optimal_from_0d.json"}


def _cap_nodes(network) -> dict[str, str]:
    return {v.outlet_bc: f"pressure:{v.name}:{v.outlet_bc}" for v in network.vessels if v.outlet_bc}


def _error(result, tm, ref, nodes, t_end, period) -> float:
    last = result.time >= t_end - period - 1e-9
    return max(float(np.max(np.abs(result.values[f"network.P_{cap}"][last] - np.interp(result.time[last], tm, ref[n]))))
               for cap, n in nodes.items()) / MMHG


def accuracy(work: Path, steps: list[float]) -> list[dict]:
    p = HeartParameters()
    t_end = BEATS * p.period
    network = demo_network()
    heart, net = work / "heart.fmu", work / "net.fmu"
    build_heart_fmu(heart, p)
    build_fmu(network, net)
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, p))
    nodes = _cap_nodes(network)
    fine = run_monolithic(mono, t_end, 1.25e-4, list(nodes.values()))
    rows = []
    for h in steps:
        dt = min(h, 1e-3)
        tuned = {"heart": {"dt": dt}, "network": {"dt": dt}}
        same = run_monolithic(mono, t_end, dt, list(nodes.values()))
        row: dict = {"step_ms": h * 1e3, "internal_dt_ms": dt * 1e3}
        for mode in ("explicit", "implicit"):
            try:
                r = gauss_seidel(heart, net, t_end=t_end, step=h, parameters=tuned, implicit=mode == "implicit")
            except Exception as err:  # an FMU that discards a step: recorded, not hidden
                row[f"{mode}_failed"] = f"{type(err).__name__}: {err}"
                continue
            row[f"{mode}_vs_same_dt_mmHg"] = _error(r, *same, nodes, t_end, p.period)
            row[f"{mode}_vs_converged_mmHg"] = _error(r, *fine, nodes, t_end, p.period)
            row[f"{mode}_wall_s"] = r.wall_time
            row[f"{mode}_passes_per_step"] = r.passes_per_step
        rows.append(row)
        print(json.dumps(rows[-1]), flush=True)
    return rows


def _timed_or_unstable(run) -> float | str:
    start = time.perf_counter()
    try:
        run()
    except Exception as err:  # a diverging explicit coupling: the FMU discards a step
        return f"unstable ({type(err).__name__})"
    return time.perf_counter() - start


def speed(work: Path, label: str, network_fmu: Path) -> dict:
    """10 beats at 1 ms through fmpy (explicit and implicit master, container, monolithic FMU) and
    monolithic in-process (ours, svzerod); beats per second of each."""
    p = HeartParameters()
    t_end = BEATS * p.period
    heart = work / "heart.fmu"
    if not heart.exists():
        build_heart_fmu(heart, p)
    network = network_from_dict(json.loads(zipfile.ZipFile(network_fmu).read("resources/network.json")))
    out: dict = {"network": label, "vessels": len(network.vessels)}
    implicit = gauss_seidel(heart, network_fmu, t_end=t_end, step=1e-3, implicit=True)
    out["implicit_fmpy_s"] = implicit.wall_time
    out["implicit_passes_per_step"] = implicit.passes_per_step
    out["explicit_fmpy_s"] = _timed_or_unstable(lambda: gauss_seidel(heart, network_fmu, t_end=t_end, step=1e-3))
    loop = couple(heart, network_fmu, work / f"loop_{network_fmu.stem}.fmu", mode="explicit")
    out["container_fmpy_s"] = _timed_or_unstable(lambda: _simulate(loop, t_end))
    coupled = couple(heart, network_fmu, work / f"implicit_{network_fmu.stem}.fmu", mode="implicit")
    out["implicit_fmu_fmpy_s"] = _timed_or_unstable(lambda: _simulate(coupled, t_end, out))
    whole = couple(heart, network_fmu, work / f"whole_{network_fmu.stem}.fmu", mode="monolithic")
    out["monolithic_fmu_fmpy_s"] = _timed_or_unstable(lambda: _simulate(whole, t_end))
    mono = closed_loop_network(network, p, initial_condition=cosimulation_start(network, p))
    start = time.perf_counter()
    run_monolithic(mono, t_end, 1e-3, list(_cap_nodes(network).values()))
    out["monolithic_rom2fmu_s"] = time.perf_counter() - start
    try:
        import svzerod
    except ImportError:
        out["monolithic_svzerod_s"] = None
    else:
        config = network_to_dict(mono)
        config["simulation_parameters"].update({"number_of_cardiac_cycles": BEATS, "output_all_cycles": True})
        start = time.perf_counter()
        svzerod.simulate(config)
        out["monolithic_svzerod_s"] = time.perf_counter() - start
    for key in [k for k, v in out.items() if k.endswith("_s") and isinstance(v, float)]:
        out[key.removesuffix("_s") + "_beats_per_s"] = BEATS / out[key]
    last = implicit.time >= t_end - p.period - 1e-9
    out["cardiac_output_L_min"] = float(implicit.values["heart.Q_ao"][last].mean() * 0.06)
    p_in = implicit.values["network.P_in"][last] / MMHG
    out["inlet_pressure_mmHg"] = [float(p_in.max()), float(p_in.min())]
    print(json.dumps(out), flush=True)
    return out


def _simulate(loop: Path, t_end: float, out: dict | None = None) -> None:
    """``loop`` through fmpy to ``t_end`` at 1 ms; a coupling FMU's mean passes per step into ``out``."""
    names = ["network.P_in"] + (["coupling.iterations"] if out is not None else [])
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3, output=names)
    if not np.all(np.abs(result["network.P_in"]) < 1e3 * MMHG) or result["time"][-1] < t_end - 1e-6:
        raise FloatingPointError("pressures beyond 1000 mmHg, or the run stopped early")
    if out is not None:
        out["implicit_fmu_passes_per_step"] = float(result["coupling.iterations"][1:].mean())


def circulation(work: Path, label: str, network_fmu: Path) -> dict:
    """The closed-loop heart (``rom2fmu heart --model closed-loop``) and a network FMU, 10 beats
    at 1 ms: the loop FMU of ``couple`` (one network) through fmpy, side by side with the same
    loop as one network in rom2fmu's solver and in svZeroDSolver; seconds, beats per second,
    and the loop's figures (cardiac output, aortic and cap pressures, the FMU's largest cap
    pressure difference over the 10 beats from the one network solved by rom2fmu's solver with
    the FMU's backend, and by svZeroDSolver)."""
    p = CirculationParameters()
    t_end = BEATS * p.period
    heart = work / "circulation_heart.fmu"
    if not heart.exists():
        build_heart_fmu(heart, p)
    network = network_from_dict(json.loads(zipfile.ZipFile(network_fmu).read("resources/network.json")))
    caps = {f"network.P_{cap}": node for cap, node in _cap_nodes(network).items()}
    out: dict = {"network": label, "vessels": len(network.vessels)}
    loop = couple(heart, network_fmu, work / f"circulation_{network_fmu.stem}.fmu")
    start = time.perf_counter()
    result = fmpy.simulate_fmu(str(loop), stop_time=t_end, output_interval=1e-3,
                               output=list(caps) + ["heart.Q_ao", "network.P_in"])
    out["circulation_fmu_fmpy_s"] = time.perf_counter() - start
    one = circulation_network(network, p)
    start = time.perf_counter()
    _, ref = run_monolithic(one, t_end, 1e-3, list(caps.values()))  # the path the FMU takes (compiled)
    out["circulation_rom2fmu_s"] = time.perf_counter() - start
    try:
        import svzerod
    except ImportError:
        out["circulation_svzerod_s"] = None
    else:
        config = network_to_dict(one)
        config["simulation_parameters"].update({"output_all_cycles": True, "output_variable_based": True})
        start = time.perf_counter()
        frame = svzerod.simulate(config)
        out["circulation_svzerod_s"] = time.perf_counter() - start
        out["fmu_vs_svzerod_mmHg"] = max(float(np.max(np.abs(result[c] - frame[frame["name"] == n]["y"].to_numpy())))
                                         for c, n in caps.items()) / MMHG
    for key in [k for k, v in out.items() if k.endswith("_s") and isinstance(v, float)]:
        out[key.removesuffix("_s") + "_beats_per_s"] = BEATS / out[key]
    last = result["time"] >= t_end - p.period - 1e-9
    out["cardiac_output_L_min"] = float(result["heart.Q_ao"][last].mean() * 0.06)
    p_in = result["network.P_in"][last] / MMHG
    out["aortic_pressure_mmHg"] = [float(p_in.max()), float(p_in.min())]
    out["cap_systolic_mmHg"] = [min(float(result[c][last].max()) / MMHG for c in caps),
                                max(float(result[c][last].max()) / MMHG for c in caps)]
    out["cap_diastolic_mmHg"] = [min(float(result[c][last].min()) / MMHG for c in caps),
                                 max(float(result[c][last].min()) / MMHG for c in caps)]
    out["fmu_vs_one_network_mmHg"] = max(float(np.max(np.abs(result[c] - ref[n]))) for c, n in caps.items()) / MMHG
    print(json.dumps(out), flush=True)
    return out


def circulation_rows(work: Path) -> list[dict]:
    """``circulation`` on the built-in bifurcation, `rom2fmu demo` and four VMR networks."""
    build_fmu(demo_network(), work / "builtin.fmu")
    subprocess.run([str(Path(sys.executable).with_name("rom2fmu")), "demo", "-o", str(work / "demo.fmu"),
                    "--quiet"], check=True, capture_output=True)
    rows = [circulation(work, "built-in bifurcation (testkit.demo_network)", work / "builtin.fmu"),
            circulation(work, "rom2fmu demo (surface pipeline)", work / "demo.fmu")]
    for label, path in VMR.items():
        build_fmu(load_network(path), work / f"{label}.fmu")
        rows.append(circulation(work, f"VMR {label}", work / f"{label}.fmu"))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", default="4e-3,2e-3,1e-3,5e-4", help="communication steps in s, comma-separated")
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--skip-accuracy", action="store_true")
    parser.add_argument("--circulation-only", action="store_true", help="only the closed-loop heart's rows, on "
                        "the built-in bifurcation, `rom2fmu demo` and VMR 0075_1001, 0104_0001, 0140_2001, 0080_0001")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="rom2fmu_bench_loop_") as tmp:
        work = Path(tmp)
        results = {}
        if args.circulation_only:
            results["circulation"] = circulation_rows(work)
            if args.json:
                Path(args.json).write_text(json.dumps(results, indent=1) + "\n")
            return
        if not args.skip_accuracy:
            results["accuracy"] = accuracy(work, [float(s) for s in args.steps.split(",")])
        build_fmu(demo_network(), work / "builtin.fmu")
        subprocess.run([str(Path(sys.executable).with_name("rom2fmu")), "demo", "-o", str(work / "demo.fmu"),
                        "--quiet"], check=True, capture_output=True)
        build_fmu(load_network(VMR_0104), work / "vmr_0104.fmu")
        results["speed"] = [speed(work, "built-in bifurcation (testkit.demo_network)", work / "builtin.fmu"),
                            speed(work, "rom2fmu demo (surface pipeline)", work / "demo.fmu"),
                            speed(work, "VMR 0104_0001 (calibrated)", work / "vmr_0104.fmu")]
        results["circulation"] = circulation_rows(work)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
