"""``rom2fmu simulate`` against ``svzerodsolver``, command line to command line, in one run.

The 255-vessel RCR tree (``binary_tree(8)``: 1000 time points per cycle, 10 cycles, the last
cycle written: 255,000 rows) as a user runs it: each command a fresh process, from start to
its output file on disk, wall time, best of --repeat, run alternately so that both see the
same load. The library's steps (load, simulate, ``ResultTable.write``) are timed for each
output format as well. The CSVs are checked to agree
(svZeroDSolver's rule, 1e-7 relative) and to have the same header and row names before any
time is reported.

Start-up (issue 15): ``rom2fmu --help`` and ``rom2fmu simulate`` on svZeroDSolver's own
``pulsatileFlow_R_RCR`` case (two blocks, 2,000 steps) beside ``svzerodsolver`` on the same
file and a bare ``python -c "import numpy"`` (the floor any numpy program pays), best of
--repeat. Then where a fresh process's fixed time goes, layer by layer, each a fresh process
(the difference between two rows is the layer's cost): Python alone, numpy, the modules
``rom2fmu simulate`` imports, numba's import, numba's first call of a cached kernel (which
loads numba's typing and lowering registries, and with them scipy.linalg, before it loads
the kernel), and scipy.linalg alone; and, instead of numba, the Newton step built ahead of
time (``solver/ahead_of_time.py``), which is what a compiled run loads where the install built it.

``--before DIR`` also times a checkout of rom2fmu in DIR (e.g. ``git archive COMMIT | tar -x
-C DIR``), run with ``PYTHONPATH=DIR``, for a before/after table.

    .venv/bin/python benchmarks/bench_cli.py [--repeat 3] [--before /tmp/rom2fmu-before]
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
#: a fresh process's fixed costs, layer by layer (name -> code run by ``python -c``)
_SIMULATE_IMPORTS = ("import rom2fmu.cli, rom2fmu.pipeline, rom2fmu.solver.simulate, rom2fmu.network.svzerod_json, "
                     "rom2fmu.plausibility, rom2fmu.solver.compiled, rom2fmu.atomic")
_FIRST_KERNEL = ("from rom2fmu.solver import kernels; kernels.fill_series(0.0, numpy.zeros(1), "
                 "numpy.zeros((0, 4), dtype=numpy.int64), numpy.zeros((0, 3)), numpy.zeros(0))")
LAYERS = {
    "python -c pass": "pass",
    "python -c 'import numpy'": "import numpy",
    "+ the modules rom2fmu simulate imports": f"import numpy; {_SIMULATE_IMPORTS}",
    "+ import numba": f"import numpy; {_SIMULATE_IMPORTS}; import numba",
    "+ numba's first cached kernel": f"import numpy; {_SIMULATE_IMPORTS}; import numba; {_FIRST_KERNEL}",
    "the modules + the Newton step built ahead of time (no numba)":
        f"import numpy; {_SIMULATE_IMPORTS}; from rom2fmu.solver import ahead_of_time; assert ahead_of_time.load()",
    "import numpy, scipy.linalg": "import numpy, scipy.linalg",
}
BY_SUFFIX = ("import sys; from rom2fmu.network.svzerod_json import load_network; "
             "from rom2fmu.solver.simulate import simulate_network; "
             "simulate_network(load_network(sys.argv[1])).write(sys.argv[2])")


def _timed(cmd: list[str], cwd: Path, env: dict | None = None) -> float:
    """Wall time of ``cmd``, run in ``cwd`` (not the checkout, whose rom2fmu/ would come first)."""
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=cwd, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _package_dir(env: dict | None, cwd: Path) -> Path:
    code = "import rom2fmu, pathlib; print(pathlib.Path(rom2fmu.__file__).resolve().parent)"
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=cwd, check=True, capture_output=True, text=True)
    return Path(out.stdout.strip())


def _agree(ours: Path, theirs: Path) -> float:
    """Largest relative difference of the value columns; raises if the tables do not line up."""
    a, b = pd.read_csv(ours), pd.read_csv(theirs)
    if list(a.columns) != list(b.columns) or not (a["name"] == b["name"]).all():
        raise SystemExit(f"{ours} and {theirs}: different columns or rows")
    cols = [c for c in a.columns if c not in ("name", "time")]
    x, y = a[cols].to_numpy(), b[cols].to_numpy()
    rel = np.abs(x - y) / np.maximum(np.abs(y), 1e-300)
    worst = float(np.max(np.where(np.abs(y) > 1e-8, rel, 0.0)))
    if worst > 1e-7:
        raise SystemExit(f"results differ by {worst:.3g} (relative) > 1e-7")
    return worst


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--levels", type=int, default=8, help="tree depth: 2**levels - 1 vessels")
    ap.add_argument("--before", type=Path, help="a checkout of an earlier rom2fmu to time as well")
    args = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from testkit.trees import binary_tree

    peer = shutil.which("svzerodsolver") or str(Path(sys.executable).with_name("svzerodsolver"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        net = tmp / "tree.json"
        net.write_text(json.dumps(binary_tree(args.levels)))
        ours = [sys.executable, "-m", "rom2fmu.cli", "simulate", str(net), "--quiet", "-o"]
        runs = {"svzerodsolver": ([peer, str(net), str(tmp / "peer.csv")], None),
                "rom2fmu simulate": (ours + [str(tmp / "ours.csv")], None)}
        for suffix in (".csv", ".npz", ".parquet"):  # until the CLI writes by suffix: its steps, in a script
            runs[f"load, simulate, write {suffix}"] = ([sys.executable, "-c", BY_SUFFIX, str(net),
                                                        str(tmp / f"lib{suffix}")], None)
        if args.before:
            env = {**os.environ, "PYTHONPATH": str(args.before.resolve())}
            if _package_dir(env, tmp) != (args.before / "rom2fmu").resolve():
                raise SystemExit(f"--before {args.before}: its rom2fmu is not the one imported")
            runs["rom2fmu before .csv"] = (ours[:-1] + ["-o", str(tmp / "before.csv")], env)
        if _package_dir(None, tmp) != ROOT / "rom2fmu":
            raise SystemExit(f"the rom2fmu imported is not this checkout's ({ROOT})")
        tiny = ROOT.parent / "shared" / "data" / "svzerod_cases" / "pulsatileFlow_R_RCR.json"
        if tiny.is_file():
            runs["tiny: svzerodsolver"] = ([peer, str(tiny), str(tmp / "tiny_peer.csv")], None)
            runs["tiny: rom2fmu simulate"] = ([sys.executable, "-m", "rom2fmu.cli", "simulate", str(tiny), "--quiet",
                                               "-o", str(tmp / "tiny_ours.csv")], None)
        runs["rom2fmu --help"] = ([sys.executable, "-m", "rom2fmu.cli", "--help"], None)
        for name, code in LAYERS.items():
            runs[name] = ([sys.executable, "-c", code], None)
        best = {name: float("inf") for name in runs}
        for _ in range(args.repeat):
            for name, (cmd, env) in runs.items():
                best[name] = min(best[name], _timed(cmd, tmp, env))
        worst = _agree(tmp / "ours.csv", tmp / "peer.csv")
        if tiny.is_file():
            _agree(tmp / "tiny_ours.csv", tmp / "tiny_peer.csv")
        if args.before:
            same = (tmp / "ours.csv").read_bytes() == (tmp / "before.csv").read_bytes()
            print(f"CSV byte-identical to the earlier checkout's: {same}")
        rows = len(pd.read_csv(tmp / "peer.csv"))
    print(f"binary_tree({args.levels}): {2 ** args.levels - 1} vessels, {rows} rows; results agree to {worst:.2g}")
    print(f"load: {os.getloadavg()[0]:.2f} (1 min) on {os.cpu_count()} cores; best of {args.repeat}, wall time")
    print("| command | wall [s] | / svzerodsolver |")
    print("|---|---|---|")
    for name, t in best.items():
        small = name.startswith("tiny") or "help" in name or name in LAYERS  # against the tiny case
        peer_time = best["tiny: svzerodsolver"] if small and "tiny: svzerodsolver" in best else best["svzerodsolver"]
        print(f"| {name} | {t:.2f} | {t / peer_time:.2f} |")


if __name__ == "__main__":
    main()
