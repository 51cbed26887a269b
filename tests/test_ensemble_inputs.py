"""Ensemble inputs: parameter paths and patterns, ``--vary`` specs, designs, and the bad input
each refuses with an ``InputError`` naming the column or spec and the fix."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import rom2fmu
import rom2fmu.ensemble as ens
from rom2fmu.errors import InputError
from rom2fmu.pipeline import as_network
from testkit.trees import binary_tree


@pytest.fixture(scope="module")
def net():
    return as_network(binary_tree(3, outlets=["RCR", "RESISTANCE"], stenosis=0.01, pts_per_cycle=51, cycles=1))


def paths(net, column):
    return [r.path for r in ens.resolve(net, column)]


def test_paths_and_patterns_resolve(net):
    assert paths(net, "RCR_0.Rd") == ["RCR_0.Rd"]
    assert paths(net, "RCR_*.Rd") == ["RCR_0.Rd", "RCR_2.Rd"]
    assert paths(net, "branch?_seg0.stenosis_coefficient") == [f"branch{i}_seg0.stenosis_coefficient" for i in range(7)]
    assert paths(net, "INFLOW.scale") == ["INFLOW.scale"]
    assert paths(net, "*.R") == ["RESISTANCE_1.R", "RESISTANCE_3.R"]  # only resistances have R


@pytest.mark.parametrize("column, said", [
    ("RCR_9.Rd", "matches no block"),
    ("RCX_*.Rd", "the pattern 'RCX_*' matches no block"),
    ("RCR_0.Rq", "have no value 'Rq'; use one of C, Pd, Rd, Rp"),
    ("*.C", "ambiguous: 'C' of BloodVessel and RCR blocks"),
    ("RCR_0", "not a parameter path"),
    ("RCR_0.Rd[1]", "a single value; drop the [1]"),
    ("branch0_seg0.scale", "have no value 'scale'"),
])
def test_bad_columns_name_the_column_and_the_fix(net, column, said):
    with pytest.raises(InputError, match="column") as err:
        ens.resolve(net, column)
    assert said in str(err.value) and column.split(".")[0].split("[")[0] in str(err.value)


def test_a_time_series_cannot_be_set_as_a_number():
    config = binary_tree(2, outlets="CORONARY", pts_per_cycle=51, cycles=1)
    with pytest.raises(InputError, match="time series .* .scale"):
        ens.resolve(as_network(config), "CORONARY_0.Pim")


def test_two_columns_setting_one_parameter_are_refused(net):
    with pytest.raises(InputError, match="'RCR_\\*.Rd' and 'RCR_0.Rd' both set RCR_0.Rd"):
        ens.resolve_samples(net, pd.DataFrame({"RCR_*.Rd": [1.0], "RCR_0.Rd": [2.0]}))


def test_sample_csv_and_its_errors(net, tmp_path):
    good = tmp_path / "s.csv"
    good.write_text("RCR_*.Rd,INFLOW.scale\n1000,1.1\n2000,0.9\n")
    samples = ens.resolve_samples(net, good)
    assert samples.row(1) == {ens.ParameterRef("RCR_0", "Rd"): 2000.0, ens.ParameterRef("RCR_2", "Rd"): 2000.0,
                              ens.ParameterRef("INFLOW", "scale"): 0.9}
    text = tmp_path / "t.csv"
    text.write_text("RCR_0.Rd\n1000\nabc\n")
    with pytest.raises(InputError, match="column 'RCR_0.Rd', row 1: 'abc' is not a number"):
        ens.resolve_samples(net, text)
    with pytest.raises(InputError, match="no such sample file"):
        ens.resolve_samples(net, tmp_path / "missing.csv")


@pytest.mark.parametrize("spec, said", [
    ("RCR_*.Rd~lognormal(0,0.2)", "write PATH=DISTRIBUTION(ARGS)"),
    ("RCR_*.Rd=gamma(1,2)", "unknown distribution 'gamma'"),
    ("RCR_*.Rd=normal(1)", "normal takes 2 finite numbers: normal(mu,sigma)"),
    ("RCR_*.Rd=normal(1,x)", "must be numbers"),
    ("RCR_*.Rd=uniform(2,1)", "needs a < b"),
    ("RCR_*.Rd=loguniform(0,1)", "needs 0 < a < b"),
    ("RCR_*.Rd=lognormal(0,-1)", "needs sigma > 0"),
])
def test_bad_vary_specs_name_the_spec(spec, said):
    with pytest.raises(InputError, match="vary=") as err:
        ens.parse_vary(spec)
    assert said in str(err.value) and spec in str(err.value)


def test_parse_vary():
    spec = ens.parse_vary(" RCR_*.Rd = LogNormal( 0 , 0.2 ) ")
    assert (spec.path, spec.distribution, spec.args) == ("RCR_*.Rd", "lognormal", (0.0, 0.2))


@pytest.mark.parametrize("kind", ens.DESIGNS)
def test_designs_draw_factors_of_the_nominal_values(net, kind):
    d = ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=64, kind=kind, seed=1)
    assert list(d.factors.columns) == ["RCR_*.Rd", "INFLOW.scale"]
    assert list(d.samples.columns) == ["RCR_0.Rd", "RCR_2.Rd", "INFLOW.scale"]
    rd0 = net.boundary_condition("RCR_0").values["Rd"]
    np.testing.assert_allclose(d.samples["RCR_0.Rd"], rd0 * d.factors["RCR_*.Rd"], rtol=1e-15)
    scale = d.factors["INFLOW.scale"].to_numpy()
    assert scale.min() >= 0.8 and scale.max() < 1.2
    # the factors follow their distributions (Kolmogorov-Smirnov, far from rejection for 64 points)
    assert stats.kstest(np.log(d.factors["RCR_*.Rd"]), stats.norm(0, 0.2).cdf).pvalue > 0.01
    assert stats.kstest(scale, stats.uniform(0.8, 0.4).cdf).pvalue > 0.01
    again = ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)", "INFLOW.scale=uniform(0.8,1.2)"], n=64, kind=kind, seed=1)
    pd.testing.assert_frame_equal(d.samples, again.samples)


def test_lhs_puts_one_point_in_each_stratum(net):
    d = ens.make_design(net, ["INFLOW.scale=uniform(0,1)", "RCR_0.C=uniform(0.5,1.5)"], n=20, kind="lhs", seed=3)
    for column, low in (("INFLOW.scale", 0.0), ("RCR_0.C", 0.5)):
        strata = np.floor((d.factors[column].to_numpy() - low) * 20).astype(int)
        assert sorted(strata) == list(range(20))


def test_a_negative_resistance_drawn_is_refused(net):
    with pytest.raises(InputError, match=r"vary='RCR_\*.Rd=normal\(1,1\)': row \d+ draws factor -.* negative.*lognormal"):
        ens.make_design(net, ["RCR_*.Rd=normal(1,1)"], n=200, seed=1)


def test_bad_design_options(net):
    with pytest.raises(InputError, match="design='grid' unknown; use one of random, lhs, sobol"):
        ens.make_design(net, ["INFLOW.scale=uniform(0.8,1.2)"], n=4, kind="grid")
    with pytest.raises(InputError, match="n=0"):
        ens.make_design(net, ["INFLOW.scale=uniform(0.8,1.2)"], n=0)
    with pytest.raises(InputError, match="both vary RCR_0.Rd"):
        ens.make_design(net, ["RCR_*.Rd=uniform(0.8,1.2)", "RCR_0.Rd=uniform(0.9,1.1)"], n=4)
    with pytest.raises(InputError, match="pattern 'XYZ\\*' matches no block"):
        ens.make_design(net, ["XYZ*.Rd=uniform(0.8,1.2)"], n=4)


def test_junction_list_entries_by_index(shared_data):
    net = rom2fmu.load_network(shared_data / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json")
    assert net.junctions[0].type == "BloodVesselJunction" and len(net.junctions[0].outlets) == 3
    assert paths(net, "J0.R_poiseuille[1]") == ["J0.R_poiseuille[1]"]
    with pytest.raises(InputError, match="'R_poiseuille' of J0 is a list .* e.g. J0.R_poiseuille\\[0\\]"):
        ens.resolve(net, "J0.R_poiseuille")
    with pytest.raises(InputError, match="has 3 entries; index from 0 to 2"):
        ens.resolve(net, "J0.R_poiseuille[3]")


def test_ensemble_draws_a_design_from_vary_specs(net):
    result = ens.ensemble(net, vary=["RCR_*.Rd=lognormal(0,0.2)"], n=3, design="lhs", seed=4)
    direct = ens.ensemble(net, ens.make_design(net, ["RCR_*.Rd=lognormal(0,0.2)"], n=3, kind="lhs", seed=4))
    np.testing.assert_array_equal(result.summaries, direct.summaries)
    assert result.design.describe()["vary"] == ["RCR_*.Rd=lognormal(0,0.2)"]


@pytest.mark.parametrize("kwargs, said", [
    ({}, "either samples= .* or vary="),
    ({"samples": pd.DataFrame({"RCR_0.Rd": [1.0]}), "vary": ["RCR_0.Rd=uniform(0.9,1.1)"]}, "not both"),
    ({"vary": ["RCR_0.Rd=uniform(0.9,1.1)"]}, "vary= needs n="),
    ({"samples": pd.DataFrame({"RCR_0.Rd": [1.0]}), "cycles": 0}, "cycles=0"),
    ({"samples": pd.DataFrame({"RCR_0.Rd": [1.0]}), "chunk_size": 0}, "chunk_size=0"),
])
def test_ensemble_refuses_bad_options(net, kwargs, said):
    with pytest.raises(InputError, match=said):
        ens.ensemble(net, **kwargs)


def test_closed_loop_networks_are_refused():
    from rom2fmu.network.model import ClosedLoopHeart

    heart = as_network(binary_tree(2, pts_per_cycle=51, cycles=1))
    heart.closed_loop_heart = ClosedLoopHeart(1.0, [], {})
    with pytest.raises(InputError, match="closed-loop heart"):
        ens.ensemble(heart, pd.DataFrame({"RCR_0.Rd": [1.0]}))


BAD_COMMANDS = [
    (["--samples", "S.csv"], "S.csv: column 'RCR_9.Rd': 'RCR_9' matches no block of the network (did you mean"),
    (["--samples", "missing.csv"], "missing.csv: no such sample file"),
    (["--vary", "RCX_*.Rd=lognormal(0,0.2)", "-n", "4"], "the pattern 'RCX_*' matches no block"),
    (["--vary", "RCR_*.Rd=gamma(1,2)", "-n", "4"], "--vary 'RCR_*.Rd=gamma(1,2)': unknown distribution 'gamma'"),
    (["--vary", "RCR_*.Rd=normal(1,1)", "-n", "200", "--seed", "1"], "is negative (a resistance, capacitance or inductance"),
    (["--vary", "RCR_*.Rd=lognormal(0,0.2)"], "--vary needs -n"),
]


@pytest.mark.parametrize("args, said, output", [(*case, out) for case in BAD_COMMANDS for out in ("out.parquet", "out")]
                         + [(["--vary", "RCR_*.Rd=lognormal(0,0.2)", "-n", "4", "--resume"],
                             "--resume continues a dataset folder", "out.parquet")])
def test_the_command_exits_2_naming_the_item_and_writes_nothing(tmp_path, capsys, args, said, output):
    import json

    from rom2fmu.cli import main
    from rom2fmu.network.svzerod_json import network_to_dict

    network = tmp_path / "net.json"
    network.write_text(json.dumps(network_to_dict(as_network(binary_tree(2, pts_per_cycle=21, cycles=1)))))
    (tmp_path / "S.csv").write_text("RCR_9.Rd\n1000\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = ["ensemble", str(network), *[str(tmp_path / a) if a.endswith(".csv") else a for a in args],
            "-o", str(tmp_path / output), "--quiet", "--scheduler", "none"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert said in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_resuming_a_folder_of_another_run_exits_2_and_changes_nothing(tmp_path, capsys):
    import json

    from rom2fmu.cli import main
    from rom2fmu.network.svzerod_json import network_to_dict

    network = tmp_path / "net.json"
    network.write_text(json.dumps(network_to_dict(as_network(binary_tree(2, pts_per_cycle=21, cycles=1)))))
    base = ["ensemble", str(network), "--vary", "RCR_*.Rd=lognormal(0,0.2)", "-n", "4", "--chunk-size", "2",
            "--scheduler", "none", "-o", str(tmp_path / "run"), "--quiet"]
    assert main([*base, "--seed", "1"]) == 0
    files = {p.name: p.read_bytes() for p in (tmp_path / "run").iterdir()}
    assert main([*base, "--seed", "1"]) == 2 and "--resume to continue it" in capsys.readouterr().err
    assert main([*base, "--seed", "2", "--resume"]) == 2
    assert "made by another run (its samples_sha256 differ)" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in (tmp_path / "run").iterdir()} == files
    assert main([*base, "--seed", "1", "--resume"]) == 0
    assert "resuming" in capsys.readouterr().out
