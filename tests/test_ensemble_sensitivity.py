"""Sobol indices (SALib) of an ensemble against the analytic ones: a steady flow Q through a
vessel of resistance R1 into an outlet resistance R2, so the inlet pressure is Q (R1 + R2), a sum
of independent terms whose indices are their shares of the variance, S1 = ST; the vessel's
inductance does nothing at a steady flow (S = 0). Then the files and the command."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

import rom2fmu.ensemble as ens
from rom2fmu.cli import main
from rom2fmu.errors import InputError

pytest.importorskip("SALib")

Q, R1, R2 = 5.0, 1000.0, 1000.0
VARY = ["V0.R_poiseuille=uniform(0.9,1.1)", "OUT.R=uniform(0.5,1.5)", "V0.L=uniform(0.5,1.5)"]


def series() -> dict:
    return {
        "simulation_parameters": {"number_of_cardiac_cycles": 1, "number_of_time_pts_per_cardiac_cycle": 11},
        "boundary_conditions": [
            {"bc_name": "INFLOW", "bc_type": "FLOW", "bc_values": {"Q": [Q, Q], "t": [0.0, 1.0]}},
            {"bc_name": "OUT", "bc_type": "RESISTANCE", "bc_values": {"R": R2, "Pd": 0.0}}],
        "vessels": [{"vessel_id": 0, "vessel_name": "V0", "vessel_length": 1.0, "zero_d_element_type": "BloodVessel",
                     "zero_d_element_values": {"R_poiseuille": R1, "C": 0.0, "L": 1.0},
                     "boundary_conditions": {"inlet": "INFLOW", "outlet": "OUT"}}],
        "junctions": [],
    }


@pytest.fixture(scope="module")
def result():
    return ens.sensitivity(series(), VARY, n=512, seed=3)


def test_indices_are_the_shares_of_the_variance(result):
    # Var of a uniform(a, b) factor is (b - a)^2 / 12: Var(P_in) = Q^2 (R1^2 0.2^2 + R2^2 1^2) / 12
    v1, v2 = (Q * R1 * 0.2) ** 2 / 12, (Q * R2 * 1.0) ** 2 / 12
    expected = {"V0.R_poiseuille": v1 / (v1 + v2), "OUT.R": v2 / (v1 + v2), "V0.L": 0.0}  # 0.038, 0.962, 0
    for output in ("P_INFLOW_mean", "P_INFLOW_max", "P_INFLOW_min"):
        idx = result.indices(output)
        for name, s in expected.items():
            for order in ("S1", "ST"):
                assert abs(idx.loc[name, order] - s) <= idx.loc[name, f"{order}_conf"] + 0.02, (output, name, order)
        assert idx.loc["OUT.R", "S1"] > 10 * idx.loc["V0.R_poiseuille", "S1"]
    out = result.indices("P_OUT_mean")  # the outlet's pressure is Q R2: only R2 matters
    assert abs(out.loc["OUT.R", "S1"] - 1.0) <= out.loc["OUT.R", "S1_conf"] + 0.02
    assert abs(out.loc["V0.R_poiseuille", "ST"]) <= 1e-9
    assert len(result.ensemble.errors) == 512 * (3 + 2)
    assert {"Q_INFLOW_mean", "Q_OUT_max"} <= set(result.constant)  # the prescribed flow does not vary
    assert result.indices("Q_INFLOW_mean")["S1"].isna().all()


def test_the_files(result, tmp_path):
    folder = result.write(tmp_path / "sobol")
    assert sorted(p.name for p in folder.iterdir()) == ["ensemble.json", "ensemble.parquet", "indices.csv",
                                                         "indices.json", "sobol.png"]
    table = pd.read_csv(folder / "indices.csv")
    assert list(table.columns) == ["output", "parameter", "S1", "S1_conf", "ST", "ST_conf"]
    line = table[(table["output"] == "P_INFLOW_mean") & (table["parameter"] == "OUT.R")].iloc[0]
    assert line["ST"] == pytest.approx(result.indices("P_INFLOW_mean").loc["OUT.R", "ST"], rel=1e-5)
    record = json.loads((folder / "indices.json").read_text())
    assert record["vary"] == VARY and record["base_samples"] == 512 and record["rows"] == 2560
    assert record["indices"]["Q_INFLOW_mean"]["OUT.R"]["S1"] is None
    assert (folder / "sobol.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(pd.read_parquet(folder / "ensemble.parquet")) == 2560
    with pytest.raises(InputError, match="plot=P_NOPE_\\*: matches no output"):
        result.write(tmp_path / "other", plot_outputs=["P_NOPE_*"])
    assert not (tmp_path / "other").exists()


@pytest.mark.parametrize("args, said", [
    (["--vary", "OUT.R=uniform(0.5,1.5)", "-n", "64"], "at least two specs"),
    (["--vary", "OUT.R=uniform(0.5,1.5)", "--vary", "V0.L=uniform(0.5,1.5)", "-n", "100"], "power of two"),
    (["--vary", "OUT.R=uniform(0.5,1.5)", "--vary", "V9.L=uniform(0.5,1.5)", "-n", "64"], "'V9' matches no block"),
    (["--vary", "OUT.R=uniform(0.5,1.5)", "--vary", "V*.Q=uniform(0.5,1.5)", "-n", "64"], "have no value 'Q'"),
    (["--vary", "OUT.R=gamma(1,2)", "--vary", "V0.L=uniform(0.5,1.5)", "-n", "64"], "unknown distribution 'gamma'"),
    (["--vary", "OUT.R=normal(1,0.5)", "--vary", "V0.L=uniform(0.5,1.5)", "-n", "64"], "negative"),
])
def test_bad_input_exits_2_naming_the_spec_and_writes_nothing(tmp_path, capsys, args, said):
    net = tmp_path / "net.json"
    net.write_text(json.dumps(series()))
    out = tmp_path / "sobol"
    assert main(["sensitivity", str(net), *args, "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err
    assert not out.exists()


def test_the_command(tmp_path, capsys):
    net = tmp_path / "net.json"
    net.write_text(json.dumps(series()))
    args = ["sensitivity", str(net), *sum((["--vary", v] for v in VARY), []), "-n", "64", "--seed", "1",
            "--plot", "P_*", "--scheduler", "none", "-o", str(tmp_path / "sobol"), "--quiet"]
    assert main(args) == 0
    table = pd.read_csv(tmp_path / "sobol" / "indices.csv")
    top = table[table["output"] == "P_INFLOW_mean"].set_index("parameter")["ST"].idxmax()
    assert top == "OUT.R"
    assert "indices of" in capsys.readouterr().out
    assert np.isfinite(table[table["output"] == "P_OUT_mean"]["S1"]).all()
