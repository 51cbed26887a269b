"""Speed of the 1D solver on svOneDSolver's two largest decks, beside the reference's figures.

    .venv/bin/python benchmarks/bench_oned.py [--cases 05 14] [--repeat 3] [--data ../shared/data]

Each deck runs in a fresh subprocess so that its peak memory (max RSS) is its own. The
reference svOneDSolver cannot be installed on these machines; its wall times and peak memory
were measured here on the same 2 cores (``../shared/docs/oned-notes.md``): 19.3 s for
05_bifurcation_RCR, 193 s and 11.2 GB for 14_AortoFem_Pulse_RCR with its fastest linear
solver (csparse). Target: one tenth of those times, under 2 GB. CPU time is printed
beside the wall time: on a machine shared with other jobs the wall time overstates ours.

The solver's inner loops are compiled by numba on their first use after an install and
cached on disk; the benchmark gives its subprocesses an empty cache folder, a first one
(a small deck) fills it and its time is printed as the one-off compile cost, so that the
timed runs measure the solver as the reference's compiled binary is measured. Each deck
runs ``--repeat`` times (fresh processes) and the run with the least CPU time is reported:
the other jobs on a shared machine only ever add to it.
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
REFERENCE = {  # deck -> (svOneDSolver wall time s, peak memory GB or None)
    "05_bifurcation_RCR": (19.3, None),
    "14_AortoFem_Pulse_RCR": (193.0, 11.2),
}

_CHILD = r"""
import json, resource, sys, time
from rom2fmu.oned import read_deck, solve
t0, c0 = time.perf_counter(), time.process_time()
model = read_deck(sys.argv[1])
result = solve(model)
wall, cpu = time.perf_counter() - t0, time.process_time() - c0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0 ** 2  # kB -> GB
print(json.dumps({"wall_s": wall, "cpu_s": cpu, "peak_gb": peak, **result.stats}))
"""


def run(deck: Path, cache_dir: str) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", _CHILD, str(deck)], capture_output=True, text=True, env=env,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT.parent / "shared" / "data"), help="the shared data folder")
    ap.add_argument("--cases", nargs="*", default=["05", "14"], help="deck number prefixes (default 05 14)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per deck, the least CPU time is reported (default 3)")
    args = ap.parse_args()
    cache = tempfile.TemporaryDirectory(prefix="numba-cache-")
    warm = run(Path(args.data) / "svoned_cases" / "tube_r.in", cache.name)
    print(f"one-off compile (tube_r.in into an empty numba cache): {warm['wall_s']:.1f} s wall, "
          f"{warm['cpu_s']:.1f} s CPU", flush=True)
    rows = []
    for prefix in args.cases:
        name = next(n for n in REFERENCE if n.startswith(prefix))
        runs = [run(Path(args.data) / "svoned_cases" / f"{name}.in", cache.name) for _ in range(args.repeat)]
        stats = min(runs, key=lambda r: r["cpu_s"])
        ref_t, ref_m = REFERENCE[name]
        rows.append((name, stats, ref_t, ref_m))
        print(f"{name}: {stats['wall_s']:.1f} s wall, {stats['cpu_s']:.1f} s CPU, peak {stats['peak_gb']:.2f} GB, "
              f"{stats['unknowns']} unknowns, "
              f"{stats['steps']} steps, {stats['newton_iterations']} Newton iterations, "
              f"{stats['factorizations']} factorisations (CPU of {args.repeat} runs: "
              f"{', '.join(f'{r['cpu_s']:.1f}' for r in runs)} s)", flush=True)
    print("\n| deck | unknowns | steps | rom2fmu wall [s] | rom2fmu CPU [s] | svOneDSolver [s] | ratio (wall) | "
          "ratio (CPU) | rom2fmu peak [GB] | svOneDSolver peak [GB] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, s, ref_t, ref_m in rows:
        print(f"| {name} | {s['unknowns']} | {s['steps']} | {s['wall_s']:.1f} | {s['cpu_s']:.1f} | {ref_t:.1f} | "
              f"{s['wall_s'] / ref_t:.2f} | {s['cpu_s'] / ref_t:.2f} | {s['peak_gb']:.2f} | "
              f"{'-' if ref_m is None else f'{ref_m:.1f}'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
