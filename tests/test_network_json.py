"""Reading svZeroDSolver JSON: round trip, and one clear error (exit code 2) per kind of bad input."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from rom2fmu.errors import InputError
from rom2fmu.network.svzerod_json import load_network, network_from_dict, network_to_dict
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
    # issue 21: physical signs and ranges, with the block and field named
    "negative R": (lambda c: c["vessels"][1]["zero_d_element_values"].update(R_poiseuille=-1.0),
                   r"vessel 'branch1_seg0'.R_poiseuille: -1.0 is negative"),
    "negative C": (lambda c: c["boundary_conditions"][1]["bc_values"].update(C=-1e-4),
                   r"boundary condition 'RCR_0'.C: -0.0001 is negative"),
    "negative L": (lambda c: c["vessels"][0]["zero_d_element_values"].update(L=-2.0), r"'branch0_seg0'.L: -2.0 is negative"),
    "density": (lambda c: c["simulation_parameters"].update(density=-1.06), r"simulation_parameters.density: -1.06 must be positive"),
    "viscosity": (lambda c: c["simulation_parameters"].update(viscosity=0), r"simulation_parameters.viscosity: 0 must be positive"),
    "rho_infty": (lambda c: c["simulation_parameters"].update(rho_infty=-1), r"rho_infty: -1 is outside \[0, 1\]"),
    "cycle error 200": (lambda c: c["simulation_parameters"].update(sim_cycle_to_cycle_percent_error=200),
                        r"sim_cycle_to_cycle_percent_error: 200 must be above 0 and below 100"),
    "cycle error 0": (lambda c: c["simulation_parameters"].update(sim_cycle_to_cycle_percent_error=0),
                      r"sim_cycle_to_cycle_percent_error: 0 must be above 0"),
    "coupled points": (lambda c: c["simulation_parameters"].update(coupled_simulation=True, number_of_time_pts=1),
                       r"number_of_time_pts: must be at least 2"),
    "tolerance": (lambda c: c["simulation_parameters"].update(absolute_tolerance=0.0), r"absolute_tolerance: 0.0 must be positive"),
    "huge count": (lambda c: c["simulation_parameters"].update(number_of_cardiac_cycles=1e300),
                   r"number_of_cardiac_cycles: expected an integer up to 2147483647"),
    "huge integer": (lambda c: c["vessels"][0]["zero_d_element_values"].update(C=10**400), r"'branch0_seg0'.C: value 1000.* is not finite"),
    # unknown keys at every level, with the nearest valid name
    "top-level typo": (lambda c: c.update(junction=c.pop("junctions")),
                       r"top level: unknown key 'junction' \(did you mean 'junctions'\?\)"),
    "simulation typo": (lambda c: c["simulation_parameters"].update(rho_infinity=0.5),
                        r"simulation_parameters: unknown key 'rho_infinity' \(did you mean 'rho_infty'\?\)"),
    "vessel typo": (lambda c: c["vessels"][0].update(vessel_lenght=1.0),
                    r"vessel 'branch0_seg0': unknown key 'vessel_lenght' \(did you mean 'vessel_length'\?\)"),
    "vessel end typo": (lambda c: c["vessels"][0]["boundary_conditions"].update(inlets="INFLOW"),
                        r"boundary_conditions: unknown key 'inlets' \(did you mean 'inlet'\?\)"),
    "condition typo": (lambda c: c["boundary_conditions"][1].update(bc_value={}),
                       r"boundary condition 'RCR_0': unknown key 'bc_value' \(did you mean 'bc_values'\?\)"),
    "junction typo": (lambda c: c["junctions"][0].update(junction_typ="NORMAL_JUNCTION"),
                      r"junction 'J0': unknown key 'junction_typ' \(did you mean 'junction_type'\?\)"),
    "type typo": (lambda c: c["boundary_conditions"][1].update(bc_type="RCRR"), r"unknown bc_type 'RCRR' \(did you mean 'RCR'\?\)"),
    # names safe as CSV fields and file-name parts
    "comma name": (lambda c: rename_vessel(c, 1, "branch1,seg0"), r"vessel_name: name 'branch1,seg0' holds ','"),
    "newline name": (lambda c: rename_vessel(c, 1, "branch1\nseg0"), r"holds '\\n'"),
    "path name": (lambda c: c["junctions"][0].update(junction_name="../J0"), r"junction_name: name '../J0' holds '/'"),
    "name as list": (lambda c: rename_vessel(c, 1, ["a"]), r"vessel_name: expected a non-empty name, got \['a'\]"),
    # topology
    "dangling id": (lambda c: c["junctions"][0].update(outlet_vessels=[1, 7]), r"'outlet_vessels' names vessel id 7, which no vessel has"),
    "id as list": (lambda c: c["junctions"][0].update(outlet_vessels=[1, [2]]), r"names vessel id \[2\], which no vessel has"),
    "listed twice": (lambda c: c["junctions"][0].update(outlet_vessels=[1, 1, 2]), r"junction 'J0' lists 'branch1_seg0' twice"),
    "loop onto itself": (lambda c: c["junctions"][0].update(outlet_vessels=[0, 1, 2]),
                         r"junction 'J0' has 'branch0_seg0' as inlet and outlet"),
    "island loop": (lambda c: add_loop(c), r"vessel 'loop_a' belongs to a part of the network with no boundary condition"),
}


def rename_vessel(config: dict, index: int, name) -> None:
    config["vessels"][index]["vessel_name"] = name


def add_loop(config: dict) -> None:
    """Two vessels feeding each other through two junctions, attached to nothing else."""
    values = dict(config["vessels"][0]["zero_d_element_values"])
    for vid, name in ((10, "loop_a"), (11, "loop_b")):
        config["vessels"].append({"vessel_id": vid, "vessel_name": name, "zero_d_element_type": "BloodVessel",
                                  "zero_d_element_values": values})
    config["junctions"] += [
        {"junction_name": "JL0", "junction_type": "NORMAL_JUNCTION", "inlet_vessels": [10], "outlet_vessels": [11]},
        {"junction_name": "JL1", "junction_type": "NORMAL_JUNCTION", "inlet_vessels": [11], "outlet_vessels": [10]},
    ]


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_the_item(case):
    change, message = BAD[case]
    with pytest.raises(InputError, match=message):
        network_from_dict(mutate(change), source="net.json")


def test_network_file_not_utf8_says_so(tmp_path):
    path = tmp_path / "net.json"
    path.write_bytes(json.dumps(small()).replace("branch1_seg0", "branch1_s\u00e9g0").encode("latin-1"))
    with pytest.raises(InputError, match=r"net.json: the network file is not UTF-8 text \(byte 0xe9 on line 1\); "
                                         "save it as UTF-8"):
        load_network(path)
    path.write_text(json.dumps(small()), encoding="utf-16")
    with pytest.raises(InputError, match="is not UTF-8 text"):
        load_network(path)


def test_a_key_given_twice_is_refused_comments_may_repeat(tmp_path):
    path = tmp_path / "net.json"
    text = json.dumps(small())
    path.write_text(text.replace('"junctions":', '"_c": 1, "_c": 2, "junctions":', 1))
    assert load_network(path).extra == {"_c": 2}
    path.write_text(text.replace('"R_poiseuille":', '"R_poiseuille": 1.0, "R_poiseuille":', 1))
    with pytest.raises(InputError, match=r"net.json: key 'R_poiseuille' appears twice in one JSON object"):
        load_network(path)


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
