"""Reading svZeroDSolver JSON: round trip, and one clear error (exit code 2) per kind of bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rom2fmu.errors import InputError
from rom2fmu.network.svzerod_json import network_from_dict, network_to_dict
from testkit.trees import binary_tree


def small() -> dict:
    return binary_tree(2, pts_per_cycle=21, cycles=1)


def test_round_trip_keeps_everything(shared_data):
    for path in sorted((shared_data / "svzerod_cases").glob("*.json")):
        raw = json.loads(path.read_text())
        try:
            net = network_from_dict(raw)
        except InputError:
            continue
        again = network_from_dict(network_to_dict(net))
        assert again == net, path.name


def mutate(change) -> dict:
    config = small()
    change(config)
    return config


BAD = {
    "unknown key": (lambda c: c["vessels"][0]["zero_d_element_values"].update(Rx=1.0),
                    "vessel 'branch0_seg0'.*unknown parameter 'Rx'"),
    "missing key": (lambda c: c["boundary_conditions"][1]["bc_values"].pop("Rd"),
                    "boundary condition 'RCR_0'.*missing required parameter 'Rd'"),
    "unknown type": (lambda c: c["boundary_conditions"][1].update(bc_type="WINDKESSEL"),
                     "unknown bc_type 'WINDKESSEL'"),
    "unknown condition": (lambda c: c["vessels"][1]["boundary_conditions"].update(outlet="NOPE"),
                          "names 'NOPE'.*no block"),
    "disconnected": (lambda c: c["junctions"][0].update(outlet_vessels=[1]), "no inlet connection"),
    "doubly driven": (lambda c: c["vessels"][1].setdefault("boundary_conditions", {}).update(inlet="RCR_1"),
                      "2 inlet connections|connected 2 times"),
    "period": (lambda c: c["simulation_parameters"].update(cardiac_period=0.8), "inconsistent cardiac cycle period"),
    "non-finite": (lambda c: c["vessels"][0]["zero_d_element_values"].update(R_poiseuille=float("nan")),
                   "not finite"),
    "bad simulation parameter": (lambda c: c["simulation_parameters"].update(number_of_cardiac_cycles=1.5),
                                 "expected an integer"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_the_item(case):
    change, message = BAD[case]
    with pytest.raises(InputError, match=message):
        network_from_dict(mutate(change), source="net.json")


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rom2fmu.cli", *args], capture_output=True, text=True)


def test_cli_invalid_json_says_line_and_column(tmp_path):
    bad = tmp_path / "net.json"
    bad.write_text('{\n  "simulation_parameters": {,\n}')
    out = tmp_path / "out.csv"
    proc = run_cli("simulate", str(bad), "-o", str(out))
    assert proc.returncode == 2
    assert "line 2, column 29" in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_cli_newton_divergence_is_a_clean_error(tmp_path):
    config = small()
    config["simulation_parameters"]["maximum_nonlinear_iterations"] = 1
    config["vessels"][0]["zero_d_element_values"]["stenosis_coefficient"] = 10.0
    path = tmp_path / "net.json"
    path.write_text(json.dumps(config))
    out = tmp_path / "out.csv"
    proc = run_cli("simulate", str(path), "-o", str(out))
    assert proc.returncode == 2
    assert "did not converge at t = " in proc.stderr and "in block '" in proc.stderr
    assert "Traceback" not in proc.stderr and not out.exists()


def test_cli_simulate_writes_the_reference_csv_layout(tmp_path):
    path = tmp_path / "net.json"
    path.write_text(json.dumps(small()))
    out = tmp_path / "out.csv"
    assert run_cli("simulate", str(path), "-o", str(out), "--quiet").returncode == 0
    lines = out.read_text().splitlines()
    assert lines[0] == "name,time,flow_in,flow_out,pressure_in,pressure_out"
    assert len(lines) == 1 + 3 * 21
    assert lines[1].startswith("branch0_seg0,0.0000000000000000e+00,")
