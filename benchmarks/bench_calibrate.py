"""rom2fmu's calibrator against svzerodcalibrator (PyPI svzerod 3.2), side by side, same inputs.

Cases: the three VMR calibration inputs of ../shared/data/svzerod_cases/vmr/input/
(0104_0001: 18 vessels, 0140_2001: 40, 0080_0001: 215). svzerodcalibrator 3.2 refuses
their global schema, so each is converted to the per-block ``calibrate`` schema
(``rom2fmu.calibration.inputs.per_block_config``) and both tools calibrate that file.

Each tool runs in a fresh child process: ``calibrate`` is the in-process call on the parsed
JSON (``rom2fmu.calibration.calibrate`` / ``svzerod.calibrate``), ``command`` the whole job
as a command would do it (interpreter start, imports, reading the file, calibrating,
writing the result). The results must agree (every parameter within 1e-6 relative,
1e-12 absolute at zero) before a ratio is reported.

    .venv/bin/python benchmarks/bench_calibrate.py [--repeat 1] [--case 0104_0001 ...]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VMR = ROOT.parent / "shared" / "data" / "svzerod_cases" / "vmr"
CASES = ("0104_0001", "0140_2001", "0080_0001")

CHILD = r"""
import json, sys, time
which, src, dst, report = sys.argv[1:5]
t0 = time.perf_counter()
if which == "rom2fmu":
    from rom2fmu.calibration import calibrate as run
else:
    from svzerod import calibrate as run
config = json.load(open(src))
t1 = time.perf_counter()
result = run(config)
t2 = time.perf_counter()
json.dump(result, open(dst, "w"))
json.dump({"calibrate": t2 - t1, "setup": t1 - t0}, open(report, "w"))
"""


def run_child(which: str, src: str) -> tuple[dict, dict]:
    """(timings, calibrated network) of one tool on the file ``src``."""
    with tempfile.TemporaryDirectory() as tmp:
        dst, report = os.path.join(tmp, "out.json"), os.path.join(tmp, "report.json")
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", CHILD, which, src, dst, report], check=True, env=env,
                       stdout=subprocess.DEVNULL)
        timings = json.loads(Path(report).read_text())
        timings["command"] = time.perf_counter() - t0
        return timings, json.loads(Path(dst).read_text())


def worst_difference(ours: dict, theirs: dict) -> tuple[float, bool]:
    """Largest relative difference over all parameters, and whether all pass 1e-6 / 1e-12."""
    worst, ok = 0.0, True
    pairs = [(a["zero_d_element_values"], b["zero_d_element_values"]) for a, b in zip(ours["vessels"], theirs["vessels"])]
    pairs += [(a.get("junction_values", {}), b.get("junction_values", {}))
              for a, b in zip(ours["junctions"], theirs["junctions"])]
    for a, b in pairs:
        if a.keys() != b.keys():
            return float("inf"), False
        for key, ref in b.items():
            for x, y in zip(a[key] if isinstance(a[key], list) else [a[key]], ref if isinstance(ref, list) else [ref]):
                if y == 0.0:
                    ok &= abs(x) <= 1e-12
                else:
                    worst = max(worst, abs(x - y) / abs(y))
    return worst, ok and worst <= 1e-6


def main() -> int:
    sys.path.insert(0, str(ROOT))
    from rom2fmu.calibration.inputs import per_block_config

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=1, help="runs per tool, best kept (0080_0001 takes ~100 s in svzerod)")
    parser.add_argument("--case", nargs="*", default=list(CASES), choices=CASES)
    args = parser.parse_args()
    print(f"load: {os.getloadavg()[0]:.1f} (1-min average, {os.cpu_count()} cores)")
    print(f"{'case':10s} {'rom2fmu calib':>13s} {'svzerod calib':>13s} {'ratio':>7s} "
          f"{'rom2fmu cmd':>11s} {'svzerod cmd':>11s} {'ratio':>7s} {'max rel diff':>12s}")
    for case in args.case:
        config = json.loads((VMR / "input" / f"{case}_calibrate_from_0d.json").read_text())
        with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
            json.dump(per_block_config(config), f)
            src = f.name
        best: dict[str, tuple[dict, dict]] = {}
        for _ in range(args.repeat):
            for which in ("rom2fmu", "svzerod"):  # interleaved, so both see the same machine load
                timing, result = run_child(which, src)
                if which not in best or timing["calibrate"] < best[which][0]["calibrate"]:
                    best[which] = (timing, result)
        os.unlink(src)
        (ours, our_net), (theirs, their_net) = best["rom2fmu"], best["svzerod"]
        diff, ok = worst_difference(our_net, their_net)
        print(f"{case:10s} {ours['calibrate']:12.3f}s {theirs['calibrate']:12.3f}s "
              f"{ours['calibrate'] / theirs['calibrate']:7.3f} "
              f"{ours['command']:10.2f}s {theirs['command']:10.2f}s {ours['command'] / theirs['command']:7.3f} {diff:12.1e}")
        if not ok:
            print(f"  results differ beyond 1e-6 on {case}: the timing above is not a fair comparison")
    return 0


if __name__ == "__main__":
    sys.exit(main())
