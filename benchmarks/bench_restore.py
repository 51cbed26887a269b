"""The cost of restoring a saved solver state, ``Simulator.set_state``, per call.

    .venv/bin/python benchmarks/bench_restore.py [--calls 200] [--backend numpy]

What the implicit coupling FMU (``couple(..., mode="implicit")``) does to each network part at
every coupled step: save the state, step, restore it, step again... For each network (the
built-in aorto-iliac bifurcation, testkit.demo_network; the calibrated VMR 0104_0001; a
7-vessel tree with stenoses, nonlinear) the script steps 50 steps, saves the state, then
``calls`` times restores it and takes one step from it; it reports the mean time of a
``set_state`` call [us] and of one step [us] (for scale), and checks that every replay gives
the same bits.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # testkit/ is at the repository root

import numpy as np

from testkit.demo_network import demo_network  # noqa: E402
from testkit.trees import binary_tree  # noqa: E402
from rom2fmu.network.svzerod_json import load_network, network_from_dict  # noqa: E402
from rom2fmu.solver.simulator import Simulator  # noqa: E402

VMR_0104 = Path(__file__).resolve().parents[2] / "shared/data/vmr_calibrated_0d/0104_0001_optimal_from_0d.json"


def networks() -> dict:
    out = {"demo (bifurcation, linear)": demo_network()}
    if VMR_0104.exists():
        out["VMR 0104_0001 (linear)"] = load_network(VMR_0104)
    out["tree, 7 vessels with stenoses"] = network_from_dict(binary_tree(3, stenosis=True, seed=4))
    return out


def restore_cost(network, calls: int, backend: str) -> dict:
    sim = Simulator(network, backend=backend)
    sim.initialize()
    for _ in range(50):
        sim.step()
    saved = sim.get_state()
    sim.step()
    expected = sim.y.copy()
    sim.set_state(saved)  # a first restore and step outside the timing: the compiled path's kernels
    sim.step()
    restore = step = 0.0
    for _ in range(calls):
        start = time.perf_counter()
        sim.set_state(saved)
        middle = time.perf_counter()
        sim.step()
        restore += middle - start
        step += time.perf_counter() - middle
        if not np.array_equal(sim.y, expected):
            raise AssertionError("a replay from the saved state differs from the first run")
    return {"unknowns": len(sim.variable_names), "backend": sim.backend,
            "set_state_us": 1e6 * restore / calls, "step_us": 1e6 * step / calls}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--backend", default="numpy", choices=("numpy", "numba"))
    args = ap.parse_args()
    for label, network in networks().items():
        print(json.dumps({"network": label, **restore_cost(network, args.calls, args.backend)}), flush=True)


if __name__ == "__main__":
    main()
