"""`rom2fmu compare` end to end: the report directory, the result layouts it reads, bad input."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import svzerod  # the peer: its results are the 0D results compared here

from rom2fmu.cli import main
from rom2fmu.compare import compare_files

KEYS = ("pressure_avg", "flow_avg", "pressure_max", "flow_max", "pressure_sys", "flow_sys", "pressure_dia", "flow_dia")


@pytest.fixture(scope="module")
def case(shared_data, tmp_path_factory):
    """svZeroDSolver's result of VMR 0075_1001 written as its CSV, plus the input files."""
    folder = shared_data / "vmr_0075_1001"
    tmp = tmp_path_factory.mktemp("compare")
    network = folder / "0075_1001_standard_0d.json"
    config = json.loads(network.read_text())
    results = tmp / "results.csv"
    svzerod.simulate(config).to_csv(results, index=False)
    return {"dir": tmp, "network": network, "config": config, "results": results, "caps": folder / "3d_cap_results.json"}


def run(capsys, *argv) -> tuple[int, str, str]:
    code = main(["compare", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_report_directory(case, capsys):
    out = case["dir"] / "report"
    code, stdout, _ = run(capsys, case["results"], "--reference", case["caps"], "--network", case["network"], "-o", out)
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(KEYS) <= set(metrics)
    assert metrics["pressure_avg"] == pytest.approx(0.83, abs=0.005) and metrics["flow_avg"] == pytest.approx(1.43, abs=0.005)
    caps = metrics["caps"]
    assert set(caps) == {"inflow", "aorta_outflow", "btrunk_segs_final", "rt-carotid_segs_final",
                         "Lt-carotid_segs_final", "subclavian_segs_final"}
    assert caps["inflow"]["flow_avg"] is None and caps["inflow"]["pressure_avg"] > 0  # inlet flow excluded
    assert metrics["flow_avg"] == pytest.approx(np.mean([c["flow_avg"] for n, c in caps.items() if n != "inflow"]))
    assert metrics["pressure_max"] == pytest.approx(np.mean([c["pressure_max"] for c in caps.values()]))
    assert caps["aorta_outflow"]["model_cap"] == "RCR_0"
    md = (out / "metrics.md").read_text()
    assert "| **mean over caps** |  | **0.83** |" in md and "equal RCR values" in md
    for cap in caps:
        png = (out / f"cap_{cap}.png").read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert "| aorta_outflow | RCR_0 |" in stdout and "flow sign: outward" in stdout
    assert not list(case["dir"].glob(".report.*"))  # no temporary directory left behind


def test_fmu_output_layout_over_all_cycles(case):
    """An FMU run's CSV (time, P_<cap>, Q_<cap>, P_in, Q_in over every cycle) gives the same metrics."""
    config = dict(case["config"], simulation_parameters=dict(case["config"]["simulation_parameters"], output_all_cycles=True))
    df = svzerod.simulate(config)
    columns = {}
    for vessel in config["vessels"]:
        rows = df[df["name"] == vessel["vessel_name"]]
        columns["time"] = rows["time"].to_numpy()
        for end, name in vessel.get("boundary_conditions", {}).items():
            side = "in" if end == "inlet" else "out"
            columns[f"P_{name}"] = rows[f"pressure_{side}"].to_numpy()
            columns[f"Q_{name}" if end == "outlet" else "Q_in"] = rows[f"flow_{side}"].to_numpy()
            if end == "inlet":
                columns["P_in"] = columns[f"P_{name}"]
    assert columns["time"][-1] == pytest.approx(13 * 0.6451)
    fmu_csv = case["dir"] / "fmu_out.csv"
    pd.DataFrame(columns).to_csv(fmu_csv, index=False)
    from_fmu = compare_files(fmu_csv, case["caps"], network=case["network"])
    from_vessels = compare_files(case["results"], case["caps"], network=case["network"])
    for quantity in ("pressure", "flow"):
        for kind in ("avg", "max", "sys", "dia"):
            assert from_fmu.errors.mean(quantity, kind) == pytest.approx(from_vessels.errors.mean(quantity, kind), abs=1e-6)
    # without the network, the inlet is the cap whose pressure is P_in; the caps pair by a mapping file
    mapping = case["dir"] / "map.json"
    mapping.write_text(json.dumps({n: r for r, n in from_vessels.pairs.items()}))
    alone = compare_files(fmu_csv, case["caps"], mapping=mapping, period_s=0.6451)
    assert alone.model.inlet == "INFLOW"
    assert alone.errors.mean("flow", "avg") == pytest.approx(from_vessels.errors.mean("flow", "avg"), abs=1e-6)


def test_two_roms_and_branch_pressure_plot(case, capsys):
    """0D against 0D: itself gives zero error; a changed outlet resistance is measured."""
    out = case["dir"] / "self"
    code, _, _ = run(capsys, case["results"], "--reference", case["results"], "--network", case["network"],
                     "--reference-network", case["network"], "-o", out)
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert max(metrics[k] for k in KEYS) < 1e-9
    assert (out / "branch_pressure_systole.png").read_bytes()[:4] == b"\x89PNG"

    changed = json.loads(json.dumps(case["config"]))
    rcr0 = next(bc for bc in changed["boundary_conditions"] if bc["bc_name"] == "RCR_0")["bc_values"]
    rcr0["Rd"] *= 1.2
    changed_net = case["dir"] / "changed.json"
    changed_net.write_text(json.dumps(changed))
    changed_csv = case["dir"] / "changed.csv"
    svzerod.simulate(changed).to_csv(changed_csv, index=False)
    cmp = compare_files(changed_csv, case["results"], network=changed_net, reference_network=case["network"])
    assert "equal names" in cmp.pairing
    # raising the descending aorta's resistance by 20 % raises the mean pressure: several percent
    assert 2.0 < 100 * cmp.errors.mean("pressure", "avg") < 30.0
    assert cmp.model.branches.keys() == cmp.reference.branches.keys()


def _expect_error(capsys, case, out, *argv) -> str:
    (out / "keep.txt").parent.mkdir(parents=True, exist_ok=True)
    (out / "keep.txt").write_text("earlier report")
    code, _, err = run(capsys, *argv, "-o", out)
    assert code == 2
    assert err.startswith("rom2fmu: error: ") and "Traceback" not in err
    assert (out / "keep.txt").read_text() == "earlier report" and not (out / "metrics.json").exists()
    return err


def test_mapping_missing_a_cap(case, capsys):
    mapping = case["dir"] / "partial.json"
    mapping.write_text(json.dumps({"INFLOW": "inflow", "RCR_0": "aorta_outflow"}))
    err = _expect_error(capsys, case, case["dir"] / "bad1", case["results"], "--reference", case["caps"],
                        "--network", case["network"], "--mapping", mapping)
    assert f"{mapping}: reference caps btrunk_segs_final" in err and "missing from the mapping" in err


def test_mapping_with_unknown_cap_name(case, capsys):
    mapping = case["dir"] / "unknown.json"
    mapping.write_text(json.dumps({"INFLOW": "inflow", "RCR_0": "descending_aorta"}))
    err = _expect_error(capsys, case, case["dir"] / "bad2", case["results"], "--reference", case["caps"],
                        "--network", case["network"], "--mapping", mapping)
    assert f"{mapping}: 'RCR_0': maps to 'descending_aorta', not a cap of the reference" in err


def test_nan_in_reference(case, capsys):
    data = json.loads(case["caps"].read_text())
    data["flow"]["subclavian_segs_final"][7] = float("nan")
    bad = case["dir"] / "nan_caps.json"
    bad.write_text(json.dumps(data))  # json writes NaN, which json (and many tools) read back
    err = _expect_error(capsys, case, case["dir"] / "bad3", case["results"], "--reference", bad, "--network", case["network"])
    assert f"{bad}: flow.subclavian_segs_final: value nan at sample 7" in err


def test_wrong_columns_in_results(case, capsys):
    bad = case["dir"] / "wrong_columns.csv"
    pd.read_csv(case["results"]).rename(columns={"pressure_out": "p_out"}).to_csv(bad, index=False)
    err = _expect_error(capsys, case, case["dir"] / "bad4", bad, "--reference", case["caps"], "--network", case["network"])
    assert f"{bad}: header: columns name, time, flow_in, flow_out, pressure_in, p_out" in err


def test_results_of_another_network(case, capsys):
    bad = case["dir"] / "other.csv"
    df = pd.read_csv(case["results"])
    df[df["name"] != "branch6_seg2"].to_csv(bad, index=False)
    err = _expect_error(capsys, case, case["dir"] / "bad5", bad, "--reference", case["caps"], "--network", case["network"])
    assert f"{bad}: name: no rows for vessel 'branch6_seg2' (cap 'RCR_4')" in err


def test_svzerod_results_without_network(case, capsys):
    err = _expect_error(capsys, case, case["dir"] / "bad6", case["results"], "--reference", case["caps"])
    assert f"{case['results']}: svZeroDSolver results need the network" in err


def test_variable_based_results_give_the_same_metrics(case):
    config = dict(case["config"], simulation_parameters=dict(case["config"]["simulation_parameters"], output_variable_based=True))
    csv = case["dir"] / "variables.csv"
    svzerod.simulate(config).to_csv(csv, index=False)
    by_variable = compare_files(csv, case["caps"], network=case["network"])
    by_vessel = compare_files(case["results"], case["caps"], network=case["network"])
    for quantity in ("pressure", "flow"):
        for cap, metrics in getattr(by_vessel.errors, quantity).items():
            assert getattr(by_variable.errors, quantity)[cap] == pytest.approx(metrics, abs=1e-12)


def test_nan_in_results(case, capsys):
    bad = case["dir"] / "nan_results.csv"
    df = pd.read_csv(case["results"])
    df.loc[df.index[df["name"] == "branch3_seg0"][10], "pressure_out"] = float("nan")
    df.to_csv(bad, index=False)
    err = _expect_error(capsys, case, case["dir"] / "bad7", bad, "--reference", case["caps"], "--network", case["network"])
    assert f"{bad}: branch3_seg0: pressure_out: value nan at sample 10" in err


def test_output_that_is_a_file(case, capsys):
    target = case["dir"] / "report.txt"
    target.write_text("not a directory")
    code, _, err = run(capsys, case["results"], "--reference", case["caps"], "--network", case["network"], "-o", target)
    assert code == 2 and f"{target}: exists and is not a directory" in err and target.read_text() == "not a directory"
