"""Calibration inputs: the global schema's switches, the Jacobian of the block equations, and
bad input (one InputError naming the item, no output file)."""
from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rom2fmu.calibration import calibrate, calibrate_file, read_problem
from rom2fmu.calibration.inputs import per_block_config
from rom2fmu.calibration.residual import groups
from rom2fmu.errors import InputError

CASE = "0104_0001"
TOOL = Path(sys.executable).parent / "svzerodcalibrator"


@pytest.fixture(scope="module")
def config(shared_data: Path) -> dict:
    return json.loads((shared_data / "svzerod_cases" / "vmr" / "input" / f"{CASE}_calibrate_from_0d.json").read_text())


def _values(net: dict, key: str) -> np.ndarray:
    return np.array([v["zero_d_element_values"][key] for v in net["vessels"]])


def test_jacobian_is_the_derivative_of_the_residual(config: dict) -> None:
    """The dual-number Jacobian against central differences of the same block equations."""
    problem = read_problem(config)
    rng = np.random.default_rng(3)
    for group in groups(problem.blocks, problem.variables):
        if not group.fitted:
            continue
        scale = np.array([{"C": 1e-5, "stenosis_coefficient": 1e-3}.get(slot.name, 1.0) for slot in group.slots])
        values = group.start + rng.uniform(0.1, 1.0, group.start.shape) * scale
        jac = group.evaluate(values, problem.y, problem.dy).jacobian
        for a, k in enumerate(group.fitted):
            h = 1e-6 * np.maximum(np.abs(values[:, k]), 1e-8)
            up, down = values.copy(), values.copy()
            up[:, k] += h
            down[:, k] -= h
            fd = (group.evaluate(up, problem.y, problem.dy).residual
                  - group.evaluate(down, problem.y, problem.dy).residual) / (2 * h)
            scale = np.max(np.abs(fd)) + np.max(np.abs(jac[..., a]))
            assert scale > 0.0
            np.testing.assert_allclose(jac[..., a], fd, rtol=0, atol=1e-6 * scale)


def test_stenosis_off_matches_svzerodcalibrator(config: dict, tmp_path: Path) -> None:
    """calibrate_stenosis_coefficient false: S held at 0, same values as the peer's per-block run."""
    if not TOOL.exists():
        pytest.skip("svzerodcalibrator (PyPI svzerod 3.2) is not installed in the venv")
    cfg = dict(config, calibration_parameters=dict(config["calibration_parameters"], calibrate_stenosis_coefficient=False))
    ours = calibrate(cfg)
    assert np.all(_values(ours, "stenosis_coefficient") == 0.0)
    src, dst = tmp_path / "in.json", tmp_path / "out.json"
    src.write_text(json.dumps(per_block_config(cfg)))
    subprocess.run([str(TOOL), str(src), str(dst)], check=True, capture_output=True)
    theirs = json.loads(dst.read_text())
    for key in ("R_poiseuille", "C", "L"):
        np.testing.assert_allclose(_values(ours, key), _values(theirs, key), rtol=1e-6)


def test_capacitance_to_zero_writes_zero_and_keeps_the_rest(config: dict) -> None:
    cfg = dict(config, calibration_parameters=dict(config["calibration_parameters"], set_capacitance_to_zero=True))
    zeroed, full = calibrate(cfg), calibrate(config)
    assert np.all(_values(zeroed, "C") == 0.0) and np.all(_values(full, "C") > 0.0)
    for key in ("R_poiseuille", "L", "stenosis_coefficient"):
        np.testing.assert_array_equal(_values(zeroed, key), _values(full, key))
    with pytest.raises(InputError, match="set_capacitance_to_zero"):
        per_block_config(cfg)


def test_per_block_schema_holds_unlisted_parameters(config: dict) -> None:
    """Only R fitted: C, L, S keep their input values (all 0 here), R absorbs the losses."""
    cfg = per_block_config(config)
    cfg["vessels"] = [dict(v, calibrate=["R_poiseuille"]) for v in cfg["vessels"]]
    cfg["junctions"] = [{k: v for k, v in j.items() if k != "calibrate"} for j in cfg["junctions"]]
    out = calibrate(cfg)
    for key in ("C", "L", "stenosis_coefficient"):
        assert np.all(_values(out, key) == 0.0)
    assert np.all(_values(out, "R_poiseuille") != 0.0)
    assert all(j["junction_values"]["R_poiseuille"] == [0.0] * len(j["outlet_vessels"])
               for j in out["junctions"] if j["junction_type"] == "BloodVesselJunction")


def _broken(config: dict, how: str) -> dict:
    cfg = copy.copy(config)
    cfg["y"], cfg["dy"] = dict(config["y"]), dict(config["dy"])
    name = "pressure:branch0_seg0:J0"
    if how == "missing":
        del cfg["y"][name]
    elif how == "unequal":
        cfg["dy"][name] = cfg["dy"][name][:-1]
    elif how == "nan":
        cfg["y"][name] = list(cfg["y"][name])
        cfg["y"][name][7] = float("nan")
    elif how == "unknown":
        cfg = per_block_config(cfg)
        cfg["vessels"] = [dict(v, calibrate=["R_poiseuille", "R"]) for v in cfg["vessels"]]
    elif how == "mixed":
        cfg = per_block_config(cfg)
        cfg["calibration_parameters"] = dict(cfg["calibration_parameters"], set_capacitance_to_zero=False)
    elif how == "none":
        cfg = per_block_config(cfg)
        cfg["vessels"] = [dict(v, calibrate=[]) for v in cfg["vessels"]]
        cfg["junctions"] = [dict(j, calibrate=[]) for j in cfg["junctions"]]
    elif how == "flat":  # no flow through branch0_seg0 at all: its R cannot be identified
        for var in ("flow:INFLOW:branch0_seg0", "flow:branch0_seg0:J0"):
            cfg["y"][var] = [0.0] * len(cfg["y"][var])
            cfg["dy"][var] = [0.0] * len(cfg["dy"][var])
    return cfg


@pytest.mark.parametrize("how, message", [
    ("missing", r"y\['pressure:branch0_seg0:J0'\]: missing"),
    ("unequal", r"dy\['pressure:branch0_seg0:J0'\]: has 99 observations but y\['pressure:INFLOW:branch0_seg0'\] has 100"),
    ("nan", r"y\['pressure:branch0_seg0:J0'\]\[7\]: observation nan is not finite"),
    ("unknown", r"vessel 'branch0_seg0'.calibrate: 'R' is no parameter of a BloodVessel"),
    ("mixed", r"calibration_parameters: 'set_capacitance_to_zero' belongs to the global schema"),
    ("none", r"no parameter is selected for calibration"),
    ("flat", r"block 'branch0_seg0': parameter 'R_poiseuille' has no effect on the residual"),
])
def test_bad_input_names_the_item(config: dict, tmp_path: Path, how: str, message: str) -> None:
    src, out = tmp_path / "in.json", tmp_path / "out.json"
    src.write_text(json.dumps(_broken(config, how)))
    with pytest.raises(InputError, match=message) as err:
        calibrate_file(src, out)
    assert str(err.value).startswith(f"{src}: ")
    assert "\n" not in str(err.value) and not out.exists()
