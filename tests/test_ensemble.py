"""The batched solver: every row of an ensemble equals a single run of its parameter set
(``rom2fmu.simulate`` and svzerod, svZeroDSolver's 1e-7 rule); failing rows are marked with
their reason while the others go on; chunking changes nothing."""
from __future__ import annotations

import copy
import json

import numpy as np
import pandas as pd
import pytest

import rom2fmu
import rom2fmu.ensemble as ens
from rom2fmu.ensemble.summaries import summaries_of_table
from rom2fmu.pipeline import as_network
from testkit.trees import binary_tree

RULE = 1e-7


def cap_summaries(config: dict, table) -> dict[str, float]:
    """A single run's cap summaries, read from its vessel-based table (not from the unknowns, as the ensemble does)."""
    return summaries_of_table(as_network(config), table)


def tree(seed: int = 4) -> dict:
    return binary_tree(3, outlets="mixed", stenosis=True, seed=seed, pts_per_cycle=101, cycles=2)


def with_row(config: dict, row: dict[str, float]) -> dict:
    """The svZeroDSolver config with one sample's values written in, by hand (not by the ensemble's code)."""
    out = copy.deepcopy(config)
    blocks = {b["bc_name"]: (b, "bc_values") for b in out["boundary_conditions"]}
    blocks.update({v["vessel_name"]: (v, "zero_d_element_values") for v in out["vessels"]})
    for path, value in row.items():
        name, key = path.split(".")
        block, field = blocks[name]
        if key == "scale":
            block[field]["Q"] = [q * value for q in block[field]["Q"]]
        else:
            block[field][key] = value
    return out


def assert_rule(result, i: int, reference: dict[str, float]) -> float:
    got = dict(zip(result.columns, result.summaries[i]))
    assert set(got) == set(reference)
    worst = max(abs(got[k] - v) / (1.0 + abs(v)) for k, v in reference.items())
    assert worst <= RULE, f"row {i}: {worst:.3g}"
    return worst


def random_rows(config: dict, n: int, seed: int) -> pd.DataFrame:
    """n random parameter sets around the tree's own values: an RCR's Rd, a resistance, a stenosis, the inflow."""
    rng = np.random.default_rng(seed)
    bcs = {b["bc_name"]: b for b in config["boundary_conditions"]}
    rcr = next(n for n, b in bcs.items() if b["bc_type"] == "RCR")
    res = next(n for n, b in bcs.items() if b["bc_type"] == "RESISTANCE")
    stenosis = config["vessels"][1]["zero_d_element_values"]["stenosis_coefficient"]
    return pd.DataFrame({f"{rcr}.Rd": bcs[rcr]["bc_values"]["Rd"] * rng.lognormal(0, 0.3, n),
                         f"{res}.R": bcs[res]["bc_values"]["R"] * rng.uniform(0.7, 1.3, n),
                         "branch1_seg0.stenosis_coefficient": stenosis * rng.uniform(0.0, 3.0, n),
                         "INFLOW.scale": rng.uniform(0.8, 1.2, n)})


def test_rows_equal_single_runs_of_rom2fmu():
    config = tree()
    rows = random_rows(config, 6, seed=11)
    result = rom2fmu.ensemble(config, rows, chunk_size=4)  # a chunk of 4 and one of 2
    assert result.errors == [None] * 6
    for i in range(6):
        single = rom2fmu.simulate(with_row(config, rows.iloc[i].to_dict()))
        assert_rule(result, i, cap_summaries(config, single))


def test_rows_equal_svzerod_side_by_side():
    svzerod = pytest.importorskip("svzerod")
    config = tree(seed=7)
    rows = random_rows(config, 3, seed=5)
    result = ens.ensemble(config, rows)
    for i in range(3):
        row = with_row(config, rows.iloc[i].to_dict())
        assert_rule(result, i, cap_summaries(config, svzerod.simulate(row)))


def test_vmr_0104_rows_equal_single_runs(shared_data):
    config = json.loads((shared_data / "vmr_calibrated_0d" / "0104_0001_optimal_from_0d.json").read_text())
    config["simulation_parameters"].update(number_of_cardiac_cycles=1, number_of_time_pts_per_cardiac_cycle=200)
    rows = pd.DataFrame({"RCR_1.Rd": [3163.0 * 0.8, 3163.0 * 1.3], "INFLOW.scale": [1.1, 0.9]})
    result = rom2fmu.ensemble(config, rows)
    for i in range(2):
        single = rom2fmu.simulate(with_row(config, rows.iloc[i].to_dict()))
        assert_rule(result, i, cap_summaries(config, single))


def test_failing_rows_are_marked_and_the_others_go_on():
    config = tree()
    base = random_rows(config, 5, seed=3)
    root = "branch0_seg0.stenosis_coefficient"
    base[root] = config["vessels"][0]["zero_d_element_values"]["stenosis_coefficient"]
    bad = base.copy()
    bad.loc[1, root] = 1e8      # Newton diverges in this row alone
    bad.loc[3, "INFLOW.scale"] = np.nan
    res = [c for c in bad.columns if c.startswith("RESISTANCE")][0]
    bad.loc[4, res] = -5.0
    result = ens.ensemble(config, bad)
    assert "Newton's method did not converge" in result.errors[1] and "@" not in result.errors[1]
    assert "nan" in result.errors[3].lower()
    assert "negative" in result.errors[4] and res in result.errors[4]
    assert result.failed == [1, 3, 4]
    assert np.isnan(result.summaries[[1, 3, 4]]).all()
    good = ens.ensemble(config, base.iloc[[0, 2]].reset_index(drop=True))
    np.testing.assert_allclose(result.summaries[[0, 2]], good.summaries, rtol=1e-12, atol=0)
    frame = result.frame()
    assert list(frame["error"] != "") == [False, True, False, True, True]


def test_chunking_does_not_change_results():
    config = tree(seed=2)
    rows = random_rows(config, 5, seed=9)
    whole = ens.ensemble(config, rows, chunk_size=5)
    ones = ens.ensemble(config, rows, chunk_size=1)
    err = np.abs(whole.summaries - ones.summaries) / (1.0 + np.abs(ones.summaries))
    assert err.max() <= RULE
    assert whole.settings["rows_per_chunk"] == 5 and ones.settings["rows_per_chunk"] == 1


def test_fixed_cycles_override_cycle_to_cycle_stopping():
    config = tree()
    config["simulation_parameters"].update(use_cycle_to_cycle_error=True, sim_cycle_to_cycle_percent_error=0.01)
    rows = random_rows(config, 2, seed=1)
    result = ens.ensemble(config, rows, cycles=3)
    assert result.settings["cycles"] == 3
    fixed = copy.deepcopy(config)
    fixed["simulation_parameters"].update(use_cycle_to_cycle_error=False, number_of_cardiac_cycles=3)
    for i in range(2):
        assert_rule(result, i, cap_summaries(config, rom2fmu.simulate(with_row(fixed, rows.iloc[i].to_dict()))))


def test_waveforms_are_the_last_cycle():
    config = tree()
    rows = random_rows(config, 2, seed=8)
    result = ens.ensemble(config, rows, waveforms=True)
    single = rom2fmu.simulate(with_row(config, rows.iloc[1].to_dict()))
    k = result.cap_names.index("INFLOW")
    inlet = np.asarray(single["name"]) == "branch0_seg0"
    ref = np.asarray(single["pressure_in"], dtype=float)[inlet]
    assert result.waveforms.shape == (2, 101, 2 * len(result.cap_names))
    assert np.max(np.abs(result.waveforms[1, :, k] - ref) / (1 + np.abs(ref))) <= RULE


def test_copies_share_one_evaluation_of_their_series():
    """A chunk's copies of the inflow evaluate the original table once per time, times their scale;
    the coronary's intramyocardial pressure Pim (a series too, not scaled) is shared with factor 1."""
    from rom2fmu.ensemble.batch import COPY_SEPARATOR, replicate
    from rom2fmu.ensemble.paths import ParameterRef
    from rom2fmu.ensemble.shared_series import SharedSeries, share_series
    from rom2fmu.solver.parameters import Series
    from rom2fmu.solver.simulator import Simulator

    net = as_network(tree())
    rows = [{ParameterRef("INFLOW", "scale"): s} for s in (0.8, 1.0, 1.3)]
    sim = Simulator(replicate(net, rows))
    assert share_series(sim, net, [{"INFLOW": 0.8}, {"INFLOW": 1.0}, {"INFLOW": 1.3}], COPY_SEPARATOR) == 6
    assert sim.series_parameters(f"CORONARY_2{COPY_SEPARATOR}2")["Pim"].factor == 1.0
    original = sim.series_parameters(f"INFLOW{COPY_SEPARATOR}0")["Q"]
    assert isinstance(original, SharedSeries) and original.factor == 0.8
    for k, scale in enumerate((0.8, 1.0, 1.3)):
        shared = sim.series_parameters(f"INFLOW{COPY_SEPARATOR}{k}")["Q"]
        assert shared.factor == scale
        own = Series(shared.times, shared.values, shared.periodic)  # what the solver would interpolate
        for t in np.linspace(0.0, 2.0, 37):
            assert abs(shared.at(t) - own.at(t)) <= 1e-14 * (1.0 + abs(own.at(t)))
        assert shared.mean == own.mean
