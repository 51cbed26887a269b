"""The generated stenosed tube's 0D model tuned to its own 1D result
(``examples/calibrate_0d_to_1d.py``): cap errors of the 0D against the 1D before and after.
About a minute (both models built from the surface, the 1D run over 8 cycles): heavy."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "calibrate_0d_to_1d.py"


@pytest.mark.benchmark_heavy
def test_stenosed_tube_tuned_to_its_1d_model(tmp_path: Path) -> None:
    spec = importlib.util.spec_from_file_location("calibrate_0d_to_1d", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.main([str(tmp_path), "--case", "stenosis"]) == 0
    fig = json.loads((tmp_path / "figures.json").read_text())
    before, after = fig["before"], fig["after"]
    # measured: mean pressure error 0.26 -> 0.12 %, peak 0.82 -> 0.64 %, mean flow 0.08 -> 0.08 %
    assert after["pressure"]["avg"] < 0.6 * before["pressure"]["avg"]
    assert after["pressure"]["max"] < before["pressure"]["max"]
    assert after["flow"]["avg"] < 0.15
    tuned = json.loads((tmp_path / "tuned" / "network.json").read_text())
    # the stenosis segment keeps by far the largest loss coefficient
    losses = {v["vessel_name"]: v["zero_d_element_values"]["stenosis_coefficient"] for v in tuned["vessels"]}
    assert max(losses, key=losses.get) == "branch0_seg1" and losses["branch0_seg1"] > 10 * max(
        abs(x) for k, x in losses.items() if k != "branch0_seg1")
