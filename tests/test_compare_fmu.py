"""`rom2fmu compare` on a real FMU run: the VMR 0075_1001 network as an FMU, driven by fmpy.

The FMU's output CSV (as fmpy writes it) must give the same cap metrics as the project's
solver on the same network over the same cycles.
"""
from __future__ import annotations

import json

import fmpy.util
import pytest

import rom2fmu
from rom2fmu.compare import compare_files, compare_waveforms
from rom2fmu.compare.caps import network_caps
from rom2fmu.compare.results import waveforms_from_table
from rom2fmu.fmu.export import build_fmu
from rom2fmu.fmu.fmpy_host import inflow_signal, simulate
from rom2fmu.network.svzerod_json import network_from_dict

CYCLES = 2  # both start from the same steady state, so two cycles suffice
# fmpy adds a communication point at every inflow sample (the JSON's sample times, rounded to
# 0.1 ms, lie off the step grid), so the FMU steps unevenly there and its waveforms differ from
# the solver's by up to 5e-4 relative (measured); the metrics then agree to about 1e-3
# percentage points. 0.01 points is the tolerance the solver-vs-peer test uses too.
TOLERANCE = 1e-4  # as a fraction: 0.01 percentage points


def test_fmu_run_output_gives_the_solver_metrics(shared_data, tmp_path):
    folder = shared_data / "vmr_0075_1001"
    config = json.loads((folder / "0075_1001_standard_0d.json").read_text())
    config["simulation_parameters"]["number_of_cardiac_cycles"] = CYCLES
    network_json = tmp_path / "vmr.json"
    network_json.write_text(json.dumps(config))
    inflow = config["boundary_conditions"][0]["bc_values"]
    period, steps = inflow["t"][-1], config["simulation_parameters"]["number_of_time_pts_per_cardiac_cycle"] - 1

    fmu = tmp_path / "vmr.fmu"
    build_fmu(network_from_dict(config), fmu, source="vmr.json")
    run = simulate(fmu, inflow_signal(inflow["t"], inflow["Q"], CYCLES), stop_time=CYCLES * period, step=period / steps)
    fmu_csv = tmp_path / "fmu_run.csv"
    fmpy.util.write_csv(str(fmu_csv), run)

    caps_json = folder / "3d_cap_results.json"
    from_fmu = compare_files(fmu_csv, caps_json, network=network_json)
    assert from_fmu.pairs["aorta_outflow"] == "RCR_0"  # P_RCR_0 / Q_RCR_0 columns, paired by RCR values

    ours = waveforms_from_table(rom2fmu.simulate(config), network_caps(config, "vmr.json"), "rom2fmu.simulate")
    solver = compare_waveforms(ours, from_fmu.reference, from_fmu.pairs)
    for quantity in ("pressure", "flow"):
        for cap, metrics in getattr(solver.errors, quantity).items():
            assert getattr(from_fmu.errors, quantity)[cap] == pytest.approx(metrics, abs=TOLERANCE), (quantity, cap)
