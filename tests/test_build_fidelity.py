"""``rom2fmu build SURFACE --fidelity 0d|1d -o DIR``: the model and its results, side by side."""
from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np


def build(shared_data, tmp_path, fidelity: str):
    demo = shared_data / "sv_demo_aorta_iliac"
    out = tmp_path / fidelity
    proc = subprocess.run(
        [sys.executable, "-m", "rom2fmu.cli", "build", str(demo / "centerlines.vtp"), "--inflow", str(demo / "inflow.flow"),
         "--default-outlets", "--cycles", "10", "--fidelity", fidelity, "-o", str(out), "--quiet"],
        capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return out


def test_zero_and_one_d_of_one_geometry_agree_on_mean_inlet_pressure(shared_data, tmp_path):
    zero = build(shared_data, tmp_path, "0d")
    network = json.loads((zero / "network.json").read_text())
    rows = list(csv.DictReader((zero / "results.csv").open()))
    inlet = [float(r["pressure_in"]) for r in rows if r["name"] == "branch0_seg0"]
    one = build(shared_data, tmp_path, "1d")
    assert (one / "model.in").is_file()
    pressure = np.loadtxt(next(one.glob("*branch0_seg0_pressure.dat")))
    last_cycle = pressure[0, -(pressure.shape[1] // 10):]  # columns: saved times over the 10 cycles
    mean_0d, mean_1d = np.mean(inlet), np.mean(last_cycle)
    assert network["vessels"][0]["vessel_name"] == "branch0_seg0"
    # defaults size the outlets for a 90 mmHg mean: both fidelities are near it and near each other
    assert abs(mean_0d / 1333.22 - 90.0) < 10.0
    assert abs(mean_1d - mean_0d) / mean_0d < 0.05


def test_fidelity_never_replaces_a_folder_of_other_files(tmp_path):
    """--fidelity replaces its output folder as a whole, so a folder holding a user's own files
    is refused before any work (one line, exit 2), and left as it was."""
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("keep me")
    proc = subprocess.run([sys.executable, "-m", "rom2fmu.cli", "build", str(tmp_path / "missing.vtp"),
                           "--fidelity", "0d", "-o", str(folder)], capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "holds 1 file(s) a build does not write (e.g. 'notes.txt')" in proc.stderr
    assert [p.name for p in folder.iterdir()] == ["notes.txt"]
