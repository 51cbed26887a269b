"""Time every surface stage for the SimVascular demo aorta and the Glenn model, side by side
with the peer for cross-sections (VMTK's ``vtkvmtkPolyDataCenterlineSections`` on VMTK's raw,
unmerged centerlines of the same surface).

    .venv/bin/python benchmarks/bench_geometry.py [--repeat N]

Prints one table per model: stage, wall and CPU seconds (best of N; CPU time is what a busy
shared machine distorts least), and the sections ratio ours / VMTK
(for the whole model: the peer slices every raw point of every per-outlet centerline; and per
point). Then the whole job as a user runs it, in a child process: ``rom2fmu SURFACE [BCs]
-o net.json`` (start-up and imports, every stage above, segments, the 0D builder and the
written file). The load average is printed too: other work on the machine slows every stage.
Needs ../shared/data. Targets on 2 cores: demo <= 10 s, Glenn <= 30 s end to end.
"""
from __future__ import annotations

import argparse
import csv
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from rom2fmu.geometry.caps import find_caps
from rom2fmu.geometry.centerlines import vmtk_centerlines
from rom2fmu.geometry.pipeline import centerline_from_surface, choose_inlet
from rom2fmu.geometry.surface import read_surface, to_polydata

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
MODELS = {
    "demo aorta": (DATA / "sv_demo_aorta_iliac" / "model_surface.vtp", "cm", "cap_aorta"),
    "Glenn": (DATA / "glenn_lpa_stenosis" / "glenn_exterior_with_ModelFaceID_mm.vtp", "mm", "inlet"),
}


def _glenn_bc(folder: Path, out: Path) -> list[str]:
    """The Glenn's outlet RCRs (its CSV) and a steady 25 mL/s SVC inflow, as a rom2fmu BC file."""
    with open(folder / "outlet_rcr_from_cplBC_parameters.csv") as f:
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    out.write_text(json.dumps({"pressure_unit": "mmHg", "inflow": 25.0, "outlets": {
        r["face"]: {"type": "RCR", "Rp": float(r["Rp"]), "C": float(r["C"]), "Rd": float(r["Rd"])} for r in rows}}))
    return ["--faces", str(folder / "face_ids.csv"), "--bc", str(out)]


def cli_end_to_end(name: str, path: Path, units: str, inlet: str, work: Path) -> tuple[float, float]:
    """Wall and CPU seconds of ``rom2fmu SURFACE ... -o net.json`` in a child process."""
    if name == "Glenn":
        bcs = _glenn_bc(path.parent, work / "glenn_bc.json")
    else:
        bcs = ["--inflow", str(path.parent / "inflow.flow"), "--rcrt", str(path.parent / "rcrt.dat"),
               "--resistance", str(path.parent / "resistance.dat")]
    cmd = [str(Path(sys.executable).with_name("rom2fmu")), str(path), "--units", units, "--inlet", inlet, *bcs,
           "-o", str(work / "net.json"), "--quiet"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)


def peer_sections_s(path: Path, units: str, inlet: str) -> tuple[float, int]:
    """CPU seconds VMTK's own section filter takes on VMTK's raw centerlines, and their point count."""
    from vmtk import vtkvmtkComputationalGeometryPython as vmtkcg

    capped = find_caps(read_surface(path, units=units))
    raw = vmtk_centerlines(capped, choose_inlet(capped, inlet)[0])
    filt = vmtkcg.vtkvmtkPolyDataCenterlineSections()
    filt.SetInputData(to_polydata(capped.surface))
    filt.SetCenterlines(raw)
    filt.SetCenterlineSectionAreaArrayName("CenterlineSectionArea")
    filt.SetCenterlineSectionMinSizeArrayName("CenterlineSectionMinSize")
    filt.SetCenterlineSectionMaxSizeArrayName("CenterlineSectionMaxSize")
    filt.SetCenterlineSectionShapeArrayName("CenterlineSectionShape")
    filt.SetCenterlineSectionClosedArrayName("CenterlineSectionClosed")
    c0 = time.process_time()
    filt.Update()
    return time.process_time() - c0, raw.GetNumberOfPoints()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=1, help="runs per model (best is reported)")
    args = parser.parse_args()
    if not DATA.is_dir():
        print(f"bench_geometry: {DATA} is absent; it holds the real models", file=sys.stderr)
        return 2
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name, (path, units, inlet) in MODELS.items():
        best: dict[str, float] = {}
        best_cpu: dict[str, float] = {}
        for _ in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            cl, report = centerline_from_surface(path, units=units, inlet=inlet)
            total, total_cpu = time.perf_counter() - t0, time.process_time() - c0
            for stage, sec in {**report.timings_s, "total": total}.items():
                best[stage] = min(best.get(stage, float("inf")), sec)
            for stage, sec in {**report.cpu_s, "total": total_cpu}.items():
                best_cpu[stage] = min(best_cpu.get(stage, float("inf")), sec)
        peer, peer_points = peer_sections_s(path, units, inlet)
        print(f"\n{name}: {path.name} ({cl.n_points} centerline points, {cl.branch_id.max() + 1} branches, "
              f"{cl.bifurcation_id.max() + 1} junctions)")
        print(f"  {'stage':<14}{'wall s':>10}{'CPU s':>10}")
        for stage, sec in best.items():
            print(f"  {stage:<14}{sec:>10.2f}{best_cpu[stage]:>10.2f}")
        print(f"  peer sections: vtkvmtkPolyDataCenterlineSections on the {peer_points} raw (unmerged) VMTK "
              f"points: {peer:.2f} CPU s")
        ours = best_cpu["sections"]
        print(f"  sections ours / peer (CPU): {ours / peer:.2f} for the model, "
              f"{(ours / cl.n_points) / (peer / peer_points):.2f} per point")
        with tempfile.TemporaryDirectory() as tmp:
            runs = [cli_end_to_end(name, path, units, inlet, Path(tmp)) for _ in range(args.repeat)]
        wall, cpu = min(runs)
        print(f"  end to end, `rom2fmu {path.name} ... -o net.json`: {wall:.2f} s wall, {cpu:.2f} s CPU")
    return 0


if __name__ == "__main__":
    sys.exit(main())
