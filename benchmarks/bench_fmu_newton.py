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
                  "compiled": any(m.endswith(".solver.kernels") for m in sys.modules)}))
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beats", type=int, default=10)
    parser.add_argument("--workdir", type=Path, default=None)
    args = parser.parse_args()
    workdir = args.workdir or Path(tempfile.mkdtemp(prefix="bench_fmu_newton_"))
    workdir.mkdir(parents=True, exist_ok=True)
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
