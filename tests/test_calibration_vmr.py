"""Calibration against svZeroDCalibrator's own reference outputs (VMR 0104_0001, 0140_2001,
0080_0001, global schema) and side by side with svzerodcalibrator 3.2 (per-block schema)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.calibration import calibrate_file, calibrate_with_report
from rom2fmu.calibration.inputs import per_block_config

CASES = ("0104_0001", "0140_2001", "0080_0001")


def _load(shared_data: Path, case: str) -> tuple[dict, dict]:
    vmr = shared_data / "svzerod_cases" / "vmr"
    config = json.loads((vmr / "input" / f"{case}_calibrate_from_0d.json").read_text())
    reference = json.loads((vmr / "reference" / f"{case}_optimal_from_0d.json").read_text())
    return config, reference


def _parameters(config: dict) -> dict[tuple[str, str], list[float]]:
    """Every calibrated number of a network: (block, parameter) -> values."""
    out = {}
    for v in config["vessels"]:
        for key, value in v["zero_d_element_values"].items():
            out[(v["vessel_name"], key)] = [value]
    for j in config["junctions"]:
        for key, value in j.get("junction_values", {}).items():
            out[(j["junction_name"], key)] = list(value)
    return out


def _assert_same(ours: dict, reference: dict, rtol: float = 1e-6, atol_zero: float = 1e-12) -> int:
    """Every parameter within ``rtol`` relative (``atol_zero`` absolute where the reference is 0)."""
    mine, theirs = _parameters(ours), _parameters(reference)
    assert mine.keys() == theirs.keys()
    for key, ref in theirs.items():
        ref_a, got = np.array(ref), np.array(mine[key])
        tol = np.where(ref_a == 0.0, atol_zero, rtol * np.abs(ref_a))
        assert np.all(np.abs(got - ref_a) <= tol), (key, got, ref_a)
    return sum(len(v) for v in theirs.values())


@pytest.mark.parametrize("case", CASES)
def test_vmr_matches_reference_output(shared_data: Path, case: str) -> None:
    config, reference = _load(shared_data, case)
    lines = []
    before = json.dumps(config)
    ours, report = calibrate_with_report(config, on_iteration=lambda it: lines.append(it.line()))
    assert json.dumps(config) == before  # the input is not modified
    assert set(ours) == set(reference)  # y, dy, calibration_parameters removed
    assert [j["junction_type"] for j in ours["junctions"]] == [j["junction_type"] for j in reference["junctions"]]
    assert _assert_same(ours, reference) == len(config["vessels"]) * 4 + sum(
        3 * len(j["outlet_vessels"]) for j in reference["junctions"] if j["junction_type"] == "BloodVesselJunction")
    # all three stop on the tolerances well before their 20-iteration cap
    assert report.stopped_by == "tolerances" and report.iterations < config["calibration_parameters"]["maximum_iterations"]
    assert len(lines) == report.iterations and lines[0].startswith("iteration 1 | lambda 1.0e+00")
    assert report.residual_after < 1e-3 * report.residual_before


def test_calibrate_file_writes_the_network(shared_data: Path, tmp_path: Path) -> None:
    src = shared_data / "svzerod_cases" / "vmr" / "input" / "0104_0001_calibrate_from_0d.json"
    out = tmp_path / "calibrated.json"
    report = calibrate_file(src, out)
    _, reference = _load(shared_data, "0104_0001")
    _assert_same(json.loads(out.read_text()), reference)
    assert report.iterations == 9


def _svzerodcalibrator(config: dict, tmp_path: Path) -> dict:
    tool = Path(sys.executable).parent / "svzerodcalibrator"
    if not tool.exists():
        pytest.skip("svzerodcalibrator (PyPI svzerod 3.2) is not installed in the venv")
    src, dst = tmp_path / "in.json", tmp_path / "out.json"
    src.write_text(json.dumps(config))
    subprocess.run([str(tool), str(src), str(dst)], check=True, capture_output=True)
    return json.loads(dst.read_text())


def test_per_block_schema_matches_svzerodcalibrator(shared_data: Path, tmp_path: Path) -> None:
    config, _ = _load(shared_data, "0104_0001")
    converted = per_block_config(config)
    assert all(v["calibrate"] == ["R_poiseuille", "C", "L", "stenosis_coefficient"] for v in converted["vessels"])
    theirs = _svzerodcalibrator(converted, tmp_path)
    ours, report = calibrate_with_report(converted)
    assert [v.get("calibrate") for v in ours["vessels"]] == [v.get("calibrate") for v in theirs["vessels"]]
    assert _assert_same(ours, theirs) == report.parameters == 93


def test_per_block_schema_does_not_clamp(shared_data: Path, tmp_path: Path) -> None:
    """With every rate negated, C and L fit negative: 3.2 writes them as fitted (the global
    schema clamps them at 0), and so do we."""
    config, _ = _load(shared_data, "0104_0001")
    converted = dict(per_block_config(config), dy={k: [-x for x in v] for k, v in config["dy"].items()})
    theirs = _svzerodcalibrator(converted, tmp_path)
    ours = calibrate_with_report(converted)[0]
    _assert_same(ours, theirs)
    assert all(v["zero_d_element_values"]["L"] < 0.0 and v["zero_d_element_values"]["C"] < 0.0 for v in ours["vessels"])
    clamped = calibrate_with_report(dict(config, dy=converted["dy"]))[0]
    assert all(v["zero_d_element_values"]["L"] == 0.0 and v["zero_d_element_values"]["C"] == 0.0 for v in clamped["vessels"])
