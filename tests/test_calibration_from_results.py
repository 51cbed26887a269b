"""Calibration data from a simulation result (issue 19 item 2): the degrees of freedom read
from each result layout, mapped along branches, and a network tuned to a result recovering it."""
from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import rom2fmu
from rom2fmu.calibration import calibrate_from_results, calibrate_with_report
from rom2fmu.calibration.from_results import with_observations
from rom2fmu.errors import InputError

CASE = "0104_0001"


@pytest.fixture(scope="module")
def networks(shared_data: Path) -> tuple[dict, dict]:
    """(the VMR network with its parameters zeroed, the same network with the reference's
    calibrated parameters), both run for 2 cycles of 200 points."""
    vmr = shared_data / "svzerod_cases" / "vmr"
    start = json.loads((vmr / "input" / f"{CASE}_calibrate_from_0d.json").read_text())
    truth = json.loads((vmr / "reference" / f"{CASE}_optimal_from_0d.json").read_text())
    sim = dict(truth["simulation_parameters"], number_of_cardiac_cycles=2, number_of_time_pts_per_cardiac_cycle=200)
    start = {k: v for k, v in start.items() if k not in ("y", "dy")}
    return dict(start, simulation_parameters=sim), dict(truth, simulation_parameters=sim)


@pytest.fixture(scope="module")
def results(networks) -> dict[str, object]:
    truth = networks[1]
    out = {}
    for layout in ("vessel", "variable"):
        net = copy.deepcopy(truth)
        net["simulation_parameters"].update(output_variable_based=layout == "variable", output_derivative=True)
        out[layout] = rom2fmu.simulate(net)
    return out


def test_every_layout_gives_the_same_observations(networks, results, tmp_path: Path) -> None:
    start = networks[0]
    by_variable = with_observations(start, results["variable"])
    by_vessel = with_observations(start, results["vessel"])
    csv = tmp_path / "results.csv"
    results["vessel"].write_csv(csv)
    from_csv = with_observations(start, csv)
    df = results["vessel"].to_pandas()
    oned = pd.concat([pd.DataFrame({"time_s": df["time"], "segment": df["name"], "end": end,
                                    "flow_ml_s": df[f"flow_{side}"], "pressure_barye": df[f"pressure_{side}"]})
                      for end, side in (("inlet", "in"), ("outlet", "out"))])
    from_oned = with_observations(start, oned)
    assert len(by_variable["y"]) == 72 and by_variable["y"].keys() == by_vessel["y"].keys()
    for var, values in by_variable["y"].items():
        assert len(values) == 200
        np.testing.assert_allclose(by_vessel["y"][var], values, rtol=1e-12, atol=0)
        np.testing.assert_allclose(from_csv["y"][var], values, rtol=1e-12, atol=0)
        np.testing.assert_allclose(from_oned["y"][var], values, rtol=1e-12, atol=0)
        np.testing.assert_allclose(by_vessel["dy"][var], by_variable["dy"][var], rtol=1e-12, atol=0)
    # without a derivative column dy is the finite-difference derivative of y
    t = results["variable"].where("pressure:branch0_seg0:J0")["time"]
    np.testing.assert_allclose(from_oned["dy"]["pressure:branch0_seg0:J0"],
                               np.gradient(from_oned["y"]["pressure:branch0_seg0:J0"], t, edge_order=2), rtol=1e-12)


def test_tuned_network_reproduces_the_result(networks, results) -> None:
    """Calibrating the zeroed network to the result of the reference parameters: the tuned
    network reproduces the result within 0.2 % of the pulse pressure (0.11 % measured; the
    finite-difference derivatives of 200 samples per cycle limit it), where a network with a
    token resistance (1e-3) everywhere misses it by 39 %."""
    start, truth = networks
    table = results["vessel"]
    plain = type(table)({k: v for k, v in table.columns.items() if not k.startswith("d_")})
    tuned, report = calibrate_with_report(with_observations(start, plain))
    assert report.stopped_by == "tolerances" and report.residual_after < 1e-2 * report.residual_before
    again = rom2fmu.simulate(tuned)
    for column in ("pressure_in", "pressure_out", "flow_in", "flow_out"):
        ref = table[column]
        assert np.max(np.abs(again[column] - ref)) < 2e-3 * np.ptp(ref), column
    ours = {v["vessel_name"]: v["zero_d_element_values"] for v in tuned["vessels"]}
    for v in truth["vessels"]:
        assert ours[v["vessel_name"]]["L"] == pytest.approx(v["zero_d_element_values"]["L"], rel=2e-2)


def test_mapping_along_branches_interpolates_in_length(networks) -> None:
    """A result on one segment per branch: each of our segment ends gets the value at its
    fraction of the branch length, here a linear profile known in closed form."""
    start = networks[0]
    branches: dict[str, float] = {}
    for v in start["vessels"]:
        b = v["vessel_name"].rsplit("_seg", 1)[0]
        branches[b] = branches.get(b, 0.0) + v["vessel_length"]
    inflow = start["boundary_conditions"][0]["bc_values"]["t"]
    t = np.linspace(0.0, inflow[-1] - inflow[0], 11)  # one cycle: all samples are observations
    rows = []
    for b, k in zip(branches, range(len(branches))):
        rows.append(pd.DataFrame({"name": f"{b}_seg0", "time": t, "flow_in": 10.0 + k + t, "flow_out": 10.0 + k,
                                  "pressure_in": 1e5 + 0 * t, "pressure_out": 9e4 + 1e3 * t}))
    coarse = {"vessels": [{"vessel_name": f"{b}_seg0", "vessel_length": length} for b, length in branches.items()]}
    obs = with_observations(start, pd.concat(rows), results_network=coarse)
    x = 0.0
    for v in start["vessels"]:
        b, seg = v["vessel_name"].rsplit("_seg", 1)
        if seg == "0":
            x = 0.0
        k = list(branches).index(b)
        for f, node in ((x, "in"), (x + v["vessel_length"], "out")):
            f /= branches[b]
            name = [n for n in obs["y"] if n.startswith("flow:") and
                    (n.endswith(f":{v['vessel_name']}") if node == "in" else n.startswith(f"flow:{v['vessel_name']}:"))][0]
            np.testing.assert_allclose(obs["y"][name], (1 - f) * (10.0 + k + t) + f * (10.0 + k), rtol=1e-12)
            np.testing.assert_allclose(obs["y"][name.replace("flow", "pressure", 1)], (1 - f) * 1e5 + f * (9e4 + 1e3 * t),
                                       rtol=1e-12)
            np.testing.assert_allclose(obs["dy"][name], (1 - f) * 1.0, rtol=1e-9, atol=1e-9)
        x += v["vessel_length"]


def test_result_of_another_network_is_refused_without_its_network(networks) -> None:
    df = pd.DataFrame({"name": "other_seg0", "time": [0.0, 0.5, 1.0], "flow_in": 1.0, "flow_out": 1.0,
                       "pressure_in": 1.0, "pressure_out": 1.0})
    with pytest.raises(InputError, match="no rows for the inlet of 'branch0_seg0'"):
        with_observations(networks[0], df, source="other.csv")


def test_calibrate_from_results_files(networks, results, tmp_path: Path) -> None:
    """The file entry point (the CLI's): same values as the in-memory path, written atomically."""
    net, csv, out = tmp_path / "net.json", tmp_path / "results.csv", tmp_path / "tuned.json"
    net.write_text(json.dumps(networks[0]))
    results["vessel"].write_csv(csv)
    report = calibrate_from_results(net, csv, out)
    expected, _ = calibrate_with_report(with_observations(networks[0], results["vessel"]))
    written = json.loads(out.read_text())
    assert report.stopped_by == "tolerances" and "y" not in written
    for a, b in zip(written["vessels"], expected["vessels"]):
        for key, value in b["zero_d_element_values"].items():
            assert a["zero_d_element_values"][key] == pytest.approx(value, rel=1e-10, abs=1e-300)
    with pytest.raises(InputError, match="not both"):
        calibrate_from_results(net, csv, tmp_path / "never.json", results_network=net, deck=tmp_path / "x.in")
    assert not (tmp_path / "never.json").exists()


def test_only_the_last_cycle_is_observed(networks) -> None:
    """A result over two cycles of the network's inflow period: the window (T, 2T]."""
    start = networks[0]
    inflow = start["boundary_conditions"][0]["bc_values"]["t"]
    period = inflow[-1] - inflow[0]
    t = np.linspace(0.0, 2 * period, 21)
    df = pd.concat([pd.DataFrame({"name": v["vessel_name"], "time": t, "flow_in": t * t, "flow_out": t * t,
                                  "pressure_in": 1e5 + t, "pressure_out": 1e5 + t}) for v in start["vessels"]])
    obs = with_observations(start, df)
    np.testing.assert_allclose(obs["y"]["flow:INFLOW:branch0_seg0"], t[11:] ** 2, rtol=1e-12)
    # the derivative is taken over the whole result, then windowed: exact for a quadratic
    np.testing.assert_allclose(obs["dy"]["flow:INFLOW:branch0_seg0"], 2 * t[11:], rtol=1e-12)
